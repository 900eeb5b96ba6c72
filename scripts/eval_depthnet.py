"""Validation numbers of a depth net (docs/depth-nets.md): held-out procedural rooms and
the conference room with the lights on and off.

1. Held-out procedural rooms: ``--rooms`` rooms with the validation seeds of
   ``mmfusion train-depthnet --seed S`` (:func:`mmfusion.vision.depth_data.room_seed`,
   never used in training), rendered at the net's size like the training data (shards in
   ``--data``, reused when present, e.g. the ``data/`` folder of a train-depthnet run).
   Scored against the training target (first opaque surface) and against the nearest
   surface (glass included, the pipeline's truth); all valid pixels of all rooms pooled.
2. ``conference-room`` at 640x360 (the pipeline's default render, 32 spp) with lights on
   and off: overall metrics against the nearest surface, and on the glass pixels (those
   whose nearest surface is a pane): AbsRel against the pane (the see-through failure) and
   against what lies behind it (what the net was taught to report).

Prints a Markdown table and writes ``--out`` (JSON).

Run: ``python scripts/eval_depthnet.py [--weights FILE] [--data DIR] [--rooms 200] [--seed 0]
[--workers W] [--out results/eval_depthnet.json]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def _pooled(preds, truth) -> dict:
    from mmfusion.metrics import depth_metrics

    return depth_metrics(np.asarray(preds), np.asarray(truth))


def procedural(net, data: Path, rooms: int, seed: int, workers: int = 1, threads: int = 1,
               rooms_version: int | None = None) -> dict:
    from tqdm import tqdm

    from mmfusion.vision.depth_data import DataSpec, build_split, load_split

    with tqdm(total=rooms, desc="val rooms", unit="room", disable=not sys.stderr.isatty()) as bar:
        spec = DataSpec(rooms_version=rooms_version or DataSpec.rooms_version)
        paths = build_split(data, "val", rooms, seed, spec, bar.update, workers, threads)
    val = load_split(paths)
    preds = np.stack([net.predict(im) for im in val["rgb"]])
    glass = val["depth_nearest"] < val["depth"] - 1e-3
    return {
        "rooms": rooms,
        "target_opaque": _pooled(preds, val["depth"]),
        "nearest_surface": _pooled(preds, val["depth_nearest"]),
        "glass_pixel_share": float(glass.mean()),
        "glass_vs_pane": _pooled(preds[glass], val["depth_nearest"][glass]) if glass.any() else None,
    }


def conference(net, cache: Path) -> dict:
    from mmfusion.api import load_scene
    from mmfusion.vision.procedural import opaque_scene
    from mmfusion.vision.render import RenderSettings, render_cached
    from mmfusion.world.camera import Camera
    from mmfusion.world.ground_truth import render_ground_truth

    scene, _ = load_scene("conference-room")
    cam = Camera.from_fov(100.0, 16 / 9, 640, 360)
    near = render_ground_truth(scene.geometry(), cam, np.zeros(3))
    far = render_ground_truth(opaque_scene(scene).geometry(), cam, np.zeros(3)).depth_m
    labels = np.asarray(("",) + scene.labels, dtype=object)[near.object_id + 1]
    glass = labels == "glass"
    out = {"glass_pixel_share": float(glass.mean())}
    for lights in ("on", "off"):
        # the pipeline's default render (32 spp, seed 0, array at the camera): same cache entry
        r = render_cached(scene, cam, RenderSettings(lights=lights, spp=32, seed=0), cache, np.zeros(3))
        pred = net.predict(r.rgb)
        out[f"lights_{lights}"] = {
            "mean_luma_8bit": float(r.rgb.mean()),
            "overall": _pooled(pred, near.depth_m),
            "glass_vs_pane": _pooled(pred[glass], near.depth_m[glass]),
            "glass_vs_behind": _pooled(pred[glass], far[glass]),
            "non_glass": _pooled(pred[~glass], near.depth_m[~glass]),
        }
    return out


def table(res: dict) -> str:
    rows = ["| set | truth | AbsRel | SqRel | RMSE [m] | RMSE log | δ1 | δ2 | δ3 |",
            "|---|---|---|---|---|---|---|---|---|"]

    def row(name, truth, m):
        rows.append(f"| {name} | {truth} | {m['abs_rel']:.3f} | {m['sq_rel']:.3f} | {m['rmse_m']:.3f} | "
                    f"{m['rmse_log']:.3f} | {m['delta1']:.3f} | {m['delta2']:.3f} | {m['delta3']:.3f} |")

    p = res["procedural"]
    row(f"{p['rooms']} held-out procedural rooms", "first opaque surface", p["target_opaque"])
    row(f"{p['rooms']} held-out procedural rooms", "nearest surface (glass)", p["nearest_surface"])
    if p["glass_vs_pane"]:
        row("procedural, glass pixels", "the pane", p["glass_vs_pane"])
    c = res["conference"]
    for lights in ("on", "off"):
        m = c[f"lights_{lights}"]
        row(f"conference-room, lights {lights}", "nearest surface", m["overall"])
        row(f"conference-room, lights {lights}, glass pixels", "the pane", m["glass_vs_pane"])
        row(f"conference-room, lights {lights}, glass pixels", "behind the pane", m["glass_vs_behind"])
        row(f"conference-room, lights {lights}, other pixels", "nearest surface", m["non_glass"])
    return "\n".join(rows)


def main() -> None:
    import torch

    from mmfusion.io.atomic import write_json
    from mmfusion.registry import Registry

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", default="", help="roomdepth weights (default: shipped)")
    ap.add_argument("--data", default="results/depthnet-val", help="folder of validation shards")
    ap.add_argument("--rooms", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0, help="the --seed of train-depthnet")
    ap.add_argument("--cache", default="", help="render cache folder (default: the pipeline's)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--workers", type=int, default=1, help="processes rendering missing rooms")
    ap.add_argument("--out", default="results/eval_depthnet.json")
    from mmfusion.vision.procedural import ROOMS_VERSION, ROOMS_VERSIONS

    ap.add_argument("--rooms-version", type=int, default=ROOMS_VERSION, choices=ROOMS_VERSIONS,
                    help="procedural generator version of the validation rooms")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    import drjit

    drjit.set_thread_count(args.threads)
    net = Registry().create("depth_net", "roomdepth", {"weights": args.weights})
    from mmfusion.config import resolve
    from mmfusion.pipeline import render_cache_dir

    cache = Path(args.cache) if args.cache else render_cache_dir(resolve({}, {}, {"render": {}}))
    t0 = time.perf_counter()
    res = {"weights": args.weights or "shipped",
           "rooms_version": args.rooms_version,
           "procedural": procedural(net, Path(args.data), args.rooms, args.seed, args.workers, args.threads,
                                    args.rooms_version),
           "conference": conference(net, cache)}
    res["eval_s"] = round(time.perf_counter() - t0, 1)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, res)
    print(table(res))
    c = res["conference"]
    print(f"\nconference-room mean 8-bit level: on {c['lights_on']['mean_luma_8bit']:.1f}, "
          f"off {c['lights_off']['mean_luma_8bit']:.1f}; glass pixels {c['glass_pixel_share']:.1%}")


if __name__ == "__main__":
    main()

"""Running a bench: one pipeline run per (scene, lighting, seed), every fuser on it.

Each finished cell is written at once and atomically as ``cells/<key>.json`` (its
metrics) and ``cells/<key>.npz`` (its depth and source maps); a group's shared images go
to ``cells/<scene>__<lights>__s<seed>.npz``. A bench that is killed and started again
skips the cells whose ``.json`` exists and was computed by the same code, so every cell is
computed once; the folder's ``bench.json`` records the spec, and a folder of another spec
is refused (:mod:`mmfusion.bench.provenance`). ``results.csv``, ``report.md`` and the
figures are rebuilt from the cell files after every group.
"""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

import numpy as np

from mmfusion.bench.spec import BenchSpec, Cell, scene_stem
from mmfusion.io.atomic import remove_stale_temps, write_atomic, write_json

REGION_KEYS = ("abs_rel", "delta1", "within_0_15m")
"""Per-region columns of results.csv (beside every label's)."""
DARK_LUMA = 0.1
"""Pixels whose lit-image luma (0..1) is below this form the ``dark`` region."""


def _cell_metrics(depth, gt_depth, regions: dict[str, np.ndarray]) -> dict:
    from mmfusion.metrics import depth_metrics, map_metrics, region_metrics

    m = depth_metrics(depth, gt_depth)
    m["coverage"] = map_metrics(depth, gt_depth)["coverage"]
    for name, mask in regions.items():
        if not np.any(mask & np.isfinite(gt_depth)):
            continue
        lab = np.where(mask, "in", "out")
        r = region_metrics(depth, gt_depth, lab).get("in", {})
        for k in REGION_KEYS:
            m[f"{name}.{k}"] = r.get(k, float("nan"))
    return m


FACING_DEG = 30.0
"""A pane faces the device when its normal is within this angle of the device's forward
axis [deg] (region ``glass-facing``: the pane a head-on mmWave beam can see)."""


def _facing_glass(scene) -> list[int]:
    """Object ids of the flat glass panes (rectangles) ahead of the device that face it."""
    from mmfusion.world.rotations import object_rotation

    fwd = scene.device.rotation @ np.array([0.0, 1.0, 0.0])
    ids = []
    for i, obj in enumerate(scene.objects):
        if obj.material == "glass" and obj.kind == "rectangle":
            n = object_rotation(obj.rotation_deg) @ np.array([0.0, 1.0, 0.0])
            ahead = float((np.asarray(obj.center) - np.asarray(scene.device.position)) @ fwd) > 0
            if ahead and abs(float(n @ fwd)) >= np.cos(np.deg2rad(FACING_DEG)):
                ids.append(i)
    return ids


def _regions(result, rgb_lit) -> dict[str, np.ndarray]:
    labels = np.asarray(("",) + tuple(result.scene.labels), dtype=object)[result.gt.object_id + 1]
    out = {}
    glass = np.zeros(labels.shape, bool)
    for i, obj in enumerate(result.scene.objects):
        if obj.material == "glass":
            glass |= result.gt.object_id == i
    out["glass"] = glass
    out["non-glass"] = ~glass
    facing = _facing_glass(result.scene)
    if facing:
        out["glass-facing"] = np.isin(result.gt.object_id, facing)
    if rgb_lit is not None:
        from mmfusion.fuse.spread import gray01

        out["dark"] = gray01(rgb_lit) < DARK_LUMA
    for lab in sorted(set(labels.ravel().tolist()) - {""}):
        out[f"label:{lab}"] = labels == lab
    return out


def _save_npz(path: Path, **arrays) -> None:
    def w(fh):
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        fh.write(buf.getvalue())

    write_atomic(path, w)


def run_bench(spec: BenchSpec, out: Path, progress: bool | None = None) -> list[Path]:
    """Compute every missing cell of ``spec`` into ``out``; returns the report files."""
    from tqdm import tqdm

    from mmfusion.bench.provenance import MANIFEST, check_out, code_sha256, is_current, write_manifest
    from mmfusion.bench.report import write_reports

    out = Path(out)
    check_out(out, spec)
    code = code_sha256(spec)
    cells_dir = out / "cells"
    for folder in (out, cells_dir):  # what a killed run was writing when it died
        remove_stale_temps(folder)
    cells = spec.cells()
    todo = [c for c in cells if not is_current(cells_dir / f"{c.key}.json", code)]
    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=len(cells), initial=len(cells) - len(todo), desc="bench", unit="cell",
               disable=not show, file=sys.stderr)
    groups: dict[tuple, list[Cell]] = {}
    for c in todo:
        groups.setdefault(c.group, []).append(c)
    lit_cache: dict[tuple, np.ndarray | None] = {}
    for (scene, lights, seed), group in groups.items():
        bar.set_postfix_str(f"{scene_stem(scene)} lights {lights}")
        result = _group_run(scene, lights, seed, spec.sets, spec.plugins)
        if not cells_dir.is_dir():  # only once a run has succeeded
            cells_dir.mkdir(parents=True)
        if not (out / MANIFEST).is_file():
            write_manifest(out, spec)
        lit = lit_cache.get((scene, seed))
        if lit is None:
            lit = result.rgb if lights == "on" else _lit_image(result)
            lit_cache[(scene, seed)] = lit
        regions = _regions(result, lit)
        gkey = f"{scene_stem(scene)}__{lights}__s{seed}"
        _save_npz(cells_dir / f"{gkey}.npz", rgb=_or_empty(result.rgb),
                  net=_or_empty(result.net_depth), mmwave=result.depth_px,
                  gt=result.gt.depth_m)
        for cell in group:
            fused = _fuse(cell.fuser, result, spec.plugins)
            metrics = _cell_metrics(fused.depth, result.gt.depth_m, regions)
            src = fused.source if fused.source is not None else np.zeros(fused.depth.shape, np.uint8)
            _save_npz(cells_dir / f"{cell.key}.npz", depth=fused.depth, source=src)
            row = {"scene": scene_stem(scene), "lights": lights, "seed": seed, "fuser": cell.fuser,
                   "net_kind": result.net_kind or "", "code_sha256": code, **metrics}
            write_json(cells_dir / f"{cell.key}.json", _jsonable(row))
            bar.update(1)
        write_reports(spec, out)
    bar.close()
    return write_reports(spec, out)


def _or_empty(a):
    return np.zeros((0,), np.float32) if a is None else a


def _group_run(scene, lights, seed, sets, plugins=()):
    from mmfusion import api
    from mmfusion.config import DEFAULTS

    extra = [f"render.lights={lights}"] if "render" in DEFAULTS else []
    result = api.run(scene, fuser="fused", seed=seed, sets=[*sets, *extra], plugins=tuple(plugins))
    for attr in ("rgb", "net_depth", "net_kind"):
        if not hasattr(result, attr):
            object.__setattr__(result, attr, None)
    return result


def _lit_image(result):
    """The lit camera image of a run's scene (its dark pixels are the ``dark`` region),
    from the render cache."""
    if result.rgb is None:
        return None
    from mmfusion.pipeline import render_cache_dir
    from mmfusion.vision.render import RenderSettings, render_cached

    settings = RenderSettings.from_config(dict(result.config["render"], lights="on"),
                                          seed=result.config.seed)
    return render_cached(result.scene, result.setup.camera, settings,
                         render_cache_dir(result.config), result.setup.array_offset_m).rgb


def _fuse(name: str, result, plugins=()):
    from mmfusion.fuse.align import samples_from_ranges
    from mmfusion.fusion_types import FusionInputs
    from mmfusion.registry import Registry

    fuser = Registry(tuple(plugins)).create("fuser", name, {})
    smp = samples_from_ranges(result.ranges, result.beams, result.setup.array_offset_m,
                              result.setup.camera, result.setup.array,
                              result.config["radio"]["carrier_hz"])
    kind = result.net_kind or "metric"
    oracle = (result.gt.depth_m if getattr(fuser, "needs_truth", False) and kind != "metric"
              else None)
    inputs = FusionInputs(
        mmwave_depth=result.depth_px, mmwave_confidence=np.isfinite(result.depth_px).astype(np.float32),
        rgb=result.rgb, net_depth=result.net_depth, net_kind=kind, samples=smp,
        camera=result.setup.camera, oracle_depth=oracle, up=result.scene.device.up_camera)
    return fuser.fuse(inputs)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def read_cells(out: Path) -> list[dict]:
    """Every finished cell's row, in file-name order."""
    rows = []
    for p in sorted((Path(out) / "cells").glob("*.json")):
        rows.append(json.loads(p.read_text()))
    return rows

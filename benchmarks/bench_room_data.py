"""Benchmark: rendering the depth net's procedural training rooms, with and without one
Mitsuba variant held over the rooms.

``build_split`` (what ``mmfusion train-depthnet`` calls) holds the renderer's variant
(``llvm_ad_rgb``) over all its rooms; calling ``render_sample`` room by room instead sets
that variant and restores the previous one (Sionna RT's polarized variant, once
``sionna.rt`` is imported) around every render. The script renders the same N rooms
(160x90, 8 spp, the training settings) once to warm Dr.Jit's kernel caches, then four
times in the order one-by-one, held, held, one-by-one (so that a drift of the machine's
load cancels), prints the wall time per room of each way and their ratio, all measured
in one run, and checks that the samples are bit-identical both ways.

With ``--workers W`` (> 1) it also times ``build_split`` (what ``train-depthnet
--workers W`` runs) on 2 W shards of N rooms each, in one process and in W processes
(four different sets of rooms in the order 1, W, W, 1; process start-up included), and
checks that the same rooms give the same data both ways; every process then uses one
Dr.Jit thread (``train-depthnet``'s default ``--threads 1``).

Run: ``python benchmarks/bench_room_data.py [--rooms N] [--workers W]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import time


def main() -> int:
    import numpy as np

    from mmfusion.vision.depth_data import DataSpec, render_sample, room_seed
    from mmfusion.vision.mitsuba_scene import variant
    from mmfusion.vision.render import RenderSettings

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rooms", type=int, default=6, help="rooms per pass (and per shard)")
    ap.add_argument("--workers", type=int, default=1, help="also time build_split with this many processes")
    args = ap.parse_args()
    n = max(1, args.rooms)
    spec = DataSpec(width=160, height=90, spp=8)
    held_variant = RenderSettings().variant
    seeds = [room_seed("val", 7, i) for i in range(n)]
    ref = [render_sample(s, spec) for s in seeds]  # warm-up: imports, kernels
    per_room: dict[str, list[float]] = {"one by one": [], "held": []}
    same = True
    for mode in ("one by one", "held", "held", "one by one"):
        t0 = time.perf_counter()
        if mode == "held":
            with variant(held_variant):
                out = [render_sample(s, spec) for s in seeds]
        else:
            out = [render_sample(s, spec) for s in seeds]
        per_room[mode].append((time.perf_counter() - t0) / n)
        same &= all(np.array_equal(a[k], b[k], equal_nan=True)
                    for a, b in zip(ref, out, strict=True) for k in a)
    each, held = (statistics.mean(per_room[m]) for m in ("one by one", "held"))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"rooms: {n} at 160x90, 8 spp, 4 timed passes; load average {load:.1f}")
    print(f"render_sample room by room (variant set and restored each time): {each:.3f} s per room "
          f"(passes {', '.join(f'{t:.3f}' for t in per_room['one by one'])})")
    print(f"one variant held over the rooms (as build_split does):         {held:.3f} s per room "
          f"(passes {', '.join(f'{t:.3f}' for t in per_room['held'])})")
    print(f"ratio held / room by room: {held / each:.2f}; samples identical: {same}")
    if args.workers > 1:
        same &= _workers(n, args.workers, spec)
    return 0 if same else 1


def _workers(n: int, workers: int, spec) -> bool:
    import tempfile
    from pathlib import Path

    import drjit
    import numpy as np

    import mmfusion.vision.depth_data as dd

    drjit.set_thread_count(1)  # as train-depthnet's default --threads 1, in every process
    dd.SHARD = n  # the main process cuts the shards; the workers are handed their seeds
    rooms = 2 * workers * n
    walls: dict[int, list[float]] = {1: [], workers: []}
    with tempfile.TemporaryDirectory() as tmp:
        # four different sets of rooms, in the order 1, W, W, 1 processes: Dr.Jit's kernel
        # cache (shared by the processes) warms as rooms go by, and the order cancels that
        for i, w in enumerate((1, workers, workers, 1)):
            t0 = time.perf_counter()
            dd.build_split(Path(tmp) / f"s{i}", "val", rooms, 10 + i, spec, workers=w, threads=1)
            walls[w].append(time.perf_counter() - t0)
        # and the same rooms both ways give the same data
        a = dd.load_split(dd.build_split(Path(tmp) / "s0", "val", rooms, 10, spec))
        b = dd.load_split(dd.build_split(Path(tmp) / "check", "val", rooms, 10, spec, workers=workers))
        same = all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
    one, par = (statistics.mean(walls[w]) for w in (1, workers))
    print(f"build_split, {rooms} rooms in shards of {n}, process start-up included: 1 process "
          f"{one:.1f} s, {workers} processes {par:.1f} s (ratio {par / one:.2f}); same data: {same}")
    return same


if __name__ == "__main__":
    raise SystemExit(main())

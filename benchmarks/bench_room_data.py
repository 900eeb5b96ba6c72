"""Benchmark: rendering the depth net's procedural training rooms, with and without one
Mitsuba variant held over the whole split.

``build_split`` (what ``mmfusion train-depthnet`` calls) holds the renderer's variant
(``llvm_ad_rgb``) for all its rooms; calling ``render_sample`` room by room instead sets
that variant and restores the previous one (Sionna RT's polarized variant, once
``sionna.rt`` is imported) around every render. Both render the same rooms (160x90,
8 spp, the training settings) into bit-identical samples (checked here); the script
prints the wall time per room of each and their ratio, measured in one run.

Run: ``python benchmarks/bench_room_data.py [--rooms N]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path


def main() -> int:
    import numpy as np

    from mmfusion.vision.depth_data import SHARD, DataSpec, build_split, load_split, render_sample, room_seed

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rooms", type=int, default=10, help=f"rooms per way (at most {SHARD})")
    args = ap.parse_args()
    n = max(2, min(args.rooms, SHARD))
    spec = DataSpec(width=160, height=90, spp=8)
    render_sample(room_seed("val", 7, 0), spec)  # warm-up: imports, first kernels
    seeds = [room_seed("val", 7, i) for i in range(n)]

    t0 = time.perf_counter()
    one_by_one = [render_sample(s, spec) for s in seeds]
    t_each = (time.perf_counter() - t0) / n
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        held = load_split(build_split(Path(tmp), "val", n, 7, spec))
        t_held = (time.perf_counter() - t0) / n
    same = all(np.array_equal(held[k], np.stack([s[k] for s in one_by_one]), equal_nan=True)
               for k in ("rgb", "depth", "depth_nearest"))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"rooms: {n} at 160x90, 8 spp; load average {load:.1f}")
    print(f"render_sample room by room (variant set and restored each time): {t_each:.3f} s per room")
    print(f"build_split (one variant held):                                  {t_held:.3f} s per room")
    print(f"ratio held / one by one: {t_held / t_each:.2f}; samples identical: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())

"""Render procedural training (or validation) rooms into shards, without training.

The same shards ``mmfusion train-depthnet --seed S --images N`` renders into ``OUT/data``
(:func:`mmfusion.vision.depth_data.build_split`, 50 rooms a shard, the default data spec:
160x90, 8 spp; complete shards already there are kept, so a killed run resumes), for
``scripts/train_on_shards.py``. Room i of ``--seed S`` has seed ``ROOMS_PER_SEED S + i`` in
the ``train`` split and ``VAL_SEED_OFFSET + ROOMS_PER_SEED S + i`` in ``val``
(:mod:`mmfusion.vision.depth_data`), so ``--images`` follows train-depthnet's rule.

Run: ``python scripts/render_rooms.py --out DIR --images N [--seed S] [--split train|val]
[--workers W]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def main(argv=None) -> int:
    from tqdm import tqdm

    from mmfusion.vision.depth_data import MAX_SEED, ROOMS_PER_SEED, DataSpec, build_split
    from mmfusion.vision.procedural import ROOMS_VERSION, ROOMS_VERSIONS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="folder for the shards")
    p.add_argument("--images", type=int, required=True, help=f"rooms to render (< {ROOMS_PER_SEED})")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--split", choices=("train", "val"), default="train")
    p.add_argument("--workers", type=int, default=1, help="render processes")
    p.add_argument("--rooms-version", type=int, default=ROOMS_VERSION,
                   help=f"procedural generator version (one of {ROOMS_VERSIONS})")
    args = p.parse_args(argv)
    for name, ok, rule in (("--images", 1 <= args.images < ROOMS_PER_SEED, f"in [1, {ROOMS_PER_SEED})"),
                           ("--seed", 0 <= args.seed <= MAX_SEED, f"in [0, {MAX_SEED}]"),
                           ("--workers", args.workers >= 1, ">= 1"),
                           ("--rooms-version", args.rooms_version in ROOMS_VERSIONS,
                            f"one of {ROOMS_VERSIONS}")):
        if not ok:
            print(f"{name}: must be {rule}", file=sys.stderr)
            return 2
    t0 = time.perf_counter()
    quiet = not sys.stderr.isatty()
    with tqdm(total=args.images, desc=f"{args.split} rooms", unit="room", disable=quiet) as bar:
        paths = build_split(Path(args.out), args.split, args.images, args.seed,
                            DataSpec(rooms_version=args.rooms_version), bar.update, args.workers)
    print(f"{len(paths)} shards in {args.out} ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

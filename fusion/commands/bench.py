"""``mmfusion bench [SPEC] [--out DIR]``: scenes x lighting x fusers, scored and reported."""

from __future__ import annotations

from pathlib import Path

HELP = "benchmark mmWave vs RGB vs fused depth over scenes x lighting x fusers"


def add_arguments(p) -> None:
    p.add_argument("spec", nargs="?", default=None,
                   help="bench spec: a shipped name (default, small) or a .toml file")
    p.add_argument("--out", default=None, help="output folder (default results/bench-<spec>)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def main(args) -> int:
    from mmfusion.bench.run import run_bench
    from mmfusion.bench.spec import load_spec
    from mmfusion.errors import InputError
    from mmfusion.io.outputs import check_writable

    spec = load_spec(args.spec)  # validated before anything is written
    out = Path(args.out or f"results/bench-{Path(args.spec or 'default').stem}")
    if not (out / "cells").is_dir():  # an existing bench folder is resumed, not replaced
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            # a bench writes into its folder cell by cell; another result (a run's, which a
            # later run would replace whole) or any other folder is not taken over
            raise InputError("--out", f"{out} exists and is not a bench folder (no cells/); "
                                      "give another --out or an empty folder")
        check_writable(out)
    written = run_bench(spec, out, progress=False if args.quiet else None)
    if not args.quiet:
        print(f"bench: {len(spec.cells())} cells -> {out}/results.csv, report.md, "
              f"{sum(1 for p in written if str(p).endswith('.png'))} figures")
    return 0

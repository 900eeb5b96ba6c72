"""The bench tables of docs/fusion.md from a finished ``mmfusion bench`` folder (its
cell files, read by :func:`mmfusion.bench.run.read_cells`).

Prints Markdown: per cell (scene x lighting x seed) the AbsRel / delta1 of every fuser,
the glass scores, and the summary of ``fused`` against the baselines
(:func:`mmfusion.bench.report.summary_markdown`), with the command and commit.

Run: ``python scripts/bench_docs.py DIR [--command "mmfusion bench default --out DIR"]``.
"""

from __future__ import annotations

import argparse
import subprocess
from pathlib import Path

from mmfusion.bench.report import summary_markdown
from mmfusion.bench.run import read_cells

FUSERS = ("mmwave", "rgb", "global-ls", "fused")


def _f(v) -> str:
    return "" if v is None else f"{v:.3f}"


def fuser_table(rows: list[dict]) -> str:
    cells = sorted({(r["scene"], r["lights"], r["seed"]) for r in rows})
    head = "| scene | lights | " + " | ".join(f"{f} AbsRel / δ1" for f in FUSERS) + \
           " | glass within 0.15 m (mmwave / rgb / fused) | facing pane within 0.15 m (mmwave / fused) |"
    lines = [head, "|" + "---|" * (4 + len(FUSERS))]
    for scene, lights, seed in cells:
        by = {r["fuser"]: r for r in rows if (r["scene"], r["lights"], r["seed"]) == (scene, lights, seed)}
        vals = [f"{_f(by[f].get('abs_rel'))} / {_f(by[f].get('delta1'))}" if f in by else "" for f in FUSERS]
        g = [by.get(f, {}).get("glass.within_0_15m") for f in ("mmwave", "rgb", "fused")]
        gf = [by.get(f, {}).get("glass-facing.within_0_15m") for f in ("mmwave", "fused")]
        glass = " / ".join(_f(v) for v in g) if any(v is not None for v in g) else ""
        facing = " / ".join(_f(v) for v in gf) if any(v is not None for v in gf) else ""
        lines.append(f"| {scene} | {lights} | " + " | ".join(vals) + f" | {glass} | {facing} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder")
    ap.add_argument("--command", default=None)
    args = ap.parse_args()
    rows = read_cells(Path(args.folder))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True, check=False).stdout.strip()
    if args.command:
        print(f"*`{args.command}` (commit {commit}).*\n")
    print(fuser_table(rows))
    print(summary_markdown(rows).split("\n", 2)[2])  # the table without its heading


if __name__ == "__main__":
    main()

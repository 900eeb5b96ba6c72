"""Bench outputs rebuilt from the cell files: results.csv, report.md, figures."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from mmfusion.io.atomic import write_bytes, write_text

ID_COLS = ("scene", "lights", "seed", "fuser", "net_kind")
TABLE_COLS = ("abs_rel", "sq_rel", "rmse_m", "rmse_log", "delta1", "delta2", "delta3",
              "coverage", "non-glass.abs_rel", "non-glass.delta1", "glass.within_0_15m",
              "glass-facing.within_0_15m", "dark.abs_rel")
HIGHER_BETTER = ("delta", "coverage", "within")


def _better_high(col: str) -> bool:
    return any(k in col for k in HIGHER_BETTER)


def write_reports(spec, out: Path) -> list[Path]:
    from mmfusion.bench.run import read_cells

    out = Path(out)
    if not (out / "cells").is_dir():
        return []
    rows = read_cells(out)
    cols = list(ID_COLS)
    for r in rows:
        cols += [k for k in r if k not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})
    written = [write_text(out / "results.csv", buf.getvalue()),
               write_text(out / "report.md", _markdown(rows) + "\n" + summary_markdown(rows))]
    for scene in sorted({r["scene"] for r in rows}):
        written += scene_figures(out, scene, [r for r in rows if r["scene"] == scene])
    return written


def _fmt(v) -> str:
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3f}"


def _markdown(rows: list[dict]) -> str:
    lines = ["# mmfusion bench", "",
             "Depth metrics of each fuser (AbsRel, SqRel [m], RMSE [m], RMSE log, delta < 1.25^k), "
             "overall and per region; best value of each column in bold. "
             "`rgb` with a relative net is an oracle (scale/shift fitted to ground truth).", ""]
    for scene in sorted({r["scene"] for r in rows}):
        sr = [r for r in rows if r["scene"] == scene]
        cols = [c for c in TABLE_COLS if any(r.get(c) is not None for r in sr)]
        best = {}
        for c in cols:
            vals = [r[c] for r in sr if r.get(c) is not None]
            if vals:
                best[c] = max(vals) if _better_high(c) else min(vals)
        lines += [f"## {scene}", "", "| lights | seed | fuser | " + " | ".join(cols) + " |",
                  "|" + "---|" * (3 + len(cols))]
        for r in sr:
            cells = []
            for c in cols:
                s = _fmt(r.get(c))
                cells.append(f"**{s}**" if s and r.get(c) == best.get(c) else s)
            lines.append(f"| {r['lights']} | {r['seed']} | {r['fuser']} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _get(rows: list[dict], scene: str, lights: str, seed, fuser: str, col: str):
    for r in rows:
        if (r["scene"], r["lights"], r["seed"], r["fuser"]) == (scene, lights, seed, fuser):
            v = r.get(col)
            return None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)
    return None


def summary_rows(rows: list[dict]) -> list[dict]:
    """Per (scene, lighting, seed): how ``fused`` compares with the baselines.

    ``beats_mmwave`` / ``beats_rgb``: lower ``abs_rel`` and a ``delta1`` at least as high
    (delta1 saturates at 1: two maps with every pixel within 25 % tie there);
    ``vs_global_ls``: relative change of ``abs_rel`` against ``global-ls`` (-0.30 = 30 %
    lower); ``glass_ok``: ``glass.within_0_15m`` at least both baselines' (None without
    glass); ``off_over_on``: ``abs_rel`` with the lights off over the same scene and seed
    lit (None for lit rows or without a lit row). ``None`` where a fuser is missing.
    """
    groups = sorted({(r["scene"], r["lights"], r["seed"]) for r in rows})
    out = [_summary_row(rows, *grp) for grp in groups]
    return [r for r in out if r is not None]


def _summary_row(rows: list[dict], scene: str, lights: str, seed) -> dict | None:
    def g(fuser, col, lt=lights):
        return _get(rows, scene, lt, seed, fuser, col)

    f_ar, f_d1 = g("fused", "abs_rel"), g("fused", "delta1")
    if f_ar is None:
        return None
    beats = {}
    for base in ("mmwave", "rgb"):
        b_ar, b_d1 = g(base, "abs_rel"), g(base, "delta1")
        ok = None not in (b_ar, b_d1, f_d1)
        beats[base] = (f_ar < b_ar and f_d1 >= b_d1) if ok else None
    gls = g("global-ls", "abs_rel")
    fg = g("fused", "glass.within_0_15m")
    bases = [g(b, "glass.within_0_15m") for b in ("mmwave", "rgb")]
    lit = g("fused", "abs_rel", "on") if lights == "off" else None
    return {"scene": scene, "lights": lights, "seed": seed, "fused_abs_rel": f_ar,
            "fused_delta1": f_d1, "beats_mmwave": beats["mmwave"], "beats_rgb": beats["rgb"],
            "vs_global_ls": None if not gls else f_ar / gls - 1.0,
            "fused_glass_within": fg,
            "glass_ok": None if fg is None or None in bases else fg >= max(bases),
            "off_over_on": None if not lit else f_ar / lit}


def summary_markdown(rows: list[dict]) -> str:
    """The table of :func:`summary_rows` (yes / no / blank)."""
    def yn(v):
        return "" if v is None else ("yes" if v else "**no**")

    lines = ["## fused against the baselines", "",
             "`beats`: lower AbsRel and delta1 at least as high; `vs global-ls`: AbsRel change; "
             "`glass >= baselines`: within 0.15 m on glass at least mmwave's and rgb's; "
             "`off / on`: AbsRel lights off over lit.", "",
             "| scene | lights | seed | fused AbsRel | fused delta1 | beats mmwave | beats rgb | "
             "vs global-ls | glass within 0.15 m | glass >= baselines | off / on |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in summary_rows(rows):
        vg = "" if r["vs_global_ls"] is None else f"{100 * r['vs_global_ls']:+.0f} %"
        oo = "" if r["off_over_on"] is None else f"{r['off_over_on']:.2f}"
        lines.append(f"| {r['scene']} | {r['lights']} | {r['seed']} | {_fmt(r['fused_abs_rel'])} | "
                     f"{_fmt(r['fused_delta1'])} | {yn(r['beats_mmwave'])} | {yn(r['beats_rgb'])} | "
                     f"{vg} | {_fmt(r['fused_glass_within'])} | {yn(r['glass_ok'])} | {oo} |")
    return "\n".join(lines) + "\n"


def scene_figures(out: Path, scene: str, rows: list[dict]) -> list[Path]:
    """One figure per scene and lighting: RGB | mmWave | RGB net | fused | ground truth,
    the absolute error maps of mmwave / rgb / global-ls / fused and the fused source map;
    one shared depth colour bar [m] per row."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mmfusion.fuse.figures import draw_source

    cells = Path(out) / "cells"
    written = []
    for lights, seed in sorted({(r["lights"], r["seed"]) for r in rows}):
        g = cells / f"{scene}__{lights}__s{seed}.npz"
        if not g.exists():
            continue
        grp = _load(g)
        maps = {}
        for f in ("mmwave", "rgb", "global-ls", "fused"):
            p = cells / f"{scene}__{lights}__s{seed}__{f}.npz"
            if p.exists():
                maps[f] = _load(p)
        gt = grp["gt"]
        vmax = float(np.nanpercentile(gt, 99)) if np.isfinite(gt).any() else 1.0
        fig, ax = plt.subplots(2, 5, figsize=(22, 6.5), constrained_layout=True)
        top = [("RGB", grp["rgb"] if grp["rgb"].size else None), ("mmWave", grp["mmwave"]),
               ("RGB net (rgb fuser)", maps["rgb"]["depth"] if "rgb" in maps else None),
               ("fused", maps["fused"]["depth"] if "fused" in maps else None),
               ("ground truth", gt)]
        im = None
        for a, (title, img) in zip(ax[0], top, strict=True):
            a.set_title(title)
            a.axis("off")
            if img is None:
                continue
            if img.ndim == 3:
                a.imshow(img)
            else:
                im = a.imshow(img, cmap="turbo", vmin=0, vmax=vmax)
        if im is not None:
            fig.colorbar(im, ax=ax[0].tolist(), label="depth [m]", shrink=0.9)
        em = None
        for a, f in zip(ax[1][:4], ("mmwave", "rgb", "global-ls", "fused"), strict=True):
            a.set_title(f"|error| {f}")
            a.axis("off")
            if f in maps:
                em = a.imshow(np.abs(maps[f]["depth"] - gt), cmap="magma", vmin=0, vmax=0.25 * vmax)
        if em is not None:
            fig.colorbar(em, ax=ax[1][:4].tolist(), label="|error| [m]", shrink=0.9)
        if "fused" in maps:
            draw_source(ax[1][4], maps["fused"]["source"])
        ax[1][4].set_title("fused source")
        ax[1][4].axis("off")
        fig.suptitle(f"{scene}, lights {lights}, seed {seed}")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=70)
        plt.close(fig)
        written.append(write_bytes(Path(out) / f"{scene}_{lights}_s{seed}.png", buf.getvalue()))
    return written


def _load(path: Path) -> dict:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}

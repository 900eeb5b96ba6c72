"""The bench's fused-against-baselines summary (mmfusion.bench.report.summary_rows) on
hand-made rows whose answers are known."""

from __future__ import annotations

import pytest

from mmfusion.bench.report import summary_markdown, summary_rows


def _row(lights, fuser, ar, d1, glass=None):
    r = {"scene": "s", "lights": lights, "seed": 0, "fuser": fuser, "abs_rel": ar, "delta1": d1}
    if glass is not None:
        r["glass.within_0_15m"] = glass
    return r


def test_summary_against_hand_computed_answers():
    rows = [_row("on", "mmwave", 0.10, 0.90, 0.5), _row("on", "rgb", 0.20, 0.80, 0.1),
            _row("on", "global-ls", 0.16, 0.85, 0.2), _row("on", "fused", 0.08, 0.95, 0.6),
            _row("off", "mmwave", 0.10, 0.90, 0.5), _row("off", "rgb", 0.50, 0.10, 0.0),
            _row("off", "global-ls", 0.40, 0.30, 0.0), _row("off", "fused", 0.12, 0.91, 0.4)]
    by = {r["lights"]: r for r in summary_rows(rows)}
    on, off = by["on"], by["off"]
    assert on["beats_mmwave"] and on["beats_rgb"] and on["glass_ok"]
    assert on["vs_global_ls"] == pytest.approx(0.08 / 0.16 - 1.0)
    assert on["off_over_on"] is None
    # lights off: a higher AbsRel than mmwave (0.12 > 0.10) is not "beats"
    assert off["beats_mmwave"] is False and off["beats_rgb"] is True
    assert off["glass_ok"] is False  # 0.4 < mmwave's 0.5
    assert off["off_over_on"] == pytest.approx(0.12 / 0.08)
    md = summary_markdown(rows)
    assert "| s | off | 0 | 0.120 | 0.910 | **no** | yes | -70 % | 0.400 | **no** | 1.50 |" in md


def test_summary_skips_what_is_missing():
    rows = [_row("on", "fused", 0.1, 0.9), _row("on", "mmwave", 0.2, 0.8)]
    (r,) = summary_rows(rows)
    assert r["beats_mmwave"] is True and r["beats_rgb"] is None and r["vs_global_ls"] is None
    assert r["glass_ok"] is None
    assert summary_rows([_row("on", "mmwave", 0.2, 0.8)]) == []
    # delta1 saturates at 1: a lower AbsRel at equal delta1 = 1 still beats
    (r,) = summary_rows([_row("on", "fused", 0.01, 1.0), _row("on", "mmwave", 0.02, 1.0)])
    assert r["beats_mmwave"] is True

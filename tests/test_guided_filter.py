"""The fast guided filter on OpenCV (mmfusion.fuse.guided_filter) is kornia's
``guided_blur`` pixel for pixel, for a luma and a colour guide; and a colour guide keeps
an edge between two surfaces of one luma that a luma guide cannot see."""

from __future__ import annotations

import cv2
import kornia
import numpy as np
import pytest
import torch

from mmfusion.fuse.guided_filter import fast_guided_filter
from mmfusion.fuse.spread import guided


def _kornia(guide: np.ndarray, src: np.ndarray, k: int, eps: float, s: int) -> np.ndarray:
    g = torch.from_numpy(guide)
    g = g[None, None] if g.ndim == 2 else g.permute(2, 0, 1)[None]
    out = kornia.filters.guided_blur(g, torch.from_numpy(src)[None, None], (k, k), eps, subsample=s,
                                     separable=True)
    return out[0, 0].numpy()


@pytest.mark.parametrize("shape", [(90, 160), (91, 157)])
@pytest.mark.parametrize("channels", [1, 3])
@pytest.mark.parametrize("k,s", [(13, 4), (9, 4), (25, 4), (5, 1), (13, 1), (7, 3)])
def test_equals_kornia(shape, channels, k, s):
    """Random smooth guide and input (sizes that are and are not multiples of the
    subsampling): the two filters agree within 1e-5 (float32 rounding of values in
    [0, 1])."""
    rng = np.random.default_rng(k * 10 + s + channels)
    h, w = shape
    guide = cv2.GaussianBlur(rng.random((h, w, 3)).astype(np.float32), (0, 0), 2.0)
    if channels == 1:
        guide = np.ascontiguousarray(guide.mean(axis=2))
    src = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), 3.0)
    ref = _kornia(guide, src, k, 4e-3, s)
    got = fast_guided_filter(guide, src, k, 4e-3, s)
    assert got.shape == (h, w)
    assert np.max(np.abs(got - ref)) < 1e-5


def test_colour_guide_keeps_an_edge_of_one_luma():
    """A brown pillar (x < 80) before a grey wall of the same Rec. 601 luma; the input is
    a depth map smeared across the edge (2 m to 5 m over 8 px). Within 6 px of the edge,
    filtered with the colour image the mean error is under half the luma-guided one,
    which (a flat guide: no edge to follow) smears it further, by more than 0.6 m."""
    h, w = 60, 160
    brown = np.array([0.55, 0.38, 0.22], np.float32)
    luma = float(brown @ np.array([0.299, 0.587, 0.114], np.float32))
    rgb = np.empty((h, w, 3), np.float32)
    rgb[:, :80] = brown
    rgb[:, 80:] = luma
    x = np.arange(w)
    truth = (np.where(x < 80, 2.0, 5.0) * np.ones((h, 1))).astype(np.float32)
    smeared = (np.clip(2.0 + 3.0 * (x - 76) / 8.0, 2.0, 5.0) * np.ones((h, 1))).astype(np.float32)
    gray = cv2.cvtColor((rgb * 255).astype(np.uint8), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255
    assert np.ptp(gray) <= 1 / 255  # the luma shows no edge
    band = slice(74, 86)
    err_colour = float(np.mean(np.abs(guided(rgb, smeared, 8, 1e-4) - truth)[:, band]))
    err_luma = float(np.mean(np.abs(guided(gray, smeared, 8, 1e-4) - truth)[:, band]))
    assert err_luma > 0.6
    assert err_colour < 0.5 * err_luma


def test_nan_stays_nan():
    """NaN in the input comes back NaN where it was, and finite elsewhere."""
    rng = np.random.default_rng(1)
    src = rng.random((40, 64)).astype(np.float32)
    src[10:14, 20:30] = np.nan
    out = guided(rng.random((40, 64, 3)).astype(np.float32), src, 4, 4e-3)
    assert np.array_equal(np.isnan(out), np.isnan(src))

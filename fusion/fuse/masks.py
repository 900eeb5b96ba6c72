"""Where the RGB net cannot be trusted: dark or noisy image regions.

The local noise level of the image is Immerkær's estimator (J. Immerkær, "Fast noise
variance estimation", CVIU 1996): the image convolved with the mask
[[1, -2, 1], [-2, 4, -2], [1, -2, 1]] (which cancels locally linear image structure),
sigma = sqrt(pi / 2) / 6 * mean |result|, averaged here over a box around each pixel.
The local signal-to-noise ratio is the local mean luma over that sigma. A well-lit frame
has a high luma and an SNR of several (texture counts as "noise" in the estimator, so a
textured lit wall still scores > 4); a dark frame after auto-gain has a low luma and an
SNR near 1. Both terms are soft ramps in [0, 1].
"""

from __future__ import annotations

import cv2
import numpy as np

DARK_LUMA = (0.03, 0.12)
"""Local mean luma [0, 1] below which RGB is unreliable / above which it is trusted."""
DARK_SNR = (1.5, 4.0)
"""Local SNR below which RGB is unreliable / above which it is trusted."""
_IMMERKAER = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)


def ramp(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """0 below ``lo``, 1 above ``hi``, linear between."""
    return np.clip((np.asarray(x, dtype=np.float32) - lo) / (hi - lo), 0.0, 1.0)


def noise_sigma(gray: np.ndarray) -> float:
    """Immerkaer's estimate of the white-noise std of a whole image (units of ``gray``)."""
    g = np.ascontiguousarray(gray, dtype=np.float32)
    resp = np.abs(cv2.filter2D(g, -1, _IMMERKAER, borderType=cv2.BORDER_REFLECT))
    return float(np.sqrt(np.pi / 2.0) / 6.0 * resp.mean())


def local_snr(gray: np.ndarray, radius_px: int) -> tuple[np.ndarray, np.ndarray]:
    """``(mean luma, SNR)`` ``[H, W] float32`` over boxes of side 2 radius + 1."""
    k = 2 * max(1, int(radius_px)) + 1
    g = np.ascontiguousarray(gray, dtype=np.float32)
    mean = cv2.blur(g, (k, k))
    resp = np.abs(cv2.filter2D(g, -1, _IMMERKAER, borderType=cv2.BORDER_REFLECT))
    sigma = np.float32(np.sqrt(np.pi / 2.0) / 6.0) * cv2.blur(resp, (k, k)) + 1e-4
    return mean, mean / sigma


def rgb_lit(gray: np.ndarray, radius_px: int, luma=DARK_LUMA, snr=DARK_SNR) -> np.ndarray:
    """``[H, W] float32`` in [0, 1]: 1 where the image is bright and clean enough for the
    net, 0 where it is dark or noisy."""
    mean, s = local_snr(gray, radius_px)
    return ramp(mean, *luma) * ramp(s, *snr)


LIT_CONTEXT = 0.01
"""Smallest lit region [share of the image's pixels] whose net depth says what lies
behind a pane: a lamp or a screen seen alone in a dark frame gives the net no context
(at the net's 160x90 input, 1 % of the image is 144 of its pixels, 12x12)."""


def lit_with_context(lit: np.ndarray, min_share: float = LIT_CONTEXT) -> np.ndarray:
    """``[H, W] float32``: ``lit`` (in [0, 1]) where its lit pixels (>= 0.5) form a
    connected region (8-connected) of at least ``min_share`` of the image, 0 elsewhere:
    the small lit islands of a dark frame count as dark (a frame with no dark pixel is
    one lit region: ``lit`` itself, without labelling it)."""
    if not np.any(lit < 0.5):
        return np.asarray(lit, np.float32)
    n, lab, stats, _ = cv2.connectedComponentsWithStats((lit >= 0.5).astype(np.uint8), connectivity=8)
    big = stats[:, cv2.CC_STAT_AREA] >= min_share * lit.size
    big[0] = False
    return np.where(big[lab], lit, 0.0).astype(np.float32)

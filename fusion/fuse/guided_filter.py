"""The fast guided filter (He, Sun & Tang 2013; He & Sun 2015) on OpenCV's box filters.

The filter fits, in every box of side k around a pixel, the input p as a linear function
of the guide I (one channel, or three: a colour image), q = a . I + b, with the
regularisation ``eps`` on a, and averages the coefficients of the boxes that hold the
pixel. The fast variant fits them on the guide and input subsampled by s (box side
(k - 1) // s + 1) and upsamples the averaged coefficients bilinearly.

It is the same filter as kornia's ``guided_blur`` with ``subsample=s``, pixel for pixel:
the same subsampled pixels, box anchor ((k - 1) // 2), reflected border and bilinear
upsampling (``tests/test_guided_filter.py`` checks it to 1e-5 against kornia). It is
written on OpenCV because torch's single-threaded bilinear upsampling and batched 3x3
solves made kornia's 3.6 ms (luma) and 14.6 ms (colour) per 640x360 map, against 0.7 and
4.3 ms here: the fused fuser filters two maps per frame on a 100 ms budget.
"""

from __future__ import annotations

import cv2
import numpy as np


def subsample_index(size: int, s: int) -> np.ndarray:
    """``[max(size // s, 1)] int``: the pixels an axis of ``size`` keeps when subsampled
    by ``s``: pixel i is the one nearest ((i + 1/2) size / n - s / 2), n = size // s
    (a multiple of ``s``: pixel s i), so the bilinear upsampling puts it back in place."""
    n = max(size // s, 1)
    i = np.arange(n)
    return np.clip(((2 * i + 1) * size + n * (1 - s)) // (2 * n), 0, size - 1)


def fast_guided_filter(guide: np.ndarray, src: np.ndarray, kernel: int, eps: float, s: int = 1
                       ) -> np.ndarray:
    """``[H, W] float32``: ``src`` ``[H, W]`` filtered with ``guide`` ``[H, W]`` or
    ``[H, W, 3]`` (both finite, float32), box side ``kernel`` [px], regularisation
    ``eps`` [guide units^2], coefficients fitted at 1/``s`` resolution."""
    guide = np.asarray(guide, np.float32)
    src = np.asarray(src, np.float32)
    h, w = src.shape
    if s > 1:
        r, c = subsample_index(h, s), subsample_index(w, s)
        gs, ps = guide[r][:, c], src[r][:, c]
        k = (kernel - 1) // s + 1
    else:
        gs, ps, k = guide, src, kernel
    anchor = ((k - 1) // 2, (k - 1) // 2)

    def box(a: np.ndarray) -> np.ndarray:
        return cv2.boxFilter(np.ascontiguousarray(a), -1, (k, k), anchor=anchor, normalize=True,
                             borderType=cv2.BORDER_REFLECT_101)

    def up(a: np.ndarray) -> np.ndarray:
        return cv2.resize(a, (w, h), interpolation=cv2.INTER_LINEAR) if s > 1 else a

    mean_p = box(ps)
    if guide.ndim == 2:
        mean_i = box(gs)
        var = box(gs * gs) - mean_i * mean_i
        a = (box(gs * ps) - mean_i * mean_p) / (var + np.float32(eps))
        b = mean_p - a * mean_i
        return up(box(a)) * guide + up(box(b))
    if guide.shape[2] != 3:
        raise ValueError(f"guide: 1 or 3 channels, got {guide.shape[2]}")
    mean_i = box(gs)
    cov = box(gs * ps[..., None]) - mean_i * mean_p[..., None]
    sig = {}
    for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
        reg = np.float32(eps if i == j else 0.0)
        sig[i, j] = box(gs[..., i] * gs[..., j]) - mean_i[..., i] * mean_i[..., j] + reg
    s00, s01, s02, s11, s12, s22 = sig.values()
    # a = Sigma^-1 cov by the symmetric 3x3 matrix's cofactors
    c00, c01, c02 = s11 * s22 - s12 * s12, s02 * s12 - s01 * s22, s01 * s12 - s02 * s11
    c11, c12, c22 = s00 * s22 - s02 * s02, s01 * s02 - s00 * s12, s00 * s11 - s01 * s01
    det = s00 * c00 + s01 * c01 + s02 * c02
    x, y, z = cov[..., 0], cov[..., 1], cov[..., 2]
    a = np.stack([c00 * x + c01 * y + c02 * z, c01 * x + c11 * y + c12 * z,
                  c02 * x + c12 * y + c22 * z], axis=-1) / det[..., None]
    b = mean_p - np.sum(a * mean_i, axis=-1)
    ma, mb = up(box(a)), up(box(b))
    return ma[..., 0] * guide[..., 0] + ma[..., 1] * guide[..., 1] + ma[..., 2] * guide[..., 2] + mb

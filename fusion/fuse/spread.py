"""Sparse samples spread to a dense map on the image, edge-aware.

:func:`splat` puts weighted sample values on their pixels; :func:`normalized_blur` is
normalized convolution (Knutsson & Westin 1993): blur(w v) / blur(w) with a Gaussian
(OpenCV ``GaussianBlur``), which fills the gaps between samples of any layout (grid,
oversampled, DFT beams off the grid, missing beams) with a weighted local mean, and
returns the local weight density beside it. :func:`guided` is the (fast) guided filter of
He et al. 2013 with the image (colour or luma) as guide
(:mod:`mmfusion.fuse.guided_filter`), which makes a smooth map follow the image's edges.
"""

from __future__ import annotations

import cv2
import numpy as np

from mmfusion.fuse.align import sample_image
from mmfusion.fuse.guided_filter import fast_guided_filter

TINY = 1e-12


def gray01(rgb: np.ndarray) -> np.ndarray:
    """``[H, W] float32`` luma in [0, 1] of an ``[H, W, 3] uint8`` image (Rec. 601)."""
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0


def splat(shape: tuple[int, int], uv: np.ndarray, values: np.ndarray, weights: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray]:
    """``(sum w v, sum w)`` per pixel, ``[H, W] float64`` each, samples at the pixel
    holding their ``uv`` [px]."""
    h, w = shape
    j = np.clip(np.floor(uv[:, 0]).astype(np.int64), 0, w - 1)
    i = np.clip(np.floor(uv[:, 1]).astype(np.int64), 0, h - 1)
    flat = i * w + j
    num = np.bincount(flat, weights=weights * values, minlength=h * w).reshape(h, w)
    den = np.bincount(flat, weights=weights, minlength=h * w).reshape(h, w)
    return num, den


def _coarse_grid(shape: tuple[int, int], sigma_px: float, min_factor: int = 1
                 ) -> tuple[int, tuple[int, int], float]:
    """``(f, (hc, wc), sigma_c)``: the coarsening factor (the integer part of sigma / 2,
    ``min_factor`` to 4), the coarse grid's shape and the Gaussian's std on it [coarse
    cells]."""
    f = int(np.clip(sigma_px // 2, min_factor, 4))
    return f, (-(-shape[0] // f), -(-shape[1] // f)), sigma_px / f


def _coarse_sums(coarse: tuple[int, int], f: int, sigma_c: float, uv, values, weights
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``(blur(w v), blur(w))`` on the coarse grid, ``float32`` each: the samples splatted
    at ``uv / f`` and blurred by a Gaussian of std ``sigma_c`` coarse cells."""
    num, den = splat(coarse, uv / f, values, weights)
    return tuple(cv2.GaussianBlur(a.astype(np.float32), (0, 0), sigma_c, borderType=cv2.BORDER_REFLECT)
                 for a in (num, den))


def _usable_sums(shape, uv, values, weights, sigma_px: float, min_factor: int = 1):
    """``(f, (hc, wc), sigma_c, blur(w v), blur(w))`` on the coarse grid of
    :func:`_coarse_grid`, from the samples with a finite value and a finite positive
    weight."""
    f, coarse, sc = _coarse_grid(shape, sigma_px, min_factor)
    ok = np.isfinite(values) & np.isfinite(weights) & (weights > 0)
    return (f, coarse, sc, *_coarse_sums(coarse, f, sc, uv[ok], values[ok], weights[ok]))


def normalized_blur(shape, uv, values, weights, sigma_px: float, min_factor: int = 1
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Dense ``[H, W] float32`` weighted local mean of the samples (NaN where no weight
    reaches) and the blurred weight density ``[H, W] float32`` (Gaussian of std
    ``sigma_px`` [px]; 1 = one unit-weight sample per sigma^2 2 pi).

    For speed the sums are splatted and blurred on a grid ``f`` times coarser (f = the
    integer part of sigma / 2, ``min_factor`` to 4) and resized back bilinearly: the
    Gaussian is then at least 2 coarse cells wide (unless ``min_factor`` asks for more),
    so the coarse grid resolves it."""
    h, w = shape
    f, (hc, wc), sc, num, den = _usable_sums(shape, uv, values, weights, sigma_px, min_factor)
    if f > 1:
        # coarse cell centres sit at (i + 1/2) f, cv2.resize's own convention
        num = cv2.resize(num, (wc * f, hc * f), interpolation=cv2.INTER_LINEAR)[:h, :w]
        den = cv2.resize(den, (wc * f, hc * f), interpolation=cv2.INTER_LINEAR)[:h, :w]
    peak = 1.0 / (2.0 * np.pi * sc**2)  # density of one unit sample at its centre
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(den > 1e-4 * peak, num / den, np.nan)
    return out.astype(np.float32), (den / peak).astype(np.float32)


def normalized_blur_at(shape, uv, values, weights, sigma_px: float, at_uv: np.ndarray
                       ) -> np.ndarray:
    """``[Q]``: the map of :func:`normalized_blur` read at the pixels holding ``at_uv``
    ``[Q, 2]`` [px] (as :func:`~mmfusion.fuse.align.sample_image` reads it), without
    making the full-size map: the coarse sums are read bilinearly at those pixels'
    centres, as the resize to full size would. NaN where no weight reaches."""
    h, w = shape
    f, (hc, wc), sc, num, den = _usable_sums(shape, uv, values, weights, sigma_px)
    j = np.clip(np.floor(at_uv[:, 0]), 0, w - 1)
    i = np.clip(np.floor(at_uv[:, 1]), 0, h - 1)
    # pixel centre on the coarse grid (cell centres at (k + 1/2) f), clamped at the border
    x = np.clip((j + 0.5) / f - 0.5, 0, wc - 1)
    y = np.clip((i + 0.5) / f - 0.5, 0, hc - 1)
    x0 = np.minimum(np.floor(x).astype(np.int64), wc - 1)
    y0 = np.minimum(np.floor(y).astype(np.int64), hc - 1)
    x1, y1 = np.minimum(x0 + 1, wc - 1), np.minimum(y0 + 1, hc - 1)
    fx, fy = x - x0, y - y0

    def read(a):
        return ((1 - fy) * ((1 - fx) * a[y0, x0] + fx * a[y0, x1])
                + fy * ((1 - fx) * a[y1, x0] + fx * a[y1, x1]))

    nk, dk = read(num), read(den)
    peak = 1.0 / (2.0 * np.pi * sc**2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(dk > 1e-4 * peak, nk / dk, np.nan)


def guided(guide: np.ndarray, src: np.ndarray, radius_px: float, eps: float,
           subsample: int = 4) -> np.ndarray:
    """``src`` ``[H, W]`` filtered by the guided filter with ``guide`` ``[H, W]`` or
    ``[H, W, 3]`` (a colour guide: the local linear model on all three channels; box of
    side 2 radius + 1, regularisation ``eps`` in guide units^2, the fast variant fitting
    the coefficients at 1/``subsample`` resolution:
    :func:`mmfusion.fuse.guided_filter.fast_guided_filter`, kornia's ``guided_blur``).
    NaN in ``src`` is left NaN (filled by the median for the filter)."""
    bad = ~np.isfinite(src)
    fill = 0.0 if np.all(bad) else float(np.median(src[~bad])) if bad.any() else 0.0
    k = 2 * max(1, int(round(radius_px))) + 1
    sub = max(1, min(subsample, k // 2))
    res = fast_guided_filter(guide, np.where(bad, fill, src), k, float(eps), sub)
    res[bad] = np.nan
    return res


def guided_blur_by_depth(shape, uv, values, weights, sigma_px: float, guide_log: np.ndarray,
                         sigma_log: float) -> tuple[np.ndarray, np.ndarray]:
    """Normalized convolution that does not mix depths: a sample counts at a pixel with
    its spatial Gaussian weight (std ``sigma_px`` [px]) times
    exp(-(g_k - g(p))^2 / (2 ``sigma_log``^2)), g = the guide ``guide_log`` ``[H, W]`` (a
    log-depth, e.g. ln of the aligned net depth) at the pixel and at the sample's pixel.

    A joint bilateral filter of sparse samples on a bilateral grid (Paris & Durand 2006):
    the guide's range is cut into levels ``sigma_log`` apart; each level holds the
    samples weighted by their Gaussian distance to it, splatted and blurred on the coarse
    grid of :func:`normalized_blur`; each pixel reads the two levels around its own guide
    value (bilinear in the image, linear between levels; ``cv2.remap`` on the levels
    stacked in one atlas). So a pillar's samples fill the pillar and the wall's the
    wall, where a plain blur averages across the edge. Pixels whose guide is not finite,
    or that no sample of their depth reaches, get the plain :func:`normalized_blur`.
    Returns the map and the weight density as :func:`normalized_blur` does."""
    plain, dens = normalized_blur(shape, uv, values, weights, sigma_px)
    g = np.asarray(guide_log, np.float32)
    fin = np.isfinite(g)
    if not fin.any() or not sigma_log > 0:
        return plain, dens
    h, w = shape
    gk = sample_image(g, uv)
    ok = np.isfinite(values) & np.isfinite(weights) & (weights > 0) & np.isfinite(gk)
    uv, values, weights, gk = uv[ok], values[ok], weights[ok], gk[ok]
    if not uv.shape[0]:
        return plain, dens
    # levels only where samples are (a pixel 4 sigma beyond every sample's guide value
    # gets the plain spread anyway), so an extreme guide value costs no levels
    lo = max(float(np.min(g[fin])), float(np.min(gk)) - 4.0 * sigma_log)
    hi = min(float(np.max(g[fin])), float(np.max(gk)) + 4.0 * sigma_log)
    fin &= (g >= lo) & (g <= hi)
    n = int(np.ceil(max(hi - lo, 0.0) / sigma_log)) + 2
    f, (hc, wc), sc = _coarse_grid(shape, sigma_px)
    tile = hc + 2  # one replicated row above and below each level, so remap does not bleed
    num = np.zeros((n * tile, wc), np.float32)
    den = np.zeros((n * tile, wc), np.float32)
    for b in range(n):
        wb = weights * np.exp(-0.5 * ((gk - (lo + b * sigma_log)) / sigma_log) ** 2)
        if not np.any(wb > 1e-6):
            continue
        for blur, dst in zip(_coarse_sums((hc, wc), f, sc, uv, values, wb), (num, den), strict=True):
            dst[b * tile + 1:(b + 1) * tile - 1] = blur
            dst[b * tile] = blur[0]
            dst[(b + 1) * tile - 1] = blur[-1]
    pos = np.clip((np.where(fin, g, lo) - lo) / sigma_log, 0, n - 1.001)
    b0 = np.floor(pos)
    frac = (pos - b0).astype(np.float32)
    xc = np.broadcast_to(((np.arange(w) + 0.5) / f - 0.5).astype(np.float32)[None, :], (h, w))
    yc = np.clip((np.arange(h) + 0.5) / f - 0.5, 0, hc - 1).astype(np.float32)[:, None]
    parts = []
    for lev in (b0, b0 + 1):
        ya = (lev * tile + 1 + yc).astype(np.float32)
        parts.append([cv2.remap(a, xc, ya, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
                      for a in (num, den)])
    (n0, d0), (n1, d1) = parts
    nn = (1 - frac) * n0 + frac * n1
    dd = (1 - frac) * d0 + frac * d1
    peak = 1.0 / (2.0 * np.pi * sc**2)
    reach = fin & (dd > 1e-3 * peak)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(reach, nn / dd, plain)
    return out.astype(np.float32), np.where(reach, dd / peak, dens).astype(np.float32)


def nearest_sample_map(shape: tuple[int, int], uv: np.ndarray, values: np.ndarray, scale: int = 1
                       ) -> np.ndarray:
    """``[H, W] float32``: each pixel the value of the sample nearest to it on the image
    (the Voronoi cells of the samples' ``uv`` [px]; OpenCV's labelled
    ``distanceTransform``, 5x5 chamfer distances), made on a grid ``scale`` times coarser
    and copied back to full size (its cell borders placed within ``scale`` px); NaN
    everywhere without a sample."""
    h, w = shape
    if len(values) == 0:
        return np.full(shape, np.nan, np.float32)
    hs, ws = -(-h // scale), -(-w // scale)
    j = np.clip(np.floor(uv[:, 0] / scale).astype(np.int64), 0, ws - 1)
    i = np.clip(np.floor(uv[:, 1] / scale).astype(np.int64), 0, hs - 1)
    free = np.ones((hs, ws), np.uint8)
    free[i, j] = 0
    _, lab = cv2.distanceTransformWithLabels(free, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    # labels number the zero pixels 1.. in row-major order; the last sample on a pixel wins
    order = np.flatnonzero(free.reshape(-1) == 0)
    per_px = np.empty(hs * ws, np.float32)
    per_px[i * ws + j] = values
    table = np.concatenate([[np.nan], per_px[order]]).astype(np.float32)
    out = table[lab]
    if scale > 1:
        out = cv2.resize(out, (ws * scale, hs * scale), interpolation=cv2.INTER_NEAREST)[:h, :w]
    return out


def coarse_guided_blur_by_depth(shape, uv, values, weights, sigma_px: float, guide_log: np.ndarray,
                                sigma_log: float, scale: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`guided_blur_by_depth` on a grid ``scale`` times coarser than ``shape`` (the
    guide read at the nearest pixel, the samples and ``sigma_px`` scaled), the map and
    density resized back bilinearly: the same spread at 1/``scale``^2 of the per-pixel
    work, its depth edges placed within ``scale`` px."""
    h, w = shape
    hs, ws = -(-h // scale), -(-w // scale)
    g = cv2.resize(np.asarray(guide_log, np.float32), (ws, hs), interpolation=cv2.INTER_NEAREST)
    out = guided_blur_by_depth((hs, ws), uv / scale, values, weights, sigma_px / scale, g, sigma_log)
    return tuple(cv2.resize(a, (ws * scale, hs * scale), interpolation=cv2.INTER_LINEAR)[:h, :w] for a in out)

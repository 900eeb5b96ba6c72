"""Panes seen edge-on: glass walls along the line of sight, found by their edges.

A smooth pane returns a beam specularly only near head-on (:mod:`mmfusion.fuse.planes`).
A glass wall along the line of sight (the side wall of a glass room, a glass corridor)
meets every beam at a grazing angle, so no beam sees its specular point, and the camera
sees through it. What mmWave does see of it are its edges: where the pane meets the
floor and the ceiling (or its sill and head frames) it forms a dihedral corner, which
returns a beam from any direction. So an edge-on pane shows as two horizontal lines of
returns, its bottom and top edge, in one upright plane, with no return from the pane
between them while the beams that cross it there return from beyond it. An opaque wall
seen at the same angle returns from its whole face, at every height.

:func:`edge_on_panes` (up known):

1. edges: an upright plane is a line in the horizontal plane. In each height slab
   (:data:`SLAB_M`), a Hough transform of the returns' horizontal positions, over the
   normals that no beam meets head-on (none within
   :data:`~mmfusion.fuse.planes.CONE_DEG`: such a pane is found by its specular point
   instead, and the codebook's rows meet the floor and the ceiling along lines across
   the view that would pass for its edges), gives that slab's strongest lines (:data:`HOUGH_STEP_DEG`,
   :data:`HOUGH_BIN_M`, :data:`PEAKS_PER_SLAB`);
2. two lines of one plane at least :data:`MIN_HEIGHT_M` apart are a candidate (each
   line with its strongest such partner only: lines are taken strongest first); its
   line is refined to where the two slabs' returns are densest (:func:`refine_line`) and
   snapped to the normal of a plane known precisely (a pane found head-on, ``known``,
   whose own returns take no part) within :data:`SNAP_DEG`;
3. it is a pane when the returns on it (within
   :data:`~mmfusion.fuse.planes.SUPPORT_TOL`) form a bottom and a top band (within
   :data:`BAND_M` of their 5th and 95th percentiles) with at most
   :data:`MAX_MIDDLE_SHARE` of them between, each band of at least
   :data:`MIN_EDGE_RETURNS` returns over :data:`MIN_EDGE_EXTENT_M` (together
   :data:`MIN_EXTENT_M`) and standing out of the returns beside it
   (:data:`MIN_CONTRAST`: a dihedral corner; a line drawn across the floor holds the
   floor's returns and no more), when the plane lies at least :data:`MIN_OFFSET_M`
   from the array (each codebook column meets the floor and the ceiling along a line
   through the device), and when, of the beams crossing it between its edges, at least
   :data:`MIN_BEYOND_SHARE` return from beyond it and at most :data:`MAX_ON_SHARE`
   from the plane itself (the pane transmits; an opaque wall returns from its face);
4. a pane's returns are removed, and a line on which a found pane's edges lie is not
   tried again; at most :data:`MAX_PANES`.

The pane's region (:func:`pane_rectangle`) is the part of the image whose rays meet
the plane between its lowest and highest edge return, from :data:`BAND_M` past its
farthest edge return along the plane to the device's side (the edges are lost near
the device only because its beams meet floor and ceiling too steeply there). The
``fused`` fuser keeps the pixels there where both sensors see beyond the plane
(:func:`mmfusion.fuse.planes.behind_plane`); in the dark mmWave alone says what stands
in front of it, from the returns that can (:func:`may_occlude`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mmfusion.fuse.align import DepthSamples
from mmfusion.fuse.planes import CONE_DEG, SUPPORT_TOL, plane_depth

HOUGH_STEP_DEG = 0.5
"""Angle step of the Hough transform over the planes' normals [deg]."""
HOUGH_BIN_M = 0.05
"""Offset bin of the Hough transform [m]."""
SLAB_M = 0.2
"""Thickness of the height slabs in which the edges are sought [m]."""
PEAKS_PER_SLAB = 6
"""Strongest Hough lines taken per slab."""
MAX_PANES = 4
"""Most edge-on panes per frame."""
BAND_M = 0.3
"""Half-width of the bottom and top edge bands of heights [m]."""
MIN_HEIGHT_M = 1.0
"""Least height between a pane's bottom and top edge [m]."""
MIN_EDGE_RETURNS = 8
"""Fewest returns in each edge band."""
MIN_EDGE_EXTENT_M = 0.5
"""Least extent of each edge band along the plane [m] (furniture hides parts of the
bottom edge)."""
MIN_EXTENT_M = 1.0
"""Least extent of the two edge bands together along the plane [m]."""
MAX_MIDDLE_SHARE = 0.35
"""Largest share of the plane's returns between its edge bands (an opaque wall's face
returns at every height)."""
SNAP_DEG = 6.0
"""A pane's normal this close to a known plane's or its horizontal perpendicular [deg]
is snapped to it."""
REFINE_DEG = 3.0
"""Half-range of the normals searched when a plane is refined [deg]."""
REFINE_REACH_M = 1.0
"""Returns farther than this from a line [m] are left out of its refinement (turned by
:data:`REFINE_DEG`, a line moves 0.5 m at 10 m along it)."""
MIN_CONTRAST = 1.5
"""Least contrast of each edge (:func:`_contrast`): a line drawn across the floor at
random holds the floor's own returns and no more."""
FLANK_M = (0.3, 0.4, 0.5, 0.6)
"""Offsets [m] either side of an edge at which the returns around it are counted."""
MIN_OFFSET_M = 0.3
"""Least distance of a pane's plane from the array [m]. The beams of one column of the
codebook meet the floor and the ceiling along a line through the device, so every
upright plane through the device holds a bottom and a top line of returns; no pane
stands where the device is."""
SAME_PLANE = (3.0, 0.3)
"""Two planes whose normals differ by less than this [deg] and offsets by less than
this [m] are one (the second is not tried)."""
MIN_BEYOND_SHARE = 0.5
"""Least share of the beams crossing the pane between its edges that return from
beyond it (by more than :data:`~mmfusion.fuse.planes.SUPPORT_TOL`)."""
MAX_ON_SHARE = 0.2
"""Largest share of those beams that return from the plane itself."""


@dataclass(frozen=True)
class EdgeOnPane:
    """An upright plane n . X = c (camera frame; ``normal`` unit and horizontal,
    ``offset_m`` c > 0 [m]) bounded by its bottom and top edge: heights above the camera
    ``bottom_m`` < ``top_m`` [m] and ``along_m`` = (lo, hi), the extent along the plane
    [m] (coordinate along the horizontal unit vector ``along_dir`` in the plane; the
    array's own is ``origin_along_m``); ``seeds`` the samples on its plane (its edges'
    returns, mostly); ``confidence`` in [0, 1], the share of the beams crossing it
    between its edges that see beyond it."""

    normal: np.ndarray
    offset_m: float
    bottom_m: float
    top_m: float
    along_m: tuple[float, float]
    along_dir: np.ndarray
    origin_along_m: float
    seeds: np.ndarray
    confidence: float


def unit(v) -> np.ndarray:
    """``v`` (a vector) scaled to unit length, float64."""
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def horizontal_basis(up) -> np.ndarray:
    """``[2, 3]``: two orthonormal vectors perpendicular to ``up`` (camera frame)."""
    u = unit(up)
    a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    e1 = np.cross(u, a)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(u, e1)])


def fit_line(q: np.ndarray) -> tuple[np.ndarray, float]:
    """Total least squares line n . q = c through 2-D points ``[n, 2]``: (unit n, c)."""
    mean = q.mean(axis=0)
    n = np.linalg.svd(q - mean, full_matrices=False)[2][-1]
    return n, float(n @ mean)


def _head_on(dirs2: np.ndarray, n2: np.ndarray) -> np.ndarray:
    """``[A] bool``: which horizontal unit normals ``n2 [A, 2]`` some beam points within
    :data:`~mmfusion.fuse.planes.CONE_DEG` of, from the beams' horizontal components
    ``dirs2 [K, 2]`` (|d . n| = |d_h . n| for a horizontal n). The beams are first
    reduced to the longest horizontal component per :data:`HOUGH_STEP_DEG` of azimuth."""
    mag = np.linalg.norm(dirs2, axis=1)
    az = np.floor(np.degrees(np.arctan2(dirs2[:, 1], dirs2[:, 0])) / HOUGH_STEP_DEG).astype(np.int64)
    order = np.lexsort((-mag, az))
    first = np.ones(order.size, bool)
    first[1:] = az[order][1:] != az[order][:-1]
    rep = dirs2[order[first]]  # one beam per azimuth bin, the most horizontal
    return np.max(np.abs(rep @ n2.T), axis=0) >= np.cos(np.deg2rad(CONE_DEG))


def hough_peaks(proj: np.ndarray, min_votes: int, max_peaks: int = PEAKS_PER_SLAB
                ) -> list[tuple[int, float, int]]:
    """The strongest lines (angle index, offset [m], votes: points within 1.5 bins of
    the line) through 2-D points, given
    their projections ``proj [n, A]`` on the A unit line normals, with at least
    ``min_votes``, at most ``max_peaks``, one per plane (the bins of lines within
    :data:`SAME_PLANE` of a peak are suppressed)."""
    n_ang = proj.shape[1]
    lo = float(np.floor(proj.min() / HOUGH_BIN_M)) * HOUGH_BIN_M
    nb = int(np.ceil((proj.max() - lo) / HOUGH_BIN_M)) + 1
    b = ((proj - lo) * (1.0 / HOUGH_BIN_M)).astype(np.int32)
    np.clip(b, 0, nb - 1, out=b)
    b += (np.arange(n_ang, dtype=np.int32) * np.int32(nb))[None, :]
    acc = np.bincount(b.ravel(), minlength=n_ang * nb).reshape(n_ang, nb)
    # votes within one bin either side: a line's returns straddle bin boundaries
    acc3 = acc.copy()
    acc3[:, 1:] += acc[:, :-1]
    acc3[:, :-1] += acc[:, 1:]
    acc = acc3
    da = int(np.ceil(SAME_PLANE[0] / HOUGH_STEP_DEG))
    dj = int(np.ceil(SAME_PLANE[1] / HOUGH_BIN_M))
    out = []
    row_max = acc.max(axis=1)  # kept up to date: only the suppressed rows change
    for _ in range(max_peaks):
        a = int(np.argmax(row_max))  # the first of the largest: np.argmax(acc)'s order
        j = int(np.argmax(acc[a]))
        if acc[a, j] < min_votes:
            break
        out.append((a, lo + (j + 0.5) * HOUGH_BIN_M, int(acc[a, j])))
        rows = slice(max(0, a - da), a + da + 1)
        acc[rows, max(0, j - dj):j + dj + 1] = 0
        row_max[rows] = acc[rows].max(axis=1)
    return out


def _edge_lines(q: np.ndarray, n2: np.ndarray, height: np.ndarray) -> list[tuple[int, float, float, int]]:
    """Horizontal lines of returns: (angle index, offset [m], height [m], votes) of the
    Hough peaks of each height slab :data:`SLAB_M` thick (slabs overlap by half), from
    the returns' horizontal positions ``q [n, 2]`` [m], the line normals ``n2 [A, 2]``
    and the heights ``[n]`` [m]."""
    lines = []
    if height.size == 0:
        return lines
    order = np.argsort(height, kind="stable")
    hs, ps = height[order], q[order] @ n2.T  # sorted by height: a slab is a contiguous run
    for h0 in np.arange(hs[0], hs[-1], SLAB_M / 2):
        i0, i1 = np.searchsorted(hs, [h0, h0 + SLAB_M])
        if i1 - i0 >= MIN_EDGE_RETURNS:
            h_slab = float(0.5 * (hs[(i0 + i1 - 1) // 2] + hs[(i0 + i1) // 2]))  # sorted: the median
            lines += [(a, c, h_slab, v) for a, c, v in hough_peaks(ps[i0:i1], MIN_EDGE_RETURNS)]
    return lines


def edge_lines(samples: DepthSamples, up) -> tuple[np.ndarray, list] | None:
    """Step 1 of the module docstring: ``(n2, lines)``, the horizontal unit line normals
    searched ``[A, 2]`` (in :func:`horizontal_basis`) and the slabs' Hough lines
    (angle index, offset [m], height [m], votes), strongest first; None without ``up``
    or with too few returns. It needs the returns only, so the ``fused`` fuser runs it
    beside its other steps."""
    if up is None or samples.k < 2 * MIN_EDGE_RETURNS:
        return None
    u = unit(up)
    basis = horizontal_basis(u)
    ok = np.isfinite(samples.points_m).all(axis=1)
    ang = np.deg2rad(np.arange(0.0, 180.0, HOUGH_STEP_DEG))
    n2 = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    n2 = n2[~_head_on(samples.directions @ basis.T, n2)]
    if n2.shape[0] == 0 or ok.sum() < 2 * MIN_EDGE_RETURNS:
        return None
    pts = samples.points_m[ok]
    return n2, sorted(_edge_lines(pts @ basis.T, n2, pts @ u), key=lambda x: -x[3])


def edge_on_panes(samples: DepthSamples, up, known=(), lines=None) -> list[EdgeOnPane]:
    """The edge-on panes among the returns (module docstring); empty without ``up``.

    ``known``: planes (unit normal ``[3]``, offset [m], camera frame, n . X = c) already
    found precisely, such as the panes seen head-on (their normal is a beam's
    direction). The returns on them (within
    :data:`~mmfusion.fuse.planes.SUPPORT_TOL`) are theirs and are not taken for the
    edges of another pane; and since rooms are mostly rectangular, a pane's normal within
    :data:`SNAP_DEG` of a known plane's or of its horizontal perpendicular is taken to be
    that one (the edges' returns are too few and spread to give the angle that well).
    ``lines``: :func:`edge_lines` of the same samples and up, when already found."""
    if lines is None:
        lines = edge_lines(samples, up)
    if lines is None:
        return []
    n2, lines = lines
    u = unit(up)
    basis = horizontal_basis(u)
    ok = np.isfinite(samples.points_m).all(axis=1)
    q = samples.points_m @ basis.T  # [K, 2] horizontal position [m]
    height = samples.points_m @ u  # [K] above the camera [m]
    tol = np.maximum(SUPPORT_TOL[0], SUPPORT_TOL[1] * samples.depth_m)
    axes2 = []
    free = ok.copy()
    for normal, offset in known:
        h2 = basis @ np.asarray(normal, dtype=np.float64)
        if np.linalg.norm(h2) > 0.5:
            axes2.append(h2 / np.linalg.norm(h2))
        free &= ~(np.abs(samples.points_m @ np.asarray(normal, dtype=np.float64) - offset) <= tol)
    panes: list[EdgeOnPane] = []
    tried: list[tuple[np.ndarray, float]] = []
    la = np.array([x[0] for x in lines])
    lc = np.array([x[1] for x in lines])
    lh = np.array([x[2] for x in lines])
    for i, (a1, c1, h1, _) in enumerate(lines):
        if len(panes) >= MAX_PANES:
            break
        partner = ((np.abs(la - a1) <= 4) & (np.abs(lc - c1) <= 4 * HOUGH_BIN_M)
                   & (np.abs(lh - h1) >= MIN_HEIGHT_M))
        partner[:i + 1] = False
        if not partner.any() or seen_line(tried, n2[a1], c1):
            continue
        tried.append((n2[a1], c1))
        h2 = lh[np.argmax(partner)]  # the strongest partner (lines are strongest first)
        band = free & ((np.abs(height - h1) <= SLAB_M) | (np.abs(height - h2) <= SLAB_M))
        edges = band & (np.abs(q @ n2[a1] - c1) <= tol)
        if edges.sum() < 2 * MIN_EDGE_RETURNS:
            continue
        normal2, c = refine_line(q, band, *fit_line(q[edges]))
        snapped = _snap(normal2, axes2)
        if snapped is not None:  # same orientation as normal2, so c keeps its sign
            normal2, c = snapped, _shift(q[band] @ snapped, c)
        if any(np.median(np.abs(q[p.seeds] @ normal2 - c)) < SAME_PLANE[1] for p in panes):
            continue  # a found pane's edges lie on this line too: the same pane
        on = free & (np.abs(q @ normal2 - c) <= tol)
        pane = _test_plane(samples, normal2, c, on, q, height, basis, u, tol)
        if pane is not None:
            panes.append(pane)
            free &= ~on
    return panes


def _shift(r: np.ndarray, c) -> np.ndarray:
    """The offsets c (one per column of ``r`` ``[n, A]``, or a scalar for ``r`` ``[n]``)
    moved twice by the median of the residuals ``r - c`` within
    :data:`~mmfusion.fuse.planes.SUPPORT_TOL` (its fixed part) of them (toward the
    densest returns)."""
    r2 = r.reshape(r.shape[0], -1)
    c = np.broadcast_to(np.asarray(c, dtype=np.float64), (r2.shape[1],)).copy()
    for _ in range(2):
        d = r2 - c[None, :]
        near = np.abs(d) <= SUPPORT_TOL[0]
        has = near.any(axis=0)
        if not has.any():
            break
        k = near.sum(axis=0)
        rows = near.any(axis=1)  # a row near no column sorts last in every column
        srt = np.sort(np.where(near[rows], d[rows], np.inf), axis=0)  # the near residuals first
        cols = np.arange(srt.shape[1])
        lo, hi = np.maximum(k - 1, 0) // 2, k // 2
        med = 0.5 * (srt[lo, cols] + srt[np.minimum(hi, srt.shape[0] - 1), cols])
        c[has] += med[has]
    return c if r.ndim == 2 else float(c[0])


def _snap(n: np.ndarray, axes: list[np.ndarray]) -> np.ndarray | None:
    """The 2-D unit normal among ``axes`` and their perpendiculars within
    :data:`SNAP_DEG` of ``n`` (sign of ``n`` kept), or None."""
    for a in axes:
        for m in (a, np.array([-a[1], a[0]])):
            cos = float(n @ m)
            if abs(cos) >= np.cos(np.deg2rad(SNAP_DEG)):
                return np.sign(cos) * m
    return None


def refine_line(q: np.ndarray, band: np.ndarray, n: np.ndarray, c: float) -> tuple[np.ndarray, float]:
    """The line n . q = c moved to where the returns of ``band`` are densest: over the
    normals within :data:`REFINE_DEG` of n (steps of a quarter degree) the offset is
    shifted twice by the median residual of the returns within
    :data:`~mmfusion.fuse.planes.SUPPORT_TOL` (its fixed part) of the line, and the line
    holding the most of them wins (the least turned one of a tie). The returns near an
    edge include the floor's or the ceiling's own, denser on the near side of a pane (the
    glass weakens what lies beyond), so a least-squares line through all of them would
    lean toward the device."""
    d = np.deg2rad(np.arange(-REFINE_DEG, REFINE_DEG + 1e-9, 0.25))
    base = np.arctan2(n[1], n[0])
    m = np.stack([np.cos(base + d), np.sin(base + d)])  # [2, A]
    qb = q[band]
    qb = qb[np.abs(qb @ n - c) <= REFINE_REACH_M]  # the rest lies off every turned line
    r = qb @ m  # [n, A]
    cm = _shift(r, c)
    count = np.sum(np.abs(r - cm[None, :]) <= SUPPORT_TOL[0], axis=0)
    best = np.flatnonzero(count == count.max())
    k = int(best[np.argmin(np.abs(d[best]))])
    return m[:, k], float(cm[k])


def _contrast(r: np.ndarray, tol: np.ndarray) -> float:
    """How much a line stands out of the returns around it: the most returns within
    ``tol`` of the offsets 0, +-:data:`HOUGH_BIN_M` x 2 from it, over the median count at
    the offsets :data:`FLANK_M` either side (``r`` [m]: the returns' signed distances to
    the line, ``tol`` [m] theirs)."""
    def count(dd):
        return float(np.sum(np.abs(r - dd) <= tol))

    peak = max(count(dd) for dd in (-2 * HOUGH_BIN_M, 0.0, 2 * HOUGH_BIN_M))
    flank = np.median([count(s * dd) for dd in FLANK_M for s in (-1.0, 1.0)])
    return peak / max(flank, 1.0)


def seen_line(tried: list[tuple[np.ndarray, float]], n: np.ndarray, c: float) -> bool:
    """Whether the line n . q = c is one of ``tried`` (:data:`SAME_PLANE`; a line and its
    flipped twin are the same)."""
    cos_max = np.cos(np.deg2rad(SAME_PLANE[0]))
    for m, d in tried:
        dot = float(n @ m)
        if abs(dot) >= cos_max and abs(c - np.sign(dot) * d) < SAME_PLANE[1]:
            return True
    return False


def _test_plane(samples, normal2, c, on, q, height, basis, u, tol) -> EdgeOnPane | None:
    """Steps 2 and 3 of the module docstring for the line ``normal2 . q = c``."""
    if on.sum() < 2 * MIN_EDGE_RETURNS:
        return None
    h = height[on]
    bottom, top = np.percentile(h, [5.0, 95.0])
    if top - bottom < MIN_HEIGHT_M:
        return None
    t_dir = np.array([-normal2[1], normal2[0]])
    along = q[on] @ t_dir
    low, high = h <= bottom + BAND_M, h >= top - BAND_M
    if np.mean(~low & ~high) > MAX_MIDDLE_SHARE:
        return None
    for band in (low, high):
        if band.sum() < MIN_EDGE_RETURNS or np.ptp(along[band]) < MIN_EDGE_EXTENT_M:
            return None
    edge = low | high
    span = (float(along[edge].min()), float(along[edge].max()))
    if span[1] - span[0] < MIN_EXTENT_M:
        return None
    # each edge is a dihedral corner: more returns on the line than beside it
    all_along = q @ t_dir
    in_span = (all_along >= span[0]) & (all_along <= span[1])
    r_all = q @ normal2 - c
    for lo, hi in ((bottom - BAND_M, bottom + BAND_M), (top - BAND_M, top + BAND_M)):
        m = in_span & (height >= lo) & (height <= hi)
        if _contrast(r_all[m], tol[m]) < MIN_CONTRAST:
            return None
    normal = normal2 @ basis
    if c < 0:
        normal, c, t_dir = -normal, -c, -t_dir
        span = (-span[1], -span[0])
    if c - float(samples.origin_m @ normal) < MIN_OFFSET_M:
        return None
    # the beams crossing the pane between its edges
    den = samples.directions @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (c - samples.origin_m @ normal) / den
    hit = samples.origin_m + samples.directions * t[:, None]
    hit_along = hit @ (t_dir @ basis)
    hit_h = hit @ u
    cross = ((den > 1e-6) & (t > 0) & (hit_along >= span[0]) & (hit_along <= span[1])
             & (hit_h > bottom + BAND_M) & (hit_h < top - BAND_M))
    if cross.sum() < MIN_EDGE_RETURNS:
        return None
    beyond = cross & (samples.range_m > t + tol)
    on_plane = cross & (np.abs(samples.range_m - t) <= tol)
    if np.mean(beyond[cross]) < MIN_BEYOND_SHARE or np.mean(on_plane[cross]) > MAX_ON_SHARE:
        return None
    along_dir = t_dir @ basis
    # the rectangle spans the heights of the edge returns (an edge's returns lie on or
    # above the floor and on or below the ceiling)
    bottom, top = float(np.percentile(h[low], 2.0)), float(np.percentile(h[high], 98.0))
    return EdgeOnPane(normal, float(c), bottom, top, span, along_dir,
                      float(samples.origin_m @ along_dir), np.flatnonzero(on),
                      float(np.mean(beyond[cross])))


def pane_rectangle(pane: EdgeOnPane, rays: np.ndarray, up) -> np.ndarray:
    """``[H, W] float32``: the depth (camera z) [m] where the unit pixel rays ``[H, W, 3]``
    from the camera centre meet the pane inside the rectangle its edges bound (from
    the lowest to the highest edge return; along the plane :data:`BAND_M` past the
    farthest and on to the device's side); NaN elsewhere."""
    u = unit(up)
    dp = plane_depth(rays, pane.normal, pane.offset_m)
    with np.errstate(invalid="ignore"):
        t = dp / rays[..., 2]  # distance along the ray to the plane
        along = t * (rays @ pane.along_dir.astype(np.float32))
        h = t * (rays @ u.astype(np.float32))
    lo, hi = pane.along_m
    # toward the device the pane goes on: its edges are lost there only because the
    # beams meet the floor and ceiling near the device too steeply to reach them
    foot = float(pane.origin_along_m)
    lo, hi = min(lo, foot), max(hi, foot)
    with np.errstate(invalid="ignore"):
        inside = (h >= pane.bottom_m) & (h <= pane.top_m) & (along >= lo - BAND_M) & (along <= hi + BAND_M)
    return np.where(inside, dp, np.float32(np.nan)).astype(np.float32)


def may_occlude(samples: DepthSamples, pane: EdgeOnPane, up) -> np.ndarray:
    """``[K] bool``: the returns that could stand between the camera and the pane inside
    its rectangle (:func:`pane_rectangle`). A ray from the camera (height 0) to a point
    of the pane at height h in [bottom, top] stays between heights 0 and h, so a return
    lower than min(0, bottom) or higher than max(0, top), by less than the fixed part of
    :data:`~mmfusion.fuse.planes.SUPPORT_TOL` inward included (the edges' own returns,
    the floor and the ceiling beside the pane), is never in front of it. In the dark
    these returns, spread over the image by the beams' width, would otherwise hide the
    pane's lower and upper parts."""
    height = samples.points_m @ unit(up)
    lo = min(0.0, pane.bottom_m) + SUPPORT_TOL[0]
    hi = max(0.0, pane.top_m) - SUPPORT_TOL[0]
    return (height > lo) & (height < hi)

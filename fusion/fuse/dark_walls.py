"""Walls in the dark, from mmWave alone.

With the lights off the net says nothing, and the dark pixels away from panes, floor
and ceiling are mmWave's map: one value per beam, blurred across a footprint, so a flat
wall comes out in steps and its corners rounded. But a wall is an upright plane
(the headset knows up) that returns the beams at every height, so its returns lie on
one line in the horizontal plane:

1. one Hough transform of all the returns' horizontal positions (normals every
   :data:`~mmfusion.fuse.edge_on.HOUGH_STEP_DEG`, offsets in
   :data:`~mmfusion.fuse.edge_on.HOUGH_BIN_M` bins; :func:`mmfusion.fuse.edge_on.hough_peaks`),
   its strongest lines with at least :data:`MIN_RETURNS` votes, tried strongest first
   until :data:`MAX_WALLS` are found;
2. a line is a wall when its returns (within
   :data:`~mmfusion.fuse.planes.SUPPORT_TOL`) span at least :data:`MIN_HEIGHT_M` in
   height with at least :data:`MIN_MIDDLE_SHARE` of them in the middle half of that
   span (an opaque face returns at every height; a pane seen edge-on only at its foot
   and top, a codebook row's floor returns at one height), it holds at least
   :data:`MIN_SHARE` of the strongest wall's returns, and its plane lies at least
   0.3 m from the array; the plane is the line through them where they are densest
   (:func:`mmfusion.fuse.edge_on.refine_line`);
3. its region: the dark pixels whose ray meets the plane within 0.3 m
   (:data:`~mmfusion.fuse.edge_on.BAND_M`) of its returns' extent along it and in
   height (a wall's plane does not go on through the ceiling it meets), grown as the
   floor's in the dark
   (:func:`mmfusion.fuse.dark_levels.dark_region`) from the footprints of its returns.

A frame in which a pane was found keeps mmWave's map off the planes: the beams that
cross a pane see the wall behind it, and a wall plane drawn there would take the glass.
"""

from __future__ import annotations

import numpy as np

from mmfusion.fuse.align import DepthSamples
from mmfusion.fuse.dark_levels import dark_region
from mmfusion.fuse.edge_on import (
    BAND_M,
    HOUGH_STEP_DEG,
    MIN_OFFSET_M,
    fit_line,
    horizontal_basis,
    hough_peaks,
    refine_line,
    seen_line,
    unit,
)
from mmfusion.fuse.floor import Floor, level_support
from mmfusion.fuse.planes import SUPPORT_TOL, plane_depth

MAX_WALLS = 6
"""Most walls per frame (of the 3 x as many strongest Hough lines tried)."""
MIN_RETURNS = 12
"""Fewest returns on a wall's line."""
MIN_HEIGHT_M = 1.0
"""Least height span of a wall's returns [m]."""
MIN_MIDDLE_SHARE = 0.3
"""Least share of a wall's returns in the middle half of their height span."""
MIN_SHARE = 0.1
"""Least share of the strongest wall's returns that another wall holds (a line through
a wall's stray returns and the floor's beside it is no wall)."""


def dark_walls(samples: DepthSamples, rays: np.ndarray, up, mm: np.ndarray, lit: np.ndarray,
               beam_r: float, tol_m: float, tol_rel: float) -> list[Floor]:
    """The walls on the dark pixels (module docstring), each a
    :class:`~mmfusion.fuse.floor.Floor` (mask, depth, ``height_m`` the plane's offset
    from the camera [m], confidence its returns' mean); from the returns, the unit pixel
    rays ``[H, W, 3]``, up (camera frame), the mmWave map ``[H, W]`` [m], the lit map
    ``[H, W]`` in [0, 1] and the footprint radius ``beam_r`` [px]. Empty without up,
    enough returns or dark pixels."""
    dark = lit < 0.5
    if up is None or samples.k < MIN_RETURNS or not dark.any():
        return []
    u = unit(up)
    basis = horizontal_basis(u)
    pts = samples.points_m
    q, height = pts @ basis.T, pts @ u
    tol = np.maximum(SUPPORT_TOL[0], SUPPORT_TOL[1] * samples.depth_m)
    ang = np.deg2rad(np.arange(0.0, 180.0, HOUGH_STEP_DEG))
    n2 = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    proj = q @ n2.T
    out = []
    free = np.ones(samples.k, dtype=bool)
    taken: list[tuple[np.ndarray, float]] = []
    most = 0  # returns of the strongest wall so far
    for a, c, _ in hough_peaks(proj, MIN_RETURNS, 3 * MAX_WALLS):  # around a wall are more peaks
        if len(taken) >= MAX_WALLS:
            break
        on = free & (np.abs(proj[:, a] - c) <= tol)
        span = _height_span(height[on])
        if span is None:
            continue
        # the densest line through the returns at mid height, not the least-squares one
        # through all: the floor's and the ceiling's at the wall's foot and head lean it
        normal2, offset = refine_line(q, free & _middle(height, *span), *fit_line(q[on]))
        if seen_line(taken, normal2, offset):
            continue  # a wall found already (the Hough peaks around a wall's line)
        on = free & (np.abs(q @ normal2 - offset) <= tol)  # the refined plane's returns
        if _height_span(height[on]) is None or on.sum() < MIN_SHARE * most:
            continue  # the refined line holds no wall (a line across the floor, a stray)
        most = max(most, int(on.sum()))
        taken.append((normal2, offset))
        free &= ~on
        t_dir = np.array([-normal2[1], normal2[0]])
        normal = normal2 @ basis
        if offset < 0:
            normal, offset, t_dir = -normal, -offset, -t_dir
        if offset - float(samples.origin_m @ normal) < MIN_OFFSET_M:
            continue
        along_dir = (t_dir @ basis).astype(np.float32)
        extent = pts[on] @ along_dir
        dp = plane_depth(rays, normal, offset)
        with np.errstate(invalid="ignore"):
            t = dp / rays[..., 2]  # distance along the ray to the plane
            along, up_px = t * (rays @ along_dir), t * (rays @ u.astype(np.float32))
            near = ((along >= extent.min() - BAND_M) & (along <= extent.max() + BAND_M)
                    & (up_px >= height[on].min() - BAND_M) & (up_px <= height[on].max() + BAND_M))
        inside = dark & np.isfinite(dp) & near
        mask = dark_region(inside, dp, mm, level_support(samples, on, dark.shape, beam_r), tol_m, tol_rel)
        if mask.any():
            out.append(Floor(mask, np.where(mask, dp, np.nan).astype(np.float32), float(offset),
                             float(np.mean(samples.confidence[on]))))
    return out


def _height_span(h: np.ndarray) -> tuple[float, float] | None:
    """(5th, 95th percentile) [m] of the heights ``h`` of a line's returns when they are a
    wall's (step 2 of the module docstring: at least :data:`MIN_RETURNS`, spanning
    :data:`MIN_HEIGHT_M`, :data:`MIN_MIDDLE_SHARE` of them in the middle half); None
    otherwise."""
    if h.size < MIN_RETURNS or np.ptp(h) < MIN_HEIGHT_M:
        return None
    lo, hi = (float(v) for v in np.percentile(h, [5.0, 95.0]))
    return (lo, hi) if np.mean(_middle(h, lo, hi)) >= MIN_MIDDLE_SHARE else None


def _middle(h: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``bool`` like ``h``: the heights [m] in the middle half of the span [lo, hi]."""
    return (h > lo + 0.25 * (hi - lo)) & (h < hi - 0.25 * (hi - lo))

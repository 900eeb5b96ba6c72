"""The floor and the ceiling in the dark, from mmWave alone.

Where the image is dark the net says nothing, and the floor of :mod:`mmfusion.fuse.floor`
(drawn by the net) is not there; what is left is mmWave, whose beams meet the floor and
the ceiling at grazing incidence: a beam's return is the nearest strong point of its
long footprint, so its depth reads short and blurs across the footprint. But both are
horizontal planes (the headset knows up), and mmWave's returns give their heights:

1. heights of the returns below the camera (the floor) or above it (the ceiling),
   those beyond :data:`~mmfusion.fuse.floor.MIN_DROP_M`; the plane is the farthest
   horizontal layer of them: a first height h0, the median of those beyond 0.9 x their
   95th percentile (the floor, not a table top; the ceiling, not a lamp); its height
   h, the :data:`~mmfusion.fuse.floor.HEIGHT_QUANTILE` quantile of the returns within
   max(5 cm, 5 %) of h0 (as in the floor's step 3: a return that reads short lies
   nearer the camera's height than the plane, never beyond it);
2. seeded on the dark pixels (lit < 0.5) whose ray meets the plane, within
   :data:`~mmfusion.fuse.floor.SUPPORT_BEAMS` footprint radii of a return that sees
   it, where the mmWave map agrees with the plane's depth within max(``tol_m``,
   ``tol_rel`` x depth) or has no value (a chair or a wall in the beams reads nearer or
   farther by more), and grown from there over the connected dark pixels where the
   map has a value that agrees (a coarse codebook's plane-seeing returns are few and
   far between: their footprints alone leave the floor in spots); kept in connected
   pieces of at least :data:`~mmfusion.fuse.floor.MIN_PIECE` of the image.

No image edges bound it (there are none in the dark): the mmWave map's agreement does.
With ``footprints`` the pixels within :data:`FOOTPRINT_BEAMS` footprint radii of a
return that sees the plane seed it too, whatever the map says there: that beam's
nearest strong point is the plane, so nothing much stronger stands in the core of its
beam, while the map, spread over the neighbouring beams, carries a chair's nearer depth
onto the floor around it.

3. With ``lit_ceiling`` the ceiling is found so on lit pixels too. The net draws a lit
   floor (:mod:`mmfusion.fuse.floor`), but a ceiling seen from below is a bare, evenly
   lit plane with little for a monocular net to scale, and mmWave's returns on it are
   as good lit as dark; a wall's pixels, whose rays meet the ceiling's plane beyond the
   wall, are left out by the map's agreement as in the dark. The lit net vetoes the
   plane where it sees a surface nearer than (1 - ``dark_veto_rel``) times the plane's
   depth, as it vetoes a dark pane: beyond a pane that no step found the plane runs on
   far past what the net sees through it.
"""

from __future__ import annotations

import numpy as np

from mmfusion.fuse.align import DepthSamples
from mmfusion.fuse.floor import (
    Floor,
    big_pieces,
    grown,
    level_distance,
    level_height,
    level_support,
    sees_level,
)
from mmfusion.fuse.planes import plane_depth

FOOTPRINT_BEAMS = 1.5
"""The dark pixels within this many footprint radii (the beam's half-power half-width
on the image) of a return that sees a level are that level (``footprints``). There the
two-way pattern of a 16 x 16 half-wavelength array is 7 dB down: a chair or a table
that close to the beam's axis would have out-returned the grazing floor (the best of
1, 1.25, 1.5, 1.75 and 2 radii on the default and held-out benches, docs/fusion.md)."""


def dark_region(on: np.ndarray, dp: np.ndarray, mm: np.ndarray, support: np.ndarray,
                tol_m: float, tol_rel: float, sure: np.ndarray | None = None) -> np.ndarray:
    """``[H, W] bool``: a plane's region in the dark (step 2 of the module docstring),
    among the pixels ``on`` (dark, the ray meeting the plane where it may be) with the
    plane's depth ``dp`` and the mmWave map ``mm`` [m]: seeded where mmWave sees the
    plane (``support``) and its map agrees within max(``tol_m``, ``tol_rel`` x depth)
    or has no value, and on the pixels of ``sure`` (``[H, W] bool`` or None) whatever
    the map says, grown over the connected pixels where the map has a value that
    agrees, in pieces of at least :data:`~mmfusion.fuse.floor.MIN_PIECE` of the image."""
    with np.errstate(invalid="ignore"):
        close = np.isfinite(mm) & (np.abs(mm - dp) <= np.maximum(tol_m, tol_rel * dp))
    seed = on & (close | ~np.isfinite(mm)) & support
    if sure is not None:
        seed |= on & sure
    return big_pieces(grown(seed, on & close))


def dark_levels(samples: DepthSamples, rays: np.ndarray, up, mm: np.ndarray, lit: np.ndarray,
                beam_r: float, tol_m: float, tol_rel: float, lit_ceiling: bool = False,
                lit_veto: np.ndarray | None = None, footprints: bool = False) -> list[Floor]:
    """The floor and the ceiling on the dark pixels (module docstring), each a
    :class:`~mmfusion.fuse.floor.Floor` (``height_m`` its distance from the camera's
    height [m]); from the returns, the unit pixel rays ``[H, W, 3]``, up (camera frame),
    the mmWave map ``[H, W]`` [m], the lit map ``[H, W]`` in [0, 1] and the footprint
    radius ``beam_r`` [px]. With ``lit_ceiling`` the ceiling is taken on every pixel,
    lit or dark, except the lit pixels where ``lit_veto`` (``[H, W]`` [m], the lit
    net's veto depth) is nearer than the plane (step 3 of the module docstring); with
    ``footprints`` the dark pixels within :data:`FOOTPRINT_BEAMS` footprint radii of a
    return that sees a level are that level (step 2). Empty
    without up or returns, and without dark pixels unless ``lit_ceiling``."""
    dark = lit < 0.5
    if up is None or samples.k == 0 or not (dark.any() or lit_ceiling):
        return []
    u = np.asarray(up, dtype=np.float64)
    u /= np.linalg.norm(u)
    out = []
    for away, lit_too in ((-u, False), (u, lit_ceiling)):  # down to the floor, up to the ceiling
        where = np.ones_like(dark) if lit_too else dark
        if not where.any():
            continue
        y_k = samples.points_m @ away
        h = level_height(y_k)
        if h is None:
            continue
        sees = sees_level(y_k, h)
        dp = plane_depth(rays, away, h, min_cos=1e-3)  # the plane away . X = h
        if lit_too and lit_veto is not None:  # the lit net sees something clearly nearer
            with np.errstate(invalid="ignore"):
                where = where & ~(~dark & (lit_veto < dp))
        dist = level_distance(samples, sees, dark.shape)  # one distance map, two radii
        support = level_support(samples, sees, dark.shape, beam_r, distance=dist)
        sure = None
        if footprints:
            sure = level_support(samples, sees, dark.shape, beam_r, FOOTPRINT_BEAMS, dist) & dark
        mask = dark_region(where & np.isfinite(dp), dp, mm, support, tol_m, tol_rel, sure)
        if mask.any():
            out.append(Floor(mask, np.where(mask, dp, np.nan).astype(np.float32), h,
                             float(np.mean(samples.confidence[sees]))))
    return out

"""Smooth panes from head-on specular mmWave returns.

A smooth surface (glass) returns a beam only specularly: the return comes from the
point where the surface normal points back at the array, at the perpendicular distance
rho_perp, and only beams whose footprint holds that point see it. So one head-on return
gives the pane's plane {X : n . (X - o) = rho_perp} with normal n = the beam direction u
and o the array position. The camera (which sees through the glass) and the net then
disagree with mmWave there: both see something *farther* than the plane. The pane is the
connected image region, grown from the seed pixels, where the net and mmWave both see
farther than the plane, bounded by image edges (the pane's frame and borders).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from mmfusion.fuse.align import DepthSamples, sample_image

RANGE_TOL = (0.03, 0.01)
"""Seeds whose ranges differ by less than max(3 cm, 1 % of the range) see one specular
point [m, 1]."""
NORMAL_CONE_DEG = 30.0
"""A pane's normal is the mean direction of the confident returns at its range that are
connected to its seeds, within this angle of the seeds' mean direction [deg]."""
PEAK_AGREE_STEPS = 1.0
"""A pane's normal is its same-range returns' mean direction unless the strongest of
them points farther from it than this many direction steps (1.5 beam spacings: the
resolution of the beams' directions); then the strongest's (:func:`_strongest_direction`).
With the strongest's direction always (0), the default bench's mean went 0.0251 ->
0.0271 (``conference-room-outside`` 0.001 -> 0.006, its pane seen head-on by four beams
of one power around the normal; ``conference-room`` dark 0.054 -> 0.058, its facing
pane tilted); at 0.5 -> 0.0256 (the conference room's alone); at 2 the normals of near
panes seen to one side stayed tilted (fresh rooms 900044 and 900048, held-out 900008)."""
PANE_MIN_SEEDS = 3
"""A specular point is seen by every beam whose footprint holds it, so a real head-on
pane return shows in several neighbouring beams at one range; fewer seeds are ignored."""


@dataclass(frozen=True)
class Pane:
    """A plane n . X = c in the camera frame (n unit, c [m]), its seed samples and rho_perp."""

    normal: np.ndarray
    offset_m: float
    seeds: np.ndarray
    confidence: float
    rho_m: float
    """rho_perp: the perpendicular distance from the array, the range every beam that
    sees the pane's specular point reports [m]."""

    @property
    def rho_tol_m(self) -> float:
        """How far a range may be from rho_perp and still be the specular point
        (:data:`SUPPORT_TOL` at rho_perp) [m]."""
        return max(SUPPORT_TOL[0], SUPPORT_TOL[1] * self.rho_m)

    def depth_along(self, rays: np.ndarray) -> np.ndarray:
        """Depth (camera z) [m] where unit rays ``[..., 3]`` from the camera centre meet
        the plane (:func:`plane_depth`)."""
        return plane_depth(rays, self.normal, self.offset_m)


def plane_depth(rays: np.ndarray, normal: np.ndarray, offset_m: float, min_cos: float = 1e-6
                ) -> np.ndarray:
    """``[...] float32`` depth (camera z) [m] where unit rays ``[..., 3]`` from the camera
    centre meet the plane n . X = c (``normal`` n unit, ``offset_m`` c, camera frame);
    NaN where they do not: behind the camera, or r . n <= ``min_cos`` (parallel)."""
    n = np.asarray(normal, dtype=np.float32)
    den = rays[..., 0] * n[0] + rays[..., 1] * n[1] + rays[..., 2] * n[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.float32(offset_m) / den
    ok = (den > min_cos) & (t > 0)
    return np.where(ok, t * rays[..., 2], np.float32(np.nan)).astype(np.float32)


def panes_from_seeds(samples: DepthSamples, seed: np.ndarray, origin_m: np.ndarray,
                     pool: np.ndarray | None = None) -> list[Pane]:
    """Group seed samples (``[K] bool``: transparent, confident returns) into panes.

    A smooth pane returns one specular point, at the perpendicular distance rho_perp from
    the array, and every beam that holds it in its main lobe *or a sidelobe* reports that
    one range. So seeds are grouped by range: the strongest remaining seed (highest
    confidence, then shortest range) with its range rho, and every remaining seed whose
    range is within :data:`RANGE_TOL` of rho. A group of at least :data:`PANE_MIN_SEEDS`
    is a pane; its normal is the members' confidence-weighted mean direction (sidelobe
    detections lie symmetrically around the main lobe), rho_perp the members' shortest
    range. With ``pool`` (``[K] bool``, the confident returns in any light), the normal is
    then the mean direction of the members and of the pool's returns at the same range
    within :data:`NORMAL_CONE_DEG` that connect to them (:func:`_same_range_around`), so
    seeds missing on one side (a lit reflection in a dark frame) do not tilt it. When the
    returns' powers are known (``strength_w``) and the strongest of those returns points
    more than :data:`PEAK_AGREE_STEPS` direction steps away from that mean, the normal
    is the strongest's instead (:func:`_strongest_direction`): the beam aimed at the
    specular point, which the others see to one side of (a near pane, a normal at the
    edge of the view).
    """
    idx = np.flatnonzero(seed)
    # the direction step serves the pool's connected returns and the strongest's neighbours
    needs_step = pool is not None or samples.strength_w is not None
    step = _direction_step(samples) if needs_step and idx.size else 0.0
    order = idx[np.lexsort((samples.range_m[idx], -samples.confidence[idx]))]
    left = np.array(order, dtype=np.int64)
    panes = []
    while left.size:
        rho = float(samples.range_m[left[0]])
        tol = max(RANGE_TOL[0], RANGE_TOL[1] * rho)
        same = np.abs(samples.range_m[left] - rho) <= tol
        same[0] = True
        members = left[same]
        left = left[~same]
        if members.size < PANE_MIN_SEEDS:
            continue
        wts = samples.confidence[members][:, None]
        n = np.sum(wts * samples.directions[members], axis=0)
        n /= np.linalg.norm(n)
        if pool is not None:
            near = _same_range_around(samples, members, _same_range_in_cone(samples, pool, rho, n), step)
            n = np.sum(samples.confidence[near][:, None] * samples.directions[near], axis=0)
            n /= np.linalg.norm(n)
        else:
            near = np.zeros(samples.k, dtype=bool)
            near[members] = True
        strongest = _strongest_direction(samples, near, step)
        if strongest is not None and np.linalg.norm(strongest - n) > PEAK_AGREE_STEPS * step:
            n = strongest  # the same-range returns lie to one side of the specular point
        rho = float(np.min(samples.range_m[members]))
        c = float(n @ origin_m + rho)  # n . X = n . o + rho_perp
        panes.append(Pane(n, c, members, float(samples.confidence[members].mean()), rho))
    return panes


def _strongest_direction(samples: DepthSamples, group: np.ndarray, step: float) -> np.ndarray | None:
    """The unit normal of a pane from the powers of its same-range returns (``group``
    ``[K] bool``): the power-weighted mean direction of the strongest return and of the
    group's returns within 2 ``step`` [rad] of it (the beams around the specular
    point); None without powers (``strength_w`` unknown or not positive in the group).

    The beam whose main lobe holds the specular point returns it strongest; the others
    see it through sidelobes, at least the sidelobe level (13 dB for a uniform array)
    weaker. The mean direction of the group is the normal only when those sidelobe
    returns lie all around it: for a pane near the device, or one whose normal lies
    near the edge of the codebook's field, they fill one side, and the mean tilts
    toward the view's centre (a pane 0.5 m away with its normal 48 deg off axis: 24 deg).
    Where the two agree (:data:`PEAK_AGREE_STEPS`) the mean is kept: a full ring of
    sidelobe returns centres it on the specular point finer than one beam's direction
    does."""
    top = _strongest(samples, group)
    if top is None:
        return None
    idx = np.flatnonzero(group & _has_power(samples))
    p, d = samples.strength_w[idx], samples.directions[idx]
    close = np.linalg.norm(d - samples.directions[top], axis=1) <= 2.0 * step
    n = np.sum(p[close, None] * d[close], axis=0)
    return n / np.linalg.norm(n)


def _has_power(samples: DepthSamples) -> np.ndarray:
    """``[K] bool``: the returns whose power is known and positive (all False without
    ``strength_w``)."""
    if samples.strength_w is None:
        return np.zeros(samples.k, dtype=bool)
    with np.errstate(invalid="ignore"):
        return np.isfinite(samples.strength_w) & (samples.strength_w > 0)


def _strongest(samples: DepthSamples, group: np.ndarray) -> int | None:
    """Index of the strongest return of ``group`` (``[K] bool``) whose power is known;
    None when there is none."""
    ok = group & _has_power(samples)
    if not ok.any():
        return None
    return int(np.flatnonzero(ok)[np.argmax(samples.strength_w[ok])])


def _same_range_in_cone(samples: DepthSamples, pool: np.ndarray, rho: float,
                        normal: np.ndarray) -> np.ndarray:
    """``[K] bool``: the returns of ``pool`` at the range ``rho`` [m] (within
    :data:`RANGE_TOL`) whose beams point within :data:`NORMAL_CONE_DEG` of ``normal``."""
    tol = max(RANGE_TOL[0], RANGE_TOL[1] * rho)
    return (pool & (np.abs(samples.range_m - rho) <= tol)
            & (samples.directions @ normal >= np.cos(np.deg2rad(NORMAL_CONE_DEG))))


def _direction_step(samples: DepthSamples) -> float:
    """1.5 x the median angular spacing of the samples' beam directions (the chord to
    each one's nearest neighbour) [rad]."""
    d = samples.directions
    return 1.5 * float(np.median(cKDTree(d).query(d, k=2)[0][:, 1])) if samples.k > 1 else 0.0


def _same_range_around(samples: DepthSamples, members: np.ndarray, cand: np.ndarray,
                       step: float) -> np.ndarray:
    """``[K] bool``: the seed ``members`` and every candidate (``[K] bool``) connected to
    them through candidates less than ``step`` apart in direction
    (:func:`_direction_step`: 1.5 beam spacings): the specular point seen by the
    neighbouring beams, whatever the light there, but not a same-range ring on the
    floor elsewhere in the view."""
    out = np.zeros(samples.k, dtype=bool)
    out[members] = True
    idx = np.flatnonzero(cand & ~out)
    if not idx.size:
        return out
    d = samples.directions
    tree = cKDTree(d[idx])
    frontier = np.flatnonzero(out)
    taken = np.zeros(idx.size, dtype=bool)
    while frontier.size:
        hit = np.unique(np.concatenate([np.asarray(h, dtype=np.int64) for h in
                                        tree.query_ball_point(d[frontier], step)]))
        hit = hit[~taken[hit]]
        taken[hit] = True
        frontier = idx[hit]
        out[frontier] = True
    return out


CONE_DEG = 10.0
"""Half-angle of the head-on cone around a pane's normal [deg]: beams inside it may see
the pane itself; a smooth pane returns nothing to beams outside it."""
SUPPORT_TOL = (0.05, 0.02)
"""A sample lies on a plane when its point is within max(5 cm, 2 % of its depth) of it."""
PANE_TILT_DEG = 15.0
"""Glass walls, doors and windows stand upright: when gravity is known, a pane's normal
must lie within this angle of the horizontal plane [deg]."""


def is_upright(pane: Pane, up: np.ndarray | None, tilt_deg: float = PANE_TILT_DEG) -> bool:
    """Whether the pane's normal is within ``tilt_deg`` of horizontal (``True`` when the
    world's up direction is unknown)."""
    if up is None:
        return True
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    return abs(float(pane.normal @ u)) <= np.sin(np.deg2rad(tilt_deg))


def is_head_on(pane: Pane, samples: DepthSamples) -> bool:
    """Whether the beam pointing closest to the pane's normal reports the pane's range
    rho_perp (within :data:`SUPPORT_TOL`; any of its returns, for estimators that report
    several per beam): the specular point lies on the normal, so the
    beam aimed at it sees it in its main lobe. Same-range returns that only happen to lie
    on an arc of an oblique wall give a mean direction whose beam sees another range."""
    if samples.k == 0:
        return False
    k = int(np.argmax(samples.directions @ pane.normal))
    same_beam = samples.beam == samples.beam[k]  # a multi-target estimator: several returns
    return bool(np.any(np.abs(samples.range_m[same_beam] - pane.rho_m) <= pane.rho_tol_m))


def opaque_peak(pane: Pane, samples: DepthSamples, pool: np.ndarray, net_far_k: np.ndarray,
                lit_k: np.ndarray, rel_tol: float) -> bool:
    """Whether the pane's specular point lies on an opaque surface that the camera sees
    (then it is that surface's, not a pane's).

    The beam aimed at a specular point returns it strongest, and its neighbours see it
    through their sidelobes at the same range: a specular metal pillar or a cabinet's
    face leaks its range into the beams beside it, where the net sees the wall beyond,
    so those returns pass for a pane seen through. The strongest of the ``pool``'s
    returns (``[K] bool``, the confident ones) at the pane's range (:data:`RANGE_TOL`)
    within :data:`NORMAL_CONE_DEG` of its normal is taken as the specular point's beam;
    where the image is lit there (``lit_k`` ``[K]``, the lit map at the returns) and the
    net's farther reading there (``net_far_k`` ``[K]`` [m]) is within ``rel_tol`` of that
    return's depth or nearer, the camera sees an opaque surface at the specular point;
    through a pane it sees beyond it. False without powers (``strength_w``)."""
    q = _strongest(samples, _same_range_in_cone(samples, pool, pane.rho_m, pane.normal))
    if q is None:
        return False
    return bool(lit_k[q] >= 0.5 and net_far_k[q] <= (1.0 + rel_tol) * samples.depth_m[q])


def is_specular(pane: Pane, samples: DepthSamples, cone_deg: float = CONE_DEG) -> bool:
    """Whether the plane is seen only near head-on, as a smooth pane is, rather than by
    many beams away from its normal, as an opaque diffusely scattering surface is.

    Support = samples whose points lie on the plane (:data:`SUPPORT_TOL`), whose beams
    point more than ``cone_deg`` away from the normal, and whose range differs from the
    pane's rho_perp (those at rho_perp are the specular point itself, seen through a
    sidelobe). A pane has little support (at most ``max(5, its seed count)``); a foreground
    object mistaken for one (a pillar the net missed) has its whole face on the plane.
    """
    perp = samples.points_m @ pane.normal - pane.offset_m
    tol = np.maximum(SUPPORT_TOL[0], SUPPORT_TOL[1] * samples.depth_m)
    on = np.abs(perp) <= tol
    off_axis = samples.directions @ pane.normal < np.cos(np.deg2rad(cone_deg))
    same_point = np.abs(samples.range_m - pane.rho_m) <= tol
    support = int(np.sum(on & off_axis & ~same_point))
    return support <= max(5, int(pane.seeds.size))


def returns_coplanar(pane: Pane, samples: DepthSamples, mask: np.ndarray) -> bool:
    """Whether mmWave's returns inside ``mask`` (``[H, W] bool``, a pane's region) lie on
    one plane, as an opaque diffusely scattering surface's do: every point of its face
    returns the beam aimed at it. A smooth pane returns only at its specular point (seen
    at rho_perp through the beams' sidelobes, off any one plane) and what lies behind it.

    The plane is the least-squares one through the returns' points (the smallest singular
    vector); coplanar when their RMS distance to it is at most :data:`SUPPORT_TOL` at
    rho_perp. Fewer than 4 returns cannot tell (3 points always lie on a plane): True,
    no evidence of a pane."""
    inside = sample_image(mask.astype(np.uint8), samples.uv) > 0
    pts = samples.points_m[inside & np.isfinite(samples.points_m).all(axis=1)]
    if pts.shape[0] < 4:
        return True
    sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    return bool(sv[-1] / np.sqrt(pts.shape[0]) <= pane.rho_tol_m)


def within_px(mask: np.ndarray, radius_px: float) -> np.ndarray:
    """``[H, W] bool``: the pixels within ``radius_px`` (rounded) of a pixel of ``mask``
    ``[H, W] bool`` (its dilation by a disk). Distances are OpenCV's 5x5 chamfer
    ``distanceTransform``, within 2 % of the Euclidean distance and four times cheaper than
    the exact transform (which ``dilate`` with a disk of more than a few px is slower still)."""
    return distance_px(mask) <= round(radius_px)


def distance_px(mask: np.ndarray) -> np.ndarray:
    """``[H, W] float32``: each pixel's distance [px] to the nearest pixel of ``mask``
    ``[H, W] bool`` (OpenCV's 5x5 chamfer ``distanceTransform``, :func:`within_px`)."""
    return cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_5)


def behind_plane(dp: np.ndarray, net_depth: np.ndarray, mm_depth: np.ndarray, rel_tol: float,
                 mm_spread_px: float = 0.0, lit: np.ndarray | None = None,
                 mm_sees: np.ndarray | None = None) -> np.ndarray:
    """``[H, W] bool``: where both sensors see farther than a plane of depth ``dp``
    ``[H, W]`` [m] (NaN off it), the candidate pixels of :func:`grow_pane` (its
    docstring says how each sensor is asked; ``mm_sees`` ``[H, W] bool`` adds pixels
    where mmWave is taken to see the plane itself)."""
    with np.errstate(invalid="ignore"):
        net_far = np.isfinite(net_depth) & (net_depth > dp * (1.0 + rel_tol))
        mm_far = ~np.isfinite(mm_depth) | (mm_depth > dp * (1.0 - rel_tol))
    if mm_spread_px >= 1:  # within the radius of a far pixel
        mm_far = within_px(mm_far, mm_spread_px)
    if mm_sees is not None:
        mm_far |= mm_sees
    if lit is not None:
        mm_far |= lit >= 0.5
    return np.isfinite(dp) & net_far & mm_far


def grow_pane(pane: Pane, samples: DepthSamples, rays: np.ndarray, net_depth: np.ndarray,
              mm_depth: np.ndarray, edges: np.ndarray, rel_tol: float, fill_holes: bool = False,
              mm_spread_px: float = 0.0, lit: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """``(mask [H, W] bool, plane depth [H, W] float32)``: the pane's connected region.

    Candidate pixels: both the (aligned) net and mmWave see farther than the plane by
    more than ``rel_tol`` of the plane depth, not on an image edge. For mmWave it is
    enough anywhere within ``mm_spread_px`` (a beam footprint radius) of the pixel: a
    near object's return spreads over a footprint past its edge, so mmWave draws a chair
    in front of the pane that much too wide, and the net draws its edge. Where the image
    is lit (``lit`` ``[H, W]`` >= 0.5) the net alone decides: a net trained on the first
    opaque surface sees every opaque object in front of the pane, and mmWave there says
    only how far its beams spread the nearest one (at least a footprint, more through
    the beam's skirt: a strong near return leaks over several). mmWave's own
    seed pixels count, where it sees the plane itself, and so do the footprints of the
    beams that report the pane's range rho_perp (the specular point seen through a
    sidelobe, placed nearer than the plane along the beam). The region is the union of
    the candidate components that hold a seed, and with ``fill_holes`` the candidate
    components inside that region's convex hull (:func:`_inside_hull`). Last, lit pixels
    inside that hull where the net sees a surface on the plane itself (within
    ``rel_tol``: a reflection in the glass, the pane's frame) join.
    """
    dp = pane.depth_along(rays)
    behind = behind_plane(dp, net_depth, mm_depth, rel_tol, mm_spread_px, lit,
                          _sidelobe_footprints(pane, samples, mm_depth.shape))
    cand = behind & ~edges
    n_lab, lab = cv2.connectedComponents(cand.astype(np.uint8), connectivity=4)
    seeds = sample_image(lab, samples.uv[pane.seeds])
    keep = np.unique(seeds[seeds > 0])
    mask = np.isin(lab, keep) if keep.size else np.zeros_like(cand)
    if fill_holes and keep.size:
        mask |= _inside_hull(mask, lab, n_lab)
    if keep.size:
        # an edge line drawn on the pane itself (a reflection, a sticker's outline) splits
        # nothing: its pixels join where the pane closes over them and both sensors see
        # beyond the plane there too
        disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * EDGE_CLOSE_PX + 1,) * 2)
        closed = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, disk) > 0
        mask |= closed & edges & behind
        if lit is not None:
            # where the lit net sees a surface on the plane itself (a reflection in the
            # glass, the pane's own frame) inside the pane's hull, it is the pane
            with np.errstate(invalid="ignore"):
                on_plane = (lit >= 0.5) & (np.abs(net_depth - dp) <= rel_tol * dp) & ~edges
            mask |= on_plane & (_hull(mask) > 0)
    return mask, dp


EDGE_CLOSE_PX = 3
"""Radius of the closing [px] that lets a pane cover the thin edge lines inside it (the
edges are dilated by one pixel, so a one-pixel line is three wide)."""


HULL_SHARE = 0.9
"""Share of a candidate component's pixels that must lie inside the convex hull of the
pane's seeded region for the component to join the pane."""


def _hull(mask: np.ndarray) -> np.ndarray:
    """``[H, W] uint8``: 1 inside the convex hull of the (non-empty) ``mask`` (the hull of
    each row's first and last pixel, which is the hull of them all)."""
    rows = np.flatnonzero(mask.any(axis=1))
    first = np.argmax(mask[rows], axis=1)
    last = mask.shape[1] - 1 - np.argmax(mask[rows, ::-1], axis=1)
    pts = np.concatenate([np.stack([first, rows], 1), np.stack([last, rows], 1)]).astype(np.int32)
    hull = np.zeros(mask.shape, np.uint8)
    cv2.fillConvexPoly(hull, cv2.convexHull(pts[:, None, :]), 1)
    return hull


def _inside_hull(mask: np.ndarray, lab: np.ndarray, n_lab: int) -> np.ndarray:
    """``[H, W] bool``: the candidate components (labels ``lab``) lying inside the
    convex hull of ``mask``. A pane is a convex plane piece, so its image is convex; the
    furniture in front of it cuts it into pieces, and a piece between two chairs where
    both sensors see beyond the plane is the same pane, not connected in the image."""
    hull = _hull(mask)
    inside = np.bincount(lab[hull > 0], minlength=n_lab)
    total = np.bincount(lab.reshape(-1), minlength=n_lab)
    join = inside >= HULL_SHARE * np.maximum(total, 1)
    join[0] = False
    return join[lab]


def _sidelobe_footprints(pane: Pane, samples: DepthSamples, shape: tuple[int, int]) -> np.ndarray:
    """``[H, W] bool``: the footprints of the beams whose range is the pane's rho_perp
    (within :data:`SUPPORT_TOL`), i.e. that see the pane's specular point."""
    out = np.zeros(shape, bool)
    ks = np.flatnonzero(np.abs(samples.range_m - pane.rho_m) <= pane.rho_tol_m)
    # the pixel holding uv (u right, v down; pixel centres at +0.5) is (floor(u), floor(v))
    j = np.clip(np.floor(samples.uv[ks, 0]).astype(np.int64), 0, shape[1] - 1)
    i = np.clip(np.floor(samples.uv[ks, 1]).astype(np.int64), 0, shape[0] - 1)
    radius = np.maximum(1, np.round(samples.footprint_px[ks])).astype(np.int64)
    for r in np.unique(radius):  # a disk of radius r around each centre of that radius
        centres = np.zeros(shape, bool)
        centres[i[radius == r], j[radius == r]] = True
        out |= within_px(centres, r)
    return out


EDGE_BLUR_PX = 2.0
"""Std of the Gaussian that smooths the image before edge detection [px]."""
EDGE_NOISE_K = (24.0, 48.0)
"""Canny's low / high thresholds in units of the image noise left after the blur (with a
wide margin over the Sobel response of that noise), so a noisy lights-on render or a
dark, gained-up frame does not turn into edges."""


def image_edges(gray: np.ndarray, lit: np.ndarray) -> np.ndarray:
    """``[H, W] bool`` Canny edges of the image where it is lit, dilated by one pixel so
    regions do not leak through diagonal gaps.

    The image is smoothed by a Gaussian of :data:`EDGE_BLUR_PX`; Canny's thresholds are
    :data:`EDGE_NOISE_K` times the noise left after it (Immerkaer's estimate of the image
    noise, :func:`mmfusion.fuse.masks.noise_sigma`, divided by 2 sqrt(pi) sigma, the
    gain of a Gaussian of std sigma on white noise), and at least 20 / 40 of 255.
    """
    from mmfusion.fuse.masks import noise_sigma

    g8 = np.clip(gray * 255.0, 0, 255).astype(np.uint8)
    g8 = cv2.GaussianBlur(g8, (0, 0), EDGE_BLUR_PX)
    left = 255.0 * noise_sigma(gray) / (2.0 * np.sqrt(np.pi) * EDGE_BLUR_PX)
    lo = max(20.0, EDGE_NOISE_K[0] * left)
    hi = max(40.0, EDGE_NOISE_K[1] * left)
    e = cv2.Canny(g8, lo, hi) > 0
    e &= lit > 0.5
    return cv2.dilate(e.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0

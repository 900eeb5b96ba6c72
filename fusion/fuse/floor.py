"""The floor: a horizontal plane whose height below the camera comes from mmWave.

An AR headset knows which way is up (its IMU; ``up`` in :class:`FusionInputs`), and a
floor is the lowest horizontal surface in view. The net draws the floor's extent and
shape well where the image is lit, but its scale there is only as good as its alignment;
mmWave measures range, but it sees a floor at grazing incidence, where a beam's
strongest return is often a chair or table leg in its footprint, so many floor beams read
too near. A return that reads too near puts its point *above* the floor along the beam,
never below it (nothing lies under the floor), so an upper quantile of the heights of
the returns inside the net's floor region is the floor's height.

:func:`floor_plane`:

1. heights y(p) = -(P(p) . up) of the aligned net's 3-D points below the camera [m] and
   the surface normals (gradients of P on a grid :data:`NORMAL_STEP_PX` apart);
2. the net's floor: lit pixels whose normal is within :data:`HORIZONTAL_DEG` of up and
   which lie at least :data:`MIN_DROP_M` below the camera; its height h_net is the median
   of those lowest (above 0.9 x their 95th percentile: the lowest horizontal surface, not
   a table top); the region is the lit pixels within max(5 cm, 5 %) of h_net;
3. the floor's height h = the :data:`HEIGHT_QUANTILE` quantile of the heights of the
   mmWave returns inside that region (at least :data:`MIN_RETURNS`), unless the
   farthest layer of all the returns (:func:`level_height`) lies beyond it by more than
   a floor-seeing return's tolerance (max(3 cm, 2 %)) and within 10 %: then more than a
   quarter of the region's returns read short (furniture legs in the floor's beams) and
   the quantile has been pulled up off the floor, so the layer's height is taken
   (:func:`floor_height`);
4. kept where a return that sees the floor (height within max(3 cm, 2 %) of h) lies
   within :data:`SUPPORT_BEAMS` footprint radii, in connected pieces of at least
   :data:`MIN_PIECE` of the image: the floor is where mmWave itself sees it;
5. its depth along each pixel's ray: z = h / (-(r . up)) r_z;
6. with image edges given, grown from those pieces over the connected lit pixels, not
   on an image edge, where the net sees nothing in front of the plane (aligned depth at
   least (1 - ``rel_tol``) times the plane's): the floor goes on wherever nothing stands
   on it, up to the edges the camera sees (a chair's legs, the foot of a wall). The
   support of step 4 only seeds it: a grazing floor's beams that read too near leave
   floor without a floor-seeing return (:func:`grow_floor`);
7. with the image given, the floor's own colour (:func:`colour_floor`): grown on over
   the connected lit pixels off the image's edges that have it, where the net is within
   ``colour_rel`` (0.2) of the plane: a net at 160x90 blurs the chairs and the table
   into the floor around and between them, a band where it reads nearer than the plane
   by more than step 6's tolerance; the camera sees the floor's colour there. Those
   pixels are kept apart (:attr:`Floor.by_colour`). A pane standing on the floor
   looks like the floor, in depth and in colour: the fuser leaves out the floor where
   mmWave's returns are seen through (``floor_panes``,
   :func:`mmfusion.fuse.fused._floor_seen_through`). And the pixels of the floor whose
   colour is far from it (:data:`COLOUR_VETO_K2`) are dropped: something stands there
   that the net, too coarse, drew into the floor (a table's or a chair's leg, a box's
   foot).
8. with the image given, the floor's pockets (:func:`floor_pockets`): the floor seen
   between things that stand on it (behind a chair's back, between two chairs and the
   table) is cut off from the floor grown so far by their edges, and the coarse net
   reads it nearer than the plane (it blurs the things around into it), so neither
   step 6 nor step 7 reaches it. A pocket is a 4-connected piece of the lit pixels off
   the image's edges, with the floor's colour (squared distance below
   :data:`POCKET_K2`), where the net sees nothing clearly nearer than the plane (aligned
   depth at least (1 - ``veto_rel``) times the plane's), that is enclosed by image edges
   (at least :data:`POCKET_EDGE` of the pixels around it within
   :data:`POCKET_EDGE_PX` of one: a wall's foot of the floor's colour is bounded by a
   change of colour, not by edges), and either mmWave sees the floor on it (more than
   :data:`POCKET_SUPPORT` of it within step 4's support) or it is at least
   :data:`POCKET_MIN_PIECE` of the image: the beams over a pocket between chairs
   return the chairs around it (a chair out-returns a grazing floor through the beam's
   skirt), so mmWave's support does not reach the floor that the camera sees there.
   What the support kept out, the floor seen through a pane that stands on it (a
   pocket of the floor's colour enclosed by the pane's frame), the fuser leaves out by
   mmWave's own test: a pocket more than :data:`POCKET_SEEN_THROUGH` of which lies
   where mmWave's returns are seen through (nearer than the locally scaled net, step 3
   of :mod:`mmfusion.fuse.fused`) is dropped (:meth:`Floor.without_seen_through`).
9. with image edges given, the fringe (:func:`edge_fringe`, :attr:`Floor.fringe`): the
   edges are lines dilated by one pixel (:func:`mmfusion.fuse.planes.image_edges`), a
   band 3 px wide that steps 6-8 stop at, so the floor's side of every band (between a
   chair's outline and the floor, one pixel of its three) is left out. The band's
   layer 4-connected to the floor off the band joins it, not the band's centre line
   (the band eroded by one pixel, which is the edge line): where the line bends round
   a corner the layer may hold the corner's pixel of what stands there.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from mmfusion.fuse.align import DepthSamples, sample_image
from mmfusion.fuse.planes import distance_px, plane_depth, within_px
from mmfusion.fuse.spread import splat

NORMAL_STEP_PX = 4
"""Grid spacing of the surface normals [px]."""
HORIZONTAL_DEG = 15.0
"""A floor pixel's normal lies within this angle of up [deg]."""
MIN_DROP_M = 0.3
"""The floor lies at least this far below the camera [m]."""
HEIGHT_QUANTILE = 75.0
"""Quantile [%] of the returns' heights in the floor region that is the floor's height
(returns that read too near lie above it)."""
MIN_RETURNS = 10
"""Fewest mmWave returns in the net's floor region for a floor."""
SUPPORT_BEAMS = 2.0
"""A floor pixel has a floor-seeing return within this many footprint radii."""
MIN_PIECE = 0.005
"""Smallest connected piece of floor kept [share of the image's pixels]."""


COLOUR_K2 = 2.0
"""A pixel has the floor's colour when its squared Mahalanobis distance to the colours
of the floor found so far (CIELAB of the image blurred by :data:`COLOUR_BLUR_PX`, their
mean and covariance) is below this: the core of the floor's own colours (for a Gaussian
spread in three channels, the 43 % nearest its mean)."""
COLOUR_VETO_K2 = 9.0
"""A pixel of the floor whose squared Mahalanobis distance to the floor's colours (as in
:data:`COLOUR_K2`) is above this, 3 standard deviations (outside the 97 % nearest the
mean of a Gaussian spread in three channels), is not the floor."""
POCKET_K2 = 4.0
"""A pocket's pixels have the floor's colour when their squared distance (as in
:data:`COLOUR_K2`) is below this (for a Gaussian spread in three channels, the 74 %
nearest its mean): looser than :data:`COLOUR_K2`, as the floor between things lies in
their shade."""
POCKET_EDGE = 0.5
"""Least share of the pixels around a pocket within :data:`POCKET_EDGE_PX` of an image
edge: a pocket is enclosed by the things that stand around it."""
POCKET_EDGE_PX = 2
"""An image edge this near [px] bounds a pocket (an edge detector's line may lie a
pixel or two off the boundary of colour)."""
POCKET_SUPPORT = 0.5
"""A pocket is seen by mmWave when more than this share of it lies within the support of
the floor-seeing returns (step 4 of the module docstring)."""
POCKET_MIN_PIECE = 2e-4
"""A pocket that mmWave does not see is kept when at least this share of the image (a
few beams' spacings across, 46 px at 640x360): smaller, it is a speck of the floor's
colour that the image's noise cut out of a surface standing on it (a dim desk top)."""
POCKET_SEEN_THROUGH = 0.5
"""A pocket more than this share of whose pixels lie where mmWave's returns are seen
through (nearer than the net: a pane standing on the floor) is not kept."""
COLOUR_BLUR_PX = 2.0
"""Std of the Gaussian blur [px] that evens out the image's noise (a path-traced or a
dim camera frame) before the floor's colours are compared."""


@dataclass(frozen=True)
class Floor:
    """The floor found in one frame: ``mask`` and ``depth_m`` ``[H, W]`` (camera z [m],
    NaN off the mask), ``height_m`` below the camera [m], ``confidence`` in [0, 1] (the
    mean confidence of the floor-seeing returns)."""

    mask: np.ndarray
    depth_m: np.ndarray
    height_m: float
    confidence: float
    by_colour: np.ndarray | None = None
    """``[H, W] bool``, the part of ``mask`` that only the floor's colour added (step 7
    of the module docstring), or None."""
    pockets: np.ndarray | None = None
    """``[H, W] bool``, the part of ``mask`` that the floor's pockets added (step 8 of
    the module docstring), or None."""
    candidates: Pockets | None = None
    """The pocket candidates of step 8 (:func:`floor_pockets`), or None."""
    fringe: np.ndarray | None = None
    """``[H, W] bool``, the part of ``mask`` on the image's edge lines that step 9 added
    (:func:`edge_fringe`), or None."""

    def without_seen_through(self, seen_through: np.ndarray) -> Floor:
        """This floor less its pockets mostly seen through (:meth:`Pockets.kept` with
        ``seen_through``, ``[H, W] bool``), and less the fringe that only they held."""
        if self.candidates is None:
            return self
        drop = self.pockets & ~self.candidates.kept(seen_through)
        if not drop.any():
            return self
        mask = self.mask & ~drop
        fringe = self.fringe
        if fringe is not None:
            core = mask & ~fringe
            fringe = edge_fringe(core, fringe, fringe)  # the fringe beside what is left
            mask = core | fringe
        return dataclasses.replace(self, mask=mask, depth_m=np.where(mask, self.depth_m, np.nan),
                                   pockets=self.pockets & ~drop, fringe=fringe)


def normals(points: np.ndarray, step: int = NORMAL_STEP_PX) -> np.ndarray:
    """``[H // step, W // step, 3]`` unit normals of the surface of ``points``
    ``[H, W, 3]`` [m], one per block of ``step`` x ``step`` px (the points averaged over
    the block, differenced between blocks)."""
    h, w = points.shape[:2]
    hb, wb = h // step, w // step  # whole blocks (cv2.INTER_AREA averages each exactly)
    p = cv2.resize(points[:hb * step, :wb * step].astype(np.float32), (wb, hb),
                   interpolation=cv2.INTER_AREA)
    n = np.cross(np.gradient(p, axis=1), np.gradient(p, axis=0))
    n /= np.linalg.norm(n, axis=-1, keepdims=True) + 1e-12
    return n


def _horizontal(points: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``[H, W] bool``: where the surface of ``points`` ``[H, W, 3]`` (camera frame [m],
    NaN taken as 0) faces within :data:`HORIZONTAL_DEG` of up or down (unit ``u``),
    per block of :data:`NORMAL_STEP_PX` px, nearest back to full size."""
    h, w = points.shape[:2]
    n = np.nan_to_num(normals(np.nan_to_num(points)))
    flat = (np.abs(n @ u) > np.cos(np.deg2rad(HORIZONTAL_DEG))).astype(np.uint8)
    return cv2.resize(flat, (w, h), interpolation=cv2.INTER_NEAREST) > 0


def grow_floor(seed: np.ndarray, plane_z: np.ndarray, aligned: np.ndarray, lit: np.ndarray,
               edges: np.ndarray, rel_tol: float) -> np.ndarray:
    """``[H, W] bool``: the connected components (4-connected) of the lit pixels off
    ``edges`` where ``aligned`` depth >= (1 - ``rel_tol``) x ``plane_z`` (nothing in front
    of the plane), that hold a pixel of ``seed``; ``seed`` included. Depths [m], all
    ``[H, W]``; ``plane_z`` NaN where the ray does not meet the plane."""
    with np.errstate(invalid="ignore"):
        cand = (lit >= 0.5) & ~edges & np.isfinite(plane_z) & (aligned >= (1.0 - rel_tol) * plane_z)
    return grown(seed, cand)


def colour_floor(floor: np.ndarray, plane_z: np.ndarray, aligned: np.ndarray, lit: np.ndarray,
                 edges: np.ndarray, image: np.ndarray, rel: float,
                 blurred: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(mask, by_colour)``, both ``[H, W] bool``: step 7 of the module docstring on
    ``floor`` (``[H, W] bool``, the floor grown so far). ``by_colour``: the pixels, not
    in ``floor``, of the 4-connected components that hold a pixel of it of the lit pixels
    off ``edges`` with the floor's colour (:func:`colour_distance2` below
    :data:`COLOUR_K2`) where ``aligned`` >= (1 - ``rel``) x ``plane_z``; ``mask``: ``floor``
    and ``by_colour`` less the pixels beyond :data:`COLOUR_VETO_K2`. ``image`` ``[H, W, 3]
    uint8`` RGB (``blurred``: as :func:`colour_distance2` takes it); depths [m]; the
    colours are those of ``floor``."""
    with np.errstate(invalid="ignore"):
        cand = ((lit >= 0.5) & ~edges & ~floor & np.isfinite(plane_z)
                & (aligned >= (1.0 - rel) * plane_z))
    at = cand | floor
    d2 = np.full(floor.shape, np.inf, np.float32)
    d2[at] = colour_distance2(image, floor, at, blurred)
    by_colour = grown(floor, cand & (d2 < COLOUR_K2)) & ~floor
    return (floor | by_colour) & (d2 <= COLOUR_VETO_K2), by_colour


@dataclass(frozen=True)
class Pockets:
    """The floor's pocket candidates (step 8 of the module docstring): the enclosed
    pieces ``labels`` ``[H, W] int32`` (0: none, 1..n-1 a piece), and per label ``[n]``
    its ``area`` [px] and whether mmWave sees the floor on it (``supported``)."""

    labels: np.ndarray
    area: np.ndarray
    supported: np.ndarray

    def kept(self, seen_through: np.ndarray | None = None) -> np.ndarray:
        """``[H, W] bool``: the pockets kept, those that mmWave sees the floor on or of at
        least :data:`POCKET_MIN_PIECE` of the image, less (with ``seen_through``, ``[H, W]
        bool``: where mmWave's returns are seen through, nearer than the net) those
        mostly seen through (more than :data:`POCKET_SEEN_THROUGH` of them)."""
        keep = self.supported | (self.area >= POCKET_MIN_PIECE * self.labels.size)
        if seen_through is not None:
            through = np.bincount(self.labels.ravel(), weights=seen_through.ravel(),
                                  minlength=self.area.size)
            keep = keep & (through <= POCKET_SEEN_THROUGH * self.area)
        keep[0] = False
        return keep[self.labels]


def floor_pockets(floor: np.ndarray, plane_z: np.ndarray, aligned: np.ndarray, lit: np.ndarray,
                  edges: np.ndarray, image: np.ndarray, support: np.ndarray, veto_rel: float,
                  blurred: np.ndarray | None = None) -> Pockets:
    """The floor's pocket candidates, step 8 of the module docstring, off ``floor``
    (``[H, W] bool``, the floor so far, whose colours they are compared with): the
    enclosed pieces; :meth:`Pockets.kept` applies the rest of the step's rules.
    ``plane_z`` and ``aligned`` ``[H, W]`` [m] the plane's and the aligned net's depths
    (the plane's NaN off it), ``lit`` in [0, 1], ``edges`` and ``support`` ``[H, W]
    bool``, ``image`` ``[H, W, 3] uint8`` RGB (``blurred``: as :func:`colour_distance2`
    takes it)."""
    with np.errstate(invalid="ignore"):
        cand = ((lit >= 0.5) & ~edges & ~floor & np.isfinite(plane_z)
                & (aligned >= (1.0 - veto_rel) * plane_z))
    if not cand.any() or not floor.any():
        none = np.zeros(1, bool)
        return Pockets(np.zeros(floor.shape, np.int32), np.zeros(1, np.int64), none)
    d2 = np.full(floor.shape, np.inf, np.float32)
    d2[cand] = colour_distance2(image, floor, cand, blurred)
    cand &= d2 < POCKET_K2
    n, lab, stats, _ = cv2.connectedComponentsWithStats(cand.astype(np.uint8), connectivity=4)
    area = stats[:, cv2.CC_STAT_AREA].astype(np.int64)
    supported = np.bincount(lab[support], minlength=n) > POCKET_SUPPORT * area
    may = supported | (area >= POCKET_MIN_PIECE * lab.size)
    may[0] = False
    h, w = floor.shape
    m = 1 + POCKET_EDGE_PX  # the ring, and the edges within reach of it
    for i in np.flatnonzero(may):  # the pieces that may be kept: are they enclosed?
        x, y, bw, bh = stats[i, :4]
        box = (slice(max(0, y - m), min(h, y + bh + m)), slice(max(0, x - m), min(w, x + bw + m)))
        piece = lab[box] == i
        ring = cv2.dilate(piece.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~piece
        may[i] = np.mean(within_px(edges[box], POCKET_EDGE_PX)[ring]) >= POCKET_EDGE
    return Pockets(np.where(may[lab], lab, 0).astype(np.int32), area, supported)


def edge_fringe(floor: np.ndarray, edges: np.ndarray, may: np.ndarray) -> np.ndarray:
    """``[H, W] bool``: the pixels of ``may`` (``[H, W] bool``: on the image's ``edges``,
    off their centre lines, lit, the ray meeting the plane) 4-connected to a pixel of
    ``floor`` off ``edges`` (both ``[H, W] bool``): the one-pixel layer of an edge line's
    band on the floor's side (step 9 of the module docstring)."""
    near = cv2.dilate((floor & ~edges).astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3)))
    return may & (near > 0) & ~floor


def colour_blur(image: np.ndarray) -> np.ndarray:
    """``[H, W, 3] uint8``: ``image`` (RGB) blurred by :data:`COLOUR_BLUR_PX`, the image
    whose colours :func:`colour_distance2` compares."""
    return cv2.GaussianBlur(np.ascontiguousarray(image, dtype=np.uint8), (0, 0), COLOUR_BLUR_PX)


def colour_distance2(image: np.ndarray, region: np.ndarray, at: np.ndarray,
                     blurred: np.ndarray | None = None) -> np.ndarray:
    """``[N] float32``: the squared Mahalanobis distances of the ``N`` pixels of ``at``
    (``[H, W] bool``) to the colours of ``region`` (``[H, W] bool``, at least one pixel),
    in CIELAB (OpenCV's 8-bit scaling) of ``image`` (``[H, W, 3] uint8`` RGB) blurred by
    :data:`COLOUR_BLUR_PX` (``blurred``: that blur, :func:`colour_blur`, when the caller
    has it already). The covariance gets one level squared on its diagonal, so a flat
    colour still has a spread."""
    flat = (colour_blur(image) if blurred is None else blurred).reshape(-1, 3)

    def lab(mask):  # [3, n] float32 CIELAB of the pixels of mask, a row per channel
        px = flat[np.flatnonzero(mask)][None]
        return np.ascontiguousarray(cv2.cvtColor(px, cv2.COLOR_RGB2LAB)[0].T, dtype=np.float32)

    f = lab(region)
    cov = np.cov(f) + np.eye(3) if f.shape[1] > 1 else np.eye(3)
    inv = np.linalg.inv(cov).astype(np.float32)
    d = lab(at) - f.mean(1, keepdims=True)
    out = np.zeros(d.shape[1], np.float32)
    for i in range(3):
        out += inv[i, i] * d[i] * d[i]
        for j in range(i + 1, 3):
            out += (2 * inv[i, j]) * d[i] * d[j]
    return out


def grown(seed: np.ndarray, cand: np.ndarray) -> np.ndarray:
    """``[H, W] bool``: the 4-connected components of ``cand | seed`` that hold a pixel
    of ``seed`` (both ``[H, W] bool``)."""
    _, lab = cv2.connectedComponents((cand | seed).astype(np.uint8), connectivity=4)
    keep = np.zeros(int(lab.max()) + 1, dtype=bool)
    keep[lab[seed]] = True
    keep[0] = False
    return keep[lab]


def farthest_layer(y: np.ndarray) -> float:
    """The median [m] of the distances ``y`` (from the camera's height, away from it)
    beyond 0.9 x their 95th percentile: the farthest horizontal layer (the floor, not a
    table top; the ceiling, not a lamp)."""
    return float(np.median(y[y > 0.9 * np.percentile(y, 95)]))


def level_height(y_k: np.ndarray) -> float | None:
    """The height [m] of the farthest horizontal layer of returns at distances ``y_k``
    [m] from the camera's height, measured away from it: a first height h0, the median
    of those beyond 0.9 x their 95th percentile (:func:`farthest_layer`), then the
    :data:`HEIGHT_QUANTILE` quantile of those within max(5 cm, 5 %) of h0; None with
    fewer than :data:`MIN_RETURNS` beyond :data:`MIN_DROP_M` or around the layer."""
    yc = y_k[y_k > MIN_DROP_M]
    if yc.size < MIN_RETURNS:
        return None
    h0 = farthest_layer(yc)
    near = yc[np.abs(yc - h0) < max(0.05, 0.05 * h0)]
    if near.size < MIN_RETURNS:
        return None
    return float(np.percentile(near, HEIGHT_QUANTILE))


LAYER_REL = 0.1
"""The farthest layer of returns stands in for the floor region's quantile only within
this share of it (farther, it is another level: a floor seen through glass, a stairwell)."""


def floor_height(y_region: np.ndarray, y_all: np.ndarray) -> float:
    """The floor's height [m] (step 3 of the module docstring) from the heights [m] of
    the returns in the net's floor region ``y_region`` and of all returns ``y_all``."""
    h = float(np.percentile(y_region, HEIGHT_QUANTILE))
    layer = level_height(y_all)
    if layer is not None and sees_tolerance(h) < layer - h < LAYER_REL * h:
        return layer
    return h


def sees_tolerance(h: float) -> float:
    """A return sees a horizontal plane at height ``h`` [m] within this [m]:
    max(3 cm, 2 %)."""
    return max(0.03, 0.02 * h)


def sees_level(y_k: np.ndarray, h: float) -> np.ndarray:
    """``[K] bool``: the returns at heights ``y_k`` [m] within max(3 cm, 2 %) of a
    horizontal plane's height ``h`` [m] (the returns that see it)."""
    return np.abs(y_k - h) < sees_tolerance(h)


def level_distance(samples: DepthSamples, sees: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``[H, W] float32``: each pixel's distance [px] to the nearest return of ``sees``
    ``[K] bool`` (as :func:`~mmfusion.fuse.planes.within_px` measures it)."""
    ones = np.ones(int(sees.sum()))
    return distance_px(splat(shape, samples.uv[sees], ones, ones)[1] > 0)


def level_support(samples: DepthSamples, sees: np.ndarray, shape: tuple[int, int], beam_r: float,
                  beams: float = SUPPORT_BEAMS, distance: np.ndarray | None = None) -> np.ndarray:
    """``[H, W] bool``: the pixels within ``beams`` (:data:`SUPPORT_BEAMS`) footprint
    radii (``beam_r`` [px]) of a return of ``sees`` ``[K] bool``: where mmWave sees the
    plane (``distance``: :func:`level_distance`, when the caller has it already)."""
    if distance is None:
        distance = level_distance(samples, sees, shape)
    return distance <= max(1, round(beams * beam_r))


def big_pieces(mask: np.ndarray) -> np.ndarray:
    """``[H, W] bool``: the 4-connected pieces of ``mask`` of at least :data:`MIN_PIECE`
    of the image."""
    _, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=4)
    big = stats[:, cv2.CC_STAT_AREA] >= MIN_PIECE * mask.size
    big[0] = False
    return big[lab]


def floor_plane(aligned: np.ndarray, rays: np.ndarray, up, lit: np.ndarray,
                samples: DepthSamples, beam_r: float, edges: np.ndarray | None = None,
                rel_tol: float = 0.05, image: np.ndarray | None = None,
                colour_rel: float = 0.0, pocket_veto: float = 0.0,
                seen_through: np.ndarray | None = None) -> Floor | None:
    """The floor (module docstring) from the aligned net depth ``[H, W]`` [m], the unit
    pixel rays ``[H, W, 3]``, up (camera frame), the lit map ``[H, W]`` in [0, 1] and the
    mmWave returns; None when there is none (no up, too few floor pixels or returns).
    With ``edges`` (``[H, W] bool`` image edges) the floor is grown up to them (step 6,
    tolerance ``rel_tol``), and with ``image`` (``[H, W, 3] uint8``) and ``colour_rel`` > 0
    on over the floor's colour and off what is far from it (step 7); with ``image`` and
    ``pocket_veto`` > 0 (the net's veto share) its pockets join it (step 8; less those
    mostly ``seen_through``, ``[H, W] bool``, when given: :meth:`Floor.without_seen_through`
    takes them off later); with ``edges``, the floor's side of their bands (step 9)."""
    if up is None or samples.k == 0:
        return None
    u = np.asarray(up, dtype=np.float64)
    u = (u / np.linalg.norm(u)).astype(np.float32)
    with np.errstate(invalid="ignore", divide="ignore"):
        pts = (aligned / rays[..., 2])[..., None] * rays
    y = -(pts @ u)
    horizontal = _horizontal(pts, u)
    lit_px = lit >= 0.5
    with np.errstate(invalid="ignore"):
        cand = horizontal & lit_px & (y > MIN_DROP_M)
    if cand.sum() < MIN_PIECE * cand.size:
        return None
    yc = y[cand]
    h_net = farthest_layer(yc)
    with np.errstate(invalid="ignore"):
        region = lit_px & (np.abs(y - h_net) < max(0.05, 0.05 * h_net))
    y_k = -(samples.points_m @ u.astype(np.float64))
    inside = sample_image(region.astype(np.uint8), samples.uv) > 0
    if inside.sum() < MIN_RETURNS:
        return None
    h = floor_height(y_k[inside], y_k)
    if not h > MIN_DROP_M:  # the returns there do not lie below the camera: no floor
        return None
    sees = sees_level(y_k, h)
    depth = plane_depth(rays, -u, h, min_cos=1e-3)  # the plane (-up) . X = h
    support = level_support(samples, sees, region.shape, beam_r)
    mask = big_pieces(region & support & np.isfinite(depth))
    if not mask.any():
        return None
    by_colour = pockets = cands = fringe = None
    if edges is not None:
        mask = grow_floor(mask, depth, aligned, lit, edges, rel_tol)
        blurred = colour_blur(image) if image is not None else None  # one blur for both
        if image is not None and colour_rel > 0:
            mask, by_colour = colour_floor(mask, depth, aligned, lit, edges, image, colour_rel, blurred)
        if image is not None and pocket_veto > 0:
            cands = floor_pockets(mask, depth, aligned, lit, edges, image, support, pocket_veto, blurred)
            pockets = cands.kept(seen_through)
            mask = mask | pockets
        # the edge lines' bands less their centre lines (image_edges dilates each line by
        # one pixel): the layer of the band beside the floor lies on the floor's side
        centre = cv2.erode(edges.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        fringe = edge_fringe(mask, edges, edges & ~centre & lit_px & np.isfinite(depth))
        mask = mask | fringe
    return Floor(mask, np.where(mask, depth, np.nan).astype(np.float32), h,
                 float(np.mean(samples.confidence[sees])), by_colour, pockets, cands, fringe)

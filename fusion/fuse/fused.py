"""The ``fused`` fuser's algorithm: RGB net shape, mmWave metric scale, panes from physics.

Given the net's output N ``[H, W]`` (metric depth, relative depth or relative disparity),
the sparse mmWave depth samples (:mod:`mmfusion.fuse.align`) and the image:

1. Global alignment: a robust (Huber) scale and shift of N to the samples in the net's
   own domain (:func:`mmfusion.fuse.scale_fit.fit_robust`) gives the aligned depth A.
   Samples whose beam footprint straddles a depth edge of N are down-weighted (the
   footprint mixes surfaces there). A metric net flattened by it (scale below
   :data:`METRIC_MIN_SCALE`) gets the scale-only fit instead.
2. Local scale: the per-sample log ratios l_k = log(d_k / A(u_k)) (less the returns a
   nearer surface sent through the beam's main lobe, ``lobe_beams``) are spread by
   normalized convolution (a Gaussian of a few beam spacings), re-weighted once by their
   residual (Cauchy weights), and made edge-aware with the guided filter on the image:
   the map L; the RGB depth is A exp(L). With ``depth_guide`` the spreading is also
   guided by the aligned net's log-depth (:func:`mmfusion.fuse.spread.guided_blur_by_depth`),
   so the scales of two surfaces at different depths do not mix across their edge.
3. Reliability of RGB, per pixel in [0, 1]: lit (luma and local SNR,
   :mod:`mmfusion.fuse.masks`) x not transparent (mmWave has a confident surface nearer
   than the locally aligned net, by more than ``transparent_rel`` and
   ``transparent_m``) x consistent (the local spread of the residual log ratios is small)
   x held-out (:func:`_held_out_weight`: which of the two predicts unseen samples better).
4. Where RGB is unreliable, depth from mmWave: the samples spread by normalized
   convolution at half a beam spacing (with ``mm_depth_guide``, where the image is lit,
   guided by the aligned net's log-depth as the local scale is, so a return does not
   spill across a depth edge the net sees; with ``dark_beam_guide``, where the image is
   dark, guided by the log-depth of the nearest return, so two surfaces meet where their
   beams do instead of blending into a depth that is neither) and made edge-aware by the
   guided filter.
   The guided filters' guide is the colour image (``colour_guide``) or its luma.
5. Panes (:mod:`mmfusion.fuse.planes`): confident seen-through returns (against the
   aligned net and, for a metric net, its own scale) grouped by range define a pane's
   plane (one specular point seen through main lobe and sidelobes; normal = the mean
   direction of the group and of the confident same-range returns connected to it);
   it is kept when upright (world up known) and seen only head-on (specular), unless
   (``opaque_peak``) the lit net sees a surface at the depth of its strongest return
   (a specular pillar's point leaking its range into the beams beside it,
   :func:`~mmfusion.fuse.planes.opaque_peak`), and extended over the connected region
   where net and mmWave both see farther (mmWave within a footprint; the net alone
   where the image is lit), bounded
   by image edges (and, with ``pane_holes``, the pieces of it inside
   that region's convex hull that furniture cut off). The beam aimed along the normal
   must report the pane's range (head-on). In the dark (no image to tell what lies
   behind a return; a lit island under ``lit_context`` of the image, a lamp seen alone,
   counts as dark) any confident return may seed a pane; it is kept when mmWave itself
   sees beyond the plane on most of the region or (``dark_coplanar``) its returns there
   lie on no one plane, as an opaque wall's would, and the net only vetoes where its
   aligned depth is clearly nearer than the plane.

   Where two panes claim a pixel, the nearer plane is what its ray meets first.
5b. Panes seen edge-on (:mod:`mmfusion.fuse.edge_on`, when up is known): a glass wall
   along the line of sight returns no beam specularly, but its bottom and top edges
   (dihedral corners with the floor and ceiling) do; the upright plane through two such
   lines of returns, with nothing on it between them and mmWave seeing through it
   there, is a pane over the rectangle its edges bound, kept where both sensors see
   beyond it (the net only vetoing in the dark, as above; mmWave anywhere within
   ``leak_beams`` footprints, since a chair's return leaks that far through the
   beams' skirts, and the rectangle already bounds the pane). Its normal snaps to a
   head-on pane's (or its perpendicular) within a few degrees, and the returns on the
   head-on panes' planes take no part in the search.

6. The floor (:mod:`mmfusion.fuse.floor`, when up is known): the net's lowest horizontal
   surface where the image is lit, at the height an upper quantile of mmWave's returns
   there gives (returns that read too near lie above the floor; mmWave's farthest layer
   of returns when that lies beyond the quantile by more than a floor-seeing
   tolerance), kept where mmWave sees
   the floor within two footprints and grown from there up to the image's edges where
   the aligned net sees nothing in front of the plane (``floor_grow``, tolerance
   ``plane_rel_tol``), and on over the floor's own colour where the net is within
   ``floor_colour`` of the plane; off panes, and (``floor_panes``) off the large
   pieces of it where most of mmWave's returns are seen through (step 3's test against
   the locally scaled net, returns whose leak window lies inside the image): a pane
   standing on the floor, which the camera sees the floor through
   (:func:`_floor_seen_through`); with ``floor_pockets`` also the floor's pockets
   between the things that stand on it (:func:`mmfusion.fuse.floor.floor_pockets`:
   the floor's colour, enclosed by image edges, seen by mmWave or not a speck, not
   vetoed by the net as a dark pane is, ``dark_veto_rel``), less those mostly where
   step 3 found mmWave's returns seen through (the floor behind a pane standing on it,
   :meth:`mmfusion.fuse.floor.Floor.without_seen_through`), and the floor's side of
   the image's edge lines (their bands, 3 px wide, less the line: the floor's step 9).
   It joins the ``plane`` source.
6b. In the dark (``dark_levels``, :mod:`mmfusion.fuse.dark_levels`): the floor and the
   ceiling at the heights mmWave's farthest horizontal layers of returns give, kept on
   the dark pixels where mmWave sees them and its map agrees with the plane (within
   ``transparent_m`` and ``transparent_rel``), and (``dark_footprints``) within 1.5
   footprint radii (:data:`~mmfusion.fuse.dark_levels.FOOTPRINT_BEAMS`) of each return
   that sees them, whatever the map says; off panes
   and the lit floor. With ``lit_ceiling`` the ceiling so on lit pixels too.
6c. In the dark (``dark_walls``, :mod:`mmfusion.fuse.dark_walls`), when no pane was
   found: the walls, upright planes through lines of returns at every height, grown
   as the dark floor is; off everything found before.

The mmWave map, the edge-on Hough transforms, the floor and the dark floor, ceiling and
walls run on a second core (one background thread) while the other steps do; the maps
are the same.

The output depth is the reliability-weighted blend of the RGB and mmWave depths, the
plane's depth on panes; the source map says which dominated each pixel.
"""

from __future__ import annotations

import functools
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np

from mmfusion.errors import InputError
from mmfusion.fuse.align import DepthSamples, footprints_px, sample_image
from mmfusion.fuse.dark_levels import dark_levels
from mmfusion.fuse.dark_walls import dark_walls
from mmfusion.fuse.edge_on import edge_lines, edge_on_panes, may_occlude, pane_rectangle
from mmfusion.fuse.floor import big_pieces, floor_plane
from mmfusion.fuse.masks import LIT_CONTEXT, lit_with_context, ramp, rgb_lit
from mmfusion.fuse.planes import (
    behind_plane,
    grow_pane,
    image_edges,
    is_head_on,
    is_specular,
    is_upright,
    opaque_peak,
    panes_from_seeds,
    returns_coplanar,
)
from mmfusion.fuse.scale_fit import check_kind, fit_ls, fit_robust, target, to_depth
from mmfusion.fuse.spread import (
    coarse_guided_blur_by_depth,
    gray01,
    guided,
    nearest_sample_map,
    normalized_blur,
    normalized_blur_at,
)
from mmfusion.fusion_types import SOURCE_NAMES, FusedDepth

SOURCE = {name: code for code, name in enumerate(SOURCE_NAMES)}

FUSED_DEFAULTS: dict = {
    "huber_rel": 0.05,
    "near_weight": 0.3,
    "scale_sigma_beams": 3.0,
    "mmwave_sigma_beams": 0.5,
    "transparent_rel": 0.1,
    "transparent_m": 0.15,
    "leak_beams": 3.0,
    "inconsistent_log": 0.15,
    "seed_confidence": 0.0,
    "plane_rel_tol": 0.05,
    "pane_confidence": 0.7,
    "guide_eps": 4e-3,
    "planes": True,
    "cross_check": True,
    "dark_panes": True,
    "dark_veto_rel": 0.5,
    "depth_guide": True,
    "mm_depth_guide": True,
    "dark_beam_guide": True,
    "colour_guide": True,
    "depth_sigma_log": 0.1,
    "pane_holes": True,
    "floor_plane": True,
    "floor_grow": True,
    "dark_coplanar": True,
    "edge_on_panes": True,
    "dark_levels": True,
    "dark_walls": True,
    "lit_context": LIT_CONTEXT,
    "lobe_beams": 2.0,
    "lit_ceiling": True,
    "floor_colour": 0.2,
    "floor_panes": True,
    "floor_pockets": True,
    "dark_footprints": True,
    "opaque_peak": True,
}
"""Options of the ``fused`` fuser (see the module docstring; docs/fusion.md)."""

FUSED_HELP: dict[str, str] = {
    "huber_rel": "step 1: Huber threshold of the global fit, relative residual",
    "near_weight": "step 1: weight of a return nearer than the aligned net (a net sees through glass)",
    "scale_sigma_beams": "step 2: Gaussian of the local scale's spread [beam spacings]",
    "mmwave_sigma_beams": "step 4: Gaussian of the mmWave map's spread [beam spacings]",
    "transparent_rel": "step 3: a return is seen through when nearer than the net by this share",
    "transparent_m": "step 3: ... and by at least this much [m]",
    "leak_beams": "steps 3, 5: a strong return leaks this many footprint radii through the beam's skirt",
    "inconsistent_log": "step 3: local spread of the log ratios above which RGB is not trusted",
    "seed_confidence": "step 3: least return confidence to count as seen through (0: any)",
    "plane_rel_tol": "steps 5, 6: a sensor sees beyond a plane when farther by this share",
    "pane_confidence": "step 5: least confidence of a pane's seed returns",
    "guide_eps": "steps 2, 4: regularisation of the guided filters [guide units^2]",
    "planes": "step 5: panes from head-on specular returns",
    "cross_check": "step 3: held-out check of RGB against mmWave",
    "dark_panes": "step 5: every confident dark return may seed a pane",
    "dark_veto_rel": "step 5: in the dark the net vetoes a pane where nearer than (1 - this) x its plane",
    "depth_guide": "step 2: local scale spread guided by the aligned net's log-depth",
    "depth_sigma_log": "steps 2, 4: log-depth std of the depth-guided spreads",
    "pane_holes": "step 5: pieces of a pane cut off by furniture inside its hull join it",
    "floor_plane": "step 6: the floor at the height of mmWave's floor returns",
    "floor_grow": "step 6: the floor grown up to the image's edges",
    "dark_coplanar": "step 5: a dark pane kept when its returns lie on no one plane",
    "edge_on_panes": "step 5b: panes seen edge-on, from their foot and top lines of returns",
    "dark_levels": "step 6b: floor and ceiling in the dark from mmWave alone",
    "dark_walls": "step 6c: walls in the dark from mmWave alone, when no pane is found",
    "mm_depth_guide": "step 4: mmWave map spread guided by the aligned net's log-depth where lit",
    "dark_beam_guide": "step 4: ... and by the nearest return's log-depth where dark",
    "colour_guide": "steps 2, 4: the guided filters follow the colour image (else its luma)",
    "lit_context": "step 5: lit regions under this share of the image count as dark (0: off)",
    "lobe_beams": "step 2: a nearer surface's returns within this many footprint radii leave it (0: off)",
    "lit_ceiling": "step 6b: the ceiling from mmWave alone on lit pixels too",
    "floor_colour": "step 6: the floor grown over its own colour where the net is within this share (0: off)",
    "floor_panes": "step 6: the lit floor left out where mmWave's returns are seen through (a pane on it)",
    "floor_pockets": "step 6: the floor's pockets between things on it (its colour, enclosed by edges)",
    "dark_footprints": "step 6b: the dark floor and ceiling also in the footprint of each return seeing them",
    "opaque_peak": "step 5: no pane whose strongest return lies where the lit net sees a surface as near",
}
"""One line per option of :data:`FUSED_DEFAULTS` (``mmfusion plugins``)."""

ZERO_TURNS_OFF = frozenset({"lit_context", "lobe_beams", "seed_confidence", "floor_colour"})
"""The numeric options of :data:`FUSED_DEFAULTS` that 0 turns off (the others must be > 0)."""

METRIC_MIN_SCALE = 0.5
"""Step 1 for a metric net: an affine fit whose scale is below this has flattened the
net's depth more than twofold, which a net trained on metric depth does not err by; it
has been pulled onto returns of one range (a pane that fills the view returns its
perpendicular distance to most beams, and its scale then goes to :data:`MIN_SCALE
<mmfusion.fuse.scale_fit.MIN_SCALE>`), and the scale-only robust fit (t = 0) is used
instead."""

BILATERAL_SCALE = 2
"""The depth-guided spreads (the local scale of step 2, the mmWave map of step 4 and
its confidence) are computed on a grid this many times coarser than the image
(:func:`mmfusion.fuse.spread.coarse_guided_blur_by_depth`) and resized back
bilinearly; the guided filters after them run at full resolution. The mmWave map's
Gaussian is half a beam spacing, 2.8 px on a 64x64 codebook's 640x360 frame: at full
resolution the bilateral grid's levels cost 2.5 times as much, for the same maps (the
cached default, held-out and extra benches' means 0.02764 / 0.10289 / 0.22075 at full
resolution, 0.02763 / 0.10287 / 0.22071 at half)."""


@dataclass(frozen=True)
class FusedDetail:
    """The fused map with what it was made of (``[H, W]`` each; for figures and tests)."""

    fused: FusedDepth
    aligned: np.ndarray | None
    rgb_depth: np.ndarray | None
    mmwave_dense: np.ndarray
    rgb_weight: np.ndarray
    lit: np.ndarray
    transparent: np.ndarray
    consistent: np.ndarray
    plane: np.ndarray
    scale_shift: tuple[float, float]


def samples_or_grid(inputs, step_px: int = 8) -> DepthSamples:
    """The inputs' samples, or (when a caller gives none) the mmWave map sampled every
    ``step_px`` pixels with its confidence (no 3-D points: directions from a pinhole)."""
    if inputs.samples is not None:
        return inputs.samples
    d = np.asarray(inputs.mmwave_depth, dtype=np.float64)
    h, w = d.shape
    vv, uu = np.mgrid[step_px // 2:h:step_px, step_px // 2:w:step_px]
    val = d[vv, uu].reshape(-1)
    conf = np.asarray(inputs.mmwave_confidence, dtype=np.float64)[vv, uu].reshape(-1)
    uv = np.stack([uu.reshape(-1) + 0.5, vv.reshape(-1) + 0.5], axis=1)
    ok = np.isfinite(val) & (val > 0)
    uv, val, conf = uv[ok], val[ok], conf[ok]
    if inputs.camera is not None:
        dirs = inputs.camera.rays(uv)
    else:
        dirs = np.tile([0.0, 0.0, 1.0], (uv.shape[0], 1))
    pts = dirs * (val / dirs[:, 2])[:, None]
    return DepthSamples(uv, val, np.linalg.norm(pts, axis=1), pts, dirs, conf,
                        footprints_px(uv), np.arange(uv.shape[0]))


def check_inputs(inputs) -> tuple[int, int]:
    mm = np.asarray(inputs.mmwave_depth)
    if mm.ndim != 2:
        raise InputError("fusion.mmwave_depth", f"must be [H, W], got {mm.shape}")
    h, w = mm.shape
    if inputs.net_depth is not None and np.shape(inputs.net_depth) != (h, w):
        raise InputError("fusion.net_depth",
                         f"must be [H={h}, W={w}] like the mmWave map, got {np.shape(inputs.net_depth)}")
    if inputs.rgb is not None and np.shape(inputs.rgb) != (h, w, 3):
        raise InputError("fusion.rgb", f"must be [H={h}, W={w}, 3], got {np.shape(inputs.rgb)}")
    if inputs.rgb is not None and np.asarray(inputs.rgb).dtype != np.uint8:
        # luma, lit mask and colours read it as 0..255: a float image in [0, 1] would be dark
        raise InputError("fusion.rgb", f"must be uint8 (0..255), got {np.asarray(inputs.rgb).dtype}")
    if inputs.camera is not None and (inputs.camera.height, inputs.camera.width) != (h, w):
        raise InputError("fusion.camera", f"is {inputs.camera.width}x{inputs.camera.height}, "
                         f"the maps are {w}x{h}")
    check_kind(inputs.net_kind)
    return h, w


@functools.lru_cache(maxsize=8)
def _pixel_rays(camera) -> np.ndarray:
    return camera.pixel_rays().astype(np.float32)


def global_ls(inputs) -> FusedDepth:
    """The net's output with one least-squares scale and shift to the mmWave samples (in
    disparity for relative-disparity nets); the mmWave map where there is no net."""
    h, w = check_inputs(inputs)
    if inputs.net_depth is None:
        return FusedDepth(np.asarray(inputs.mmwave_depth, np.float32),
                          np.asarray(inputs.mmwave_confidence, np.float32),
                          np.where(np.isfinite(inputs.mmwave_depth), SOURCE["mmwave"],
                                   SOURCE["none"]).astype(np.uint8))
    smp = samples_or_grid(inputs)
    net = np.asarray(inputs.net_depth, dtype=np.float64)
    s, t = fit_ls(sample_image(net, smp.uv), target(smp.depth_m, inputs.net_kind))
    depth = to_depth(s * net + t, inputs.net_kind).astype(np.float32)
    ok = np.isfinite(depth)
    return FusedDepth(depth, ok.astype(np.float32),
                      np.where(ok, SOURCE["rgb"], SOURCE["none"]).astype(np.uint8))


def _edge_weight(net_depth: np.ndarray, smp: DepthSamples, radius_px: float) -> np.ndarray:
    """``[K]`` weight 1 / (1 + (rel / 0.1)^2), rel = (max - min) of the net's depth in a
    square of side 2 ``radius_px`` + 1 around each sample, over the depth at the sample
    (a depth edge in the footprint mixes surfaces)."""
    k = 2 * max(1, int(round(radius_px))) + 1
    ker = np.ones((k, k), np.uint8)
    d = np.nan_to_num(net_depth.astype(np.float32), nan=0.0)
    hi = cv2.dilate(d, ker)
    lo = cv2.erode(np.where(d > 0, d, np.float32(np.inf)).astype(np.float32), ker)
    mid = np.maximum(d, 1e-6)
    rel = (sample_image(hi, smp.uv) - sample_image(lo, smp.uv)) / sample_image(mid, smp.uv)
    rel = np.where(np.isfinite(rel), rel, 10.0)
    return 1.0 / (1.0 + (rel / 0.1) ** 2)


def fuse_depth(inputs, options: dict | None = None) -> FusedDetail:
    """Run the ``fused`` algorithm of the module docstring on :class:`FusionInputs`."""
    o = dict(FUSED_DEFAULTS, **(options or {}))
    h, w = check_inputs(inputs)
    smp = samples_or_grid(inputs)
    edge_on = (o["edge_on_panes"] and inputs.camera is not None and inputs.up is not None
               and inputs.net_depth is not None)
    spacing = float(np.median(2.0 * footprints_px(smp.uv))) if smp.k else 8.0
    beam_r = float(np.median(smp.footprint_px)) if smp.k else 4.0
    sig_mm = max(1.0, o["mmwave_sigma_beams"] * spacing)
    sig_sc = max(2.0, o["scale_sigma_beams"] * spacing)
    rad = max(1, int(round(spacing)))
    gray = gray01(inputs.rgb) if inputs.rgb is not None else None
    # the guided filters' guide: the colour image (two surfaces of one luma, a brown
    # pillar before a grey wall, still differ in colour), or its luma
    guide = gray
    if gray is not None and o["colour_guide"]:
        guide = np.asarray(inputs.rgb, np.float32) / np.float32(255.0)
    conf = smp.confidence

    # the edge-on panes' Hough transforms need the returns only: they run on the second
    # core (numpy, OpenCV and torch release the GIL) while steps 1-3 run
    lines = _worker().submit(edge_lines, smp, inputs.up) if edge_on else None
    mm_w = np.maximum(conf, 1e-3)
    lit = rgb_lit(gray, rad) if gray is not None else np.ones((h, w), np.float32)
    empty = np.zeros((h, w), dtype=bool)
    if inputs.net_depth is None:
        mm, mm_conf = _mmwave_map(smp, (h, w), mm_w, sig_mm, guide, rad, o["guide_eps"])
        ok = np.isfinite(mm)
        fused = FusedDepth(mm.astype(np.float32), np.clip(mm_conf, 0, 1).astype(np.float32),
                           np.where(ok, SOURCE["mmwave"], SOURCE["none"]).astype(np.uint8))
        zeros = np.zeros((h, w), np.float32)
        return FusedDetail(fused, None, None, mm, zeros, lit, empty, zeros, empty, (1.0, 0.0))

    # 1. robust global alignment
    net = np.asarray(inputs.net_depth, dtype=np.float32)
    x = sample_image(net, smp.uv).astype(np.float64)
    kind = inputs.net_kind
    s0, t0 = fit_ls(x, target(smp.depth_m, kind), conf)
    a0 = to_depth(net * np.float32(s0) + np.float32(t0), kind)
    w_edge = _edge_weight(a0, smp, beam_r)
    wk = conf * w_edge
    s, t = fit_robust(x, target(smp.depth_m, kind), wk, o["huber_rel"], o["near_weight"],
                      kind == "relative-disparity")
    lit_k = sample_image(lit, smp.uv)  # the lit map at the returns
    if kind == "metric" and s < METRIC_MIN_SCALE and np.mean(lit_k >= 0.5) >= 0.5:
        # the affine fit flattened a metric net onto a pane's returns: its own scale
        # (in the dark the net's shape is noise, and a flat fit vetoes nothing)
        s, t = fit_robust(x, smp.depth_m, wk, o["huber_rel"], o["near_weight"], shift=False)
    aligned = to_depth(net * np.float32(s) + np.float32(t), kind)
    # 4. mmWave dense map (normalized convolution guided by the aligned net's depth where
    # the image is lit, then edge-aware), on the second core while steps 2-3 run
    g_mm = None
    if o["mm_depth_guide"] or o["dark_beam_guide"]:
        with np.errstate(divide="ignore", invalid="ignore"):
            g_mm = np.where((lit >= 0.5) & o["mm_depth_guide"], np.log(aligned), np.nan).astype(np.float32)
    dark_px = (lit < 0.5) if o["dark_beam_guide"] and np.any(lit < 0.5) else None
    mm_job = _worker().submit(_mmwave_map, smp, (h, w), mm_w, sig_mm, guide, rad, o["guide_eps"],
                              g_mm, o["depth_sigma_log"], dark_px)
    edges = _edges(gray, lit, (h, w))
    floor = None
    if o["floor_plane"] and inputs.camera is not None:  # step 6, on the second core
        floor = _worker().submit(
            lambda: floor_plane(aligned, _pixel_rays(inputs.camera), inputs.up, lit, smp, beam_r,
                                edges() if o["floor_grow"] else None, o["plane_rel_tol"], inputs.rgb,
                                o["floor_colour"], o["dark_veto_rel"] if o["floor_pockets"] else 0.0))
    levels = None
    # the net's veto depth: it vetoes a plane that it sees clearly in front of
    veto = aligned / np.float32(1.0 - o["dark_veto_rel"])
    if o["dark_levels"] and inputs.camera is not None:  # step 6b, on the second core
        levels = _worker().submit(  # queued after the mmWave map, so it is there
            lambda: dark_levels(smp, _pixel_rays(inputs.camera), inputs.up, mm_job.result()[0], lit,
                                beam_r, o["transparent_m"], o["transparent_rel"], o["lit_ceiling"], veto,
                                o["dark_footprints"]))

    # 2. local scale from the residual log ratios, two passes
    a_k = sample_image(aligned, smp.uv)
    with np.errstate(divide="ignore", invalid="ignore"):
        lk = np.log(smp.depth_m / a_k)
    okk = np.isfinite(lk)
    lk = np.where(okk, lk, 0.0)
    wk = np.where(okk, wk, 0.0)
    if o["lobe_beams"] > 0:
        # a return nearer than the net at the beam's centre that matches the nearest
        # surface the net sees within the main lobe is that surface's (a desk's edge
        # caught by a beam aimed at the wall above it): no part in the local scale
        caught = _lobe_catches(aligned, smp, lk, beam_r * o["lobe_beams"], o["transparent_rel"])
        wk = np.where(caught, 0.0, wk)
    # the nearest aligned net depth around the beam: a beam returns from the nearest
    # surface it covers, and a strong one leaks in through the beam's skirt from a few
    # footprints away, so only a return nearer than everything within ``leak_beams``
    # footprint radii is "seen through"
    kk = 2 * max(1, int(round(o["leak_beams"] * beam_r))) + 1
    a_min = cv2.erode(np.where(np.isfinite(aligned), aligned, np.inf).astype(np.float32),
                      np.ones((kk, kk), np.uint8))
    a_min_k = sample_image(a_min, smp.uv)
    # only where the image is lit does the net's depth say anything about seeing through
    confident = okk & (conf >= o["seed_confidence"]) & (lit_k >= 0.5)

    def seen_through(a_ref, rel):
        return confident & (a_ref - smp.depth_m > np.maximum(o["transparent_m"], rel * a_ref))

    # first against the global alignment (a pane must not pull the local scale), with the
    # larger tolerance; then against the local scale of the other samples
    transp_k = seen_through(a_min_k, 1.5 * o["transparent_rel"])
    l0_k = np.nan_to_num(normalized_blur_at((h, w), smp.uv, lk, wk * ~transp_k, sig_sc, smp.uv))
    through_k = seen_through(a_min_k * np.exp(l0_k), o["transparent_rel"])
    transp_k |= through_k
    r0 = lk - l0_k
    w2 = wk / (1.0 + (r0 / 0.1) ** 2) * ~transp_k
    if o["depth_guide"]:
        with np.errstate(divide="ignore", invalid="ignore"):
            g_log = np.log(aligned).astype(np.float32)
        lmap, dens = coarse_guided_blur_by_depth((h, w), smp.uv, lk, w2, sig_sc, g_log, o["depth_sigma_log"],
                                                 BILATERAL_SCALE)
    else:
        lmap, dens = normalized_blur((h, w), smp.uv, lk, w2, sig_sc)
    lmap = np.nan_to_num(lmap)
    if gray is not None:
        lmap = guided(guide, lmap, rad, o["guide_eps"])
    var, _ = normalized_blur((h, w), smp.uv, (lk - sample_image(lmap, smp.uv)) ** 2, w2, sig_sc)
    spread = np.sqrt(np.nan_to_num(var, nan=0.0))
    consistent = 1.0 - ramp(spread, 0.5 * o["inconsistent_log"], o["inconsistent_log"])
    if o["cross_check"]:
        consistent = consistent * _held_out_weight(smp, (h, w), lk, w2, aligned, mm_w, sig_sc,
                                                   sig_mm, spacing)
    rgb_depth = (aligned * np.exp(lmap)).astype(np.float32)

    # 3. reliability of RGB
    frac_t, _ = normalized_blur((h, w), smp.uv, transp_k.astype(np.float64), wk + transp_k, sig_mm)
    transparent = np.nan_to_num(frac_t) > 0.5
    w_rgb = lit * consistent * ~transparent
    mm, mm_conf = mm_job.result()
    w_rgb = np.where(np.isfinite(mm), w_rgb, 1.0)
    w_rgb = np.where(np.isfinite(rgb_depth), w_rgb, 0.0).astype(np.float32)

    # 5. panes
    plane = np.zeros((h, w), dtype=bool)
    plane_depth = np.full((h, w), np.nan, np.float32)
    plane_conf = np.zeros((h, w), np.float32)
    pane_seed, net_far_ref = transp_k, rgb_depth
    if o["planes"] and inputs.camera is not None and kind == "metric":
        # a metric net's own scale is a second opinion on what lies behind a return: the
        # alignment to the samples may have been pulled toward a pane's many returns
        raw_min = cv2.erode(np.where(np.isfinite(net), net, np.inf).astype(np.float32),
                            np.ones((kk, kk), np.uint8))
        pane_seed = transp_k | seen_through(sample_image(raw_min, smp.uv), o["transparent_rel"])
        net_far_ref = np.fmax(rgb_depth, net)
    # in the dark the camera cannot say what lies behind a return: every confident dark
    # return may seed a pane, mmWave's physics decides (upright, specular, head-on, and
    # mmWave itself sees beyond the plane), and the net only vetoes a pane it clearly
    # sees in front of (aligned depth < (1 - dark_veto_rel) x the plane's)
    dark_seed = np.zeros(smp.k, dtype=bool)
    # the net says what lies behind a pane only where a lit region gives it context
    lit_p = lit_with_context(lit, o["lit_context"]) if o["lit_context"] > 0 else lit
    if o["dark_panes"]:
        dark_seed = okk & (conf >= o["seed_confidence"]) & (lit_k < 0.5)
        pane_seed = pane_seed | dark_seed
        net_far_ref = np.where(lit_p < 0.5, veto, net_far_ref).astype(np.float32)
    known: list[tuple[np.ndarray, float]] = []  # the planes of the panes found head-on
    if o["planes"] and inputs.camera is not None and np.any(pane_seed):
        rays = _pixel_rays(inputs.camera)
        strong = pane_seed & (conf >= o["pane_confidence"])
        pool = okk & (conf >= o["pane_confidence"])
        far_k = sample_image(net_far_ref, smp.uv)
        for pane in panes_from_seeds(smp, strong, smp.origin_m, pool):
            if not (is_upright(pane, inputs.up) and is_specular(pane, smp) and is_head_on(pane, smp)):
                continue
            if o["opaque_peak"] and opaque_peak(pane, smp, pool, far_k, lit_k, o["plane_rel_tol"]):
                continue
            mask, dp = grow_pane(pane, smp, rays, net_far_ref, mm, edges(), o["plane_rel_tol"],
                                 o["pane_holes"], beam_r, lit_p)
            if np.mean(dark_seed[pane.seeds]) > 0.5 and not _dark_pane(pane, mask, dp, mm, smp, o):
                continue
            _claim(plane, plane_depth, plane_conf, mask, dp, pane.confidence)
            if mask.any():
                known.append((pane.normal, pane.offset_m))

    # 5b. panes seen edge-on, found by their bottom and top edges
    if edge_on:
        for pane in edge_on_panes(smp, inputs.up, known, lines.result()):
            dp = pane_rectangle(pane, _pixel_rays(inputs.camera), inputs.up)
            box = _box(np.isfinite(dp), int(np.ceil(o["leak_beams"] * beam_r)))
            if box is None:
                continue
            mm_ref = mm
            if np.any(lit_p[box] < 0.5):  # the returns beside the rectangle take no part
                keep = may_occlude(smp, pane, inputs.up)
                mm_ref, _ = normalized_blur((h, w), smp.uv, smp.depth_m, mm_w * keep, sig_mm)
            mask = np.zeros((h, w), dtype=bool)
            mask[box] = behind_plane(dp[box], net_far_ref[box], mm_ref[box], o["plane_rel_tol"],
                                     o["leak_beams"] * beam_r, lit_p[box])
            _claim(plane, plane_depth, plane_conf, mask, dp, pane.confidence)

    # 6. the floor: a horizontal plane at the height mmWave's floor returns give
    # 6b. in the dark, the floor and the ceiling where mmWave alone sees them; 6c. the
    # walls, unless a pane was found (the beams through it see the wall behind it)
    walls = None
    if o["dark_walls"] and inputs.camera is not None and not plane.any() and np.any(lit < 0.5):
        walls = _worker().submit(dark_walls, smp, _pixel_rays(inputs.camera), inputs.up, mm, lit,
                                 beam_r, o["transparent_m"], o["transparent_rel"])
    lit_floor = floor.result() if floor is not None else None
    if lit_floor is not None:  # a pocket mostly seen through is the floor behind a pane
        lit_floor = lit_floor.without_seen_through(transparent)
    behind_pane = None
    if lit_floor is not None and o["floor_panes"]:
        behind_pane = _floor_seen_through(lit_floor.mask & ~plane, through_k, smp, wk, sig_mm,
                                          o["leak_beams"] * beam_r)
    found = [lit_floor] + (levels.result() if levels is not None else [])
    if walls is not None:
        found += walls.result()
    for fl in found:
        if fl is not None:
            on = fl.mask & ~plane
            if fl is lit_floor and behind_pane is not None:
                on &= ~behind_pane
            plane |= on
            plane_depth[on] = fl.depth_m[on]
            plane_conf[on] = fl.confidence

    # blend
    mm_f = np.where(np.isfinite(mm), mm, rgb_depth)
    rgb_f = np.where(np.isfinite(rgb_depth), rgb_depth, mm)
    depth = w_rgb * rgb_f + (1.0 - w_rgb) * mm_f
    depth = np.where(plane, plane_depth, depth).astype(np.float32)
    c_rgb = lit * consistent * np.clip(dens, 0, 1)
    confidence = np.where(plane, plane_conf, w_rgb * c_rgb + (1.0 - w_rgb) * mm_conf)
    confidence = np.where(np.isfinite(depth), np.clip(confidence, 0, 1), 0).astype(np.float32)
    source = np.where(w_rgb >= 0.5, SOURCE["rgb"], SOURCE["mmwave"])
    source = np.where(plane, SOURCE["plane"], source)
    source = np.where(np.isfinite(depth), source, SOURCE["none"]).astype(np.uint8)
    return FusedDetail(FusedDepth(depth, confidence, source), aligned, rgb_depth, mm, w_rgb,
                       lit, transparent, consistent.astype(np.float32), plane, (s, t))


def _lobe_catches(aligned: np.ndarray, smp: DepthSamples, lk: np.ndarray, radius_px: float,
                  rel: float) -> np.ndarray:
    """``[K] bool``: the returns whose log ratio ``lk`` to the aligned net depth
    ``aligned`` ``[H, W]`` [m] at their centre is below -1.5 ``rel`` (nearer than the net
    there, by the first seen-through test's margin) and whose depth is within ``rel``
    (in log) of the nearest aligned depth within ``radius_px`` of the centre: a nearer
    surface caught by the beam's main lobe."""
    k = 2 * max(1, int(round(radius_px))) + 1
    a_min = cv2.erode(np.where(np.isfinite(aligned), aligned, np.inf).astype(np.float32),
                      np.ones((k, k), np.uint8))
    with np.errstate(divide="ignore", invalid="ignore"):
        return (lk < -1.5 * rel) & (np.abs(np.log(smp.depth_m / sample_image(a_min, smp.uv))) < rel)


def _mmwave_map(smp: DepthSamples, shape: tuple[int, int], weights: np.ndarray, sigma_px: float,
                guide: np.ndarray | None, radius_px: int, eps: float, guide_log: np.ndarray | None = None,
                sigma_log: float = 0.1, nearest_at: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Step 4: ``(mm, mm_conf)``, the mmWave depth map [m] and its confidence in [0, 1]
    (the spread sample confidence times the sample density), both ``[H, W]``.

    The map is the samples' normalized convolution of std ``sigma_px``; with
    ``guide_log`` (``[H, W]`` log-depth, NaN where it says nothing) it does not mix
    depths that differ by a few ``sigma_log`` there
    (:func:`mmfusion.fuse.spread.guided_blur_by_depth`: a pillar's returns fill the
    pillar, the wall's the wall, where the beams are wider than the gap between their
    edges; on a grid :data:`BILATERAL_SCALE` times coarser); then the guided filter on
    ``guide`` (``[H, W]`` or ``[H, W, 3]``). Where ``nearest_at`` (``[H, W] bool``) the
    log-guide is the log-depth of the nearest return
    (:func:`mmfusion.fuse.spread.nearest_sample_map`): where the image is dark and
    nothing else tells where one surface ends, each pixel keeps to the surface of its
    nearest beam, and the returns of that surface are averaged over it."""
    if nearest_at is not None:
        near = np.log(nearest_sample_map(shape, smp.uv, smp.depth_m.astype(np.float32), BILATERAL_SCALE))
        base = np.full(shape, np.nan, np.float32) if guide_log is None else guide_log
        guide_log = np.where(nearest_at, near, base).astype(np.float32)
    if guide_log is not None:
        mm, density = coarse_guided_blur_by_depth(shape, smp.uv, smp.depth_m, weights, sigma_px, guide_log,
                                                  sigma_log, BILATERAL_SCALE)
    else:
        mm, density = normalized_blur(shape, smp.uv, smp.depth_m, weights, sigma_px)
    mm_conf, _ = normalized_blur(shape, smp.uv, smp.confidence, np.ones_like(smp.confidence), sigma_px,
                                 BILATERAL_SCALE)
    if guide is not None:
        mm = guided(guide, mm, radius_px, eps)
    return mm, np.nan_to_num(mm_conf) * np.clip(density, 0, 1)


_WORKERS: dict[int, ThreadPoolExecutor] = {}


def _worker() -> ThreadPoolExecutor:
    """The one background thread of the ``fused`` fuser, made on first use in each
    process (a forked child does not inherit its parent's running thread)."""
    pid = os.getpid()
    if pid not in _WORKERS:
        _WORKERS.clear()
        _WORKERS[pid] = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mmfusion-fused")
    return _WORKERS[pid]


def _floor_seen_through(floor: np.ndarray, through_k: np.ndarray, smp: DepthSamples,
                        weights: np.ndarray, sigma_px: float, margin_px: float) -> np.ndarray:
    """``[H, W] bool``: the floor seen through a pane that stands on it (step 6).

    The pieces, of at least :data:`MIN_PIECE <mmfusion.fuse.floor.MIN_PIECE>` of the
    image, of ``floor`` (``[H, W] bool``) where most of mmWave's returns (spread by
    normalized convolution, Gaussian ``sigma_px`` [px], sample ``weights`` ``[K]``) are
    seen through (``through_k`` ``[K] bool``: nearer than everything the locally scaled
    net sees within the leak window of ``margin_px`` [px]). Two kinds of return do not
    count: those nearer the image's border than ``margin_px``, whose leak window reaches
    past what the camera sees (a table's front just below the frame), and, by the
    piece size, a few returns together (a chair's metal base leaking farther than the
    window)."""
    h, w = floor.shape
    m = float(margin_px)
    inside = ((smp.uv[:, 0] > m) & (smp.uv[:, 0] < w - m) & (smp.uv[:, 1] > m) & (smp.uv[:, 1] < h - m))
    t = through_k & inside
    frac, _ = normalized_blur((h, w), smp.uv, t.astype(np.float64), weights + t, sigma_px)
    return big_pieces(floor & (np.nan_to_num(frac) > 0.5))


def _claim(plane: np.ndarray, plane_depth: np.ndarray, plane_conf: np.ndarray, mask: np.ndarray,
           dp: np.ndarray, confidence: float) -> None:
    """Add a pane's ``mask`` (its plane depth ``dp`` [m]) to the panes found so far, in
    place (all ``[H, W]``): where two panes claim a pixel the nearer one is what its ray
    meets first."""
    with np.errstate(invalid="ignore"):
        take = mask & (~plane | (dp < plane_depth))
    plane |= take
    plane_depth[take] = dp[take]
    plane_conf[take] = confidence


def _box(mask: np.ndarray, margin: int) -> tuple[slice, slice] | None:
    """The bounding box of ``mask`` ``[H, W]`` grown by ``margin`` px (clipped), as
    slices; None when the mask is empty."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return None
    h, w = mask.shape
    return (slice(max(0, rows[0] - margin), min(h, rows[-1] + margin + 1)),
            slice(max(0, cols[0] - margin), min(w, cols[-1] + margin + 1)))


def _edges(gray: np.ndarray | None, lit: np.ndarray, shape: tuple[int, int]):
    """A callable returning the image's edges ``[H, W] bool`` (none without an image),
    computed on the first call only (under a lock: the floor asks from the second
    core): the panes and the floor share them, and a frame that needs neither does not
    pay for them."""
    lock = threading.Lock()

    @functools.cache
    def compute() -> np.ndarray:
        return image_edges(gray, lit) if gray is not None else np.zeros(shape, bool)

    def get() -> np.ndarray:
        with lock:
            return compute()

    return get


def _dark_pane(pane, mask: np.ndarray, dp: np.ndarray, mm: np.ndarray, smp: DepthSamples,
               o: dict) -> bool:
    """Whether a plane found in the dark is a pane, not an opaque wall seen head-on: on
    at least half of its region mmWave has no return or one farther than the plane by
    more than max(``transparent_m``, ``transparent_rel`` x depth) (a pane transmits), or
    (with ``dark_coplanar``) mmWave's returns in the region do not lie on one plane
    (:func:`mmfusion.fuse.planes.returns_coplanar`: a diffuse wall returns from its whole
    face; a pane that reflects more than it transmits shows its specular point, at one
    range, in many beams)."""
    if not mask.any():
        return False
    with np.errstate(invalid="ignore"):
        beyond = ~np.isfinite(mm) | (mm - dp > np.maximum(o["transparent_m"], o["transparent_rel"] * dp))
    if np.mean(beyond[mask]) >= 0.5:
        return True
    return bool(o["dark_coplanar"]) and not returns_coplanar(pane, smp, mask)


def _held_out_weight(smp, shape, lk, wk, aligned, mm_w, sig_sc, sig_mm, spacing) -> np.ndarray:
    """``[H, W]`` weight in [0, 1] of the RGB depth against mmWave from held-out samples.

    The samples are split in two by a spatial checkerboard of one beam spacing; each half
    predicts the other's depths twice: by the locally scaled net (local scale from its own
    half) and by mmWave alone (its own half spread). The local mean square log errors of
    the two predictions, E_rgb and E_mm, give the weight E_mm / (E_mm + E_rgb): RGB where
    the net's shape predicts mmWave's unseen samples better than mmWave's neighbours do.
    """
    cell = np.floor(smp.uv / max(spacing, 1.0)).astype(np.int64)
    half = (cell[:, 0] + cell[:, 1]) % 2 == 0
    err_rgb = np.zeros(smp.k)
    err_mm = np.zeros(smp.k)
    a_k = sample_image(aligned, smp.uv)
    for fit in (half, ~half):
        test = ~fit
        lf = normalized_blur_at(shape, smp.uv, lk, wk * fit, sig_sc, smp.uv)
        mf = normalized_blur_at(shape, smp.uv, smp.depth_m, mm_w * fit, sig_mm * 1.5, smp.uv)
        with np.errstate(divide="ignore", invalid="ignore"):
            pr = a_k * np.exp(np.nan_to_num(lf))
            err_rgb[test] = np.log(pr / smp.depth_m)[test] ** 2
            err_mm[test] = np.log(mf / smp.depth_m)[test] ** 2
    ok = np.isfinite(err_rgb) & np.isfinite(err_mm)
    e_rgb, _ = normalized_blur(shape, smp.uv, np.where(ok, err_rgb, 0.0), wk * ok, sig_sc)
    e_mm, _ = normalized_blur(shape, smp.uv, np.where(ok, err_mm, 0.0), wk * ok, sig_sc)
    e_rgb = np.nan_to_num(e_rgb, nan=1.0) + 1e-4
    e_mm = np.nan_to_num(e_mm, nan=1.0) + 1e-4
    return (e_mm / (e_mm + e_rgb)).astype(np.float32)

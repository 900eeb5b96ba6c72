"""mmWave per-beam ranges as sparse metric depth samples on the camera image.

Each beam m points along the unit direction u_m (camera frame) from the array reference
point o (``array_offset_m``, camera frame). Its range estimate rho_m (eq. range_map) puts
the return at the 3-D point

    P_m = o + rho_m u_m                       (camera frame, [m]),

whose depth is the camera z of P_m (eq. depth_map generalised to an offset array) and
whose image position is the projection of P_m through the pycolmap camera (distortion
included, :meth:`mmfusion.world.camera.Camera.project`). With o = 0 the point lands on
the beam's own ``image_points``; with o != 0 it moves by the parallax of the offset,
which depends on the range, so the alignment is done per estimate, not per beam.

This works for every codebook: the beam grid is never used, only the directions, so
rectangular (on the camera grid), oversampled and DFT beams (off the grid, Fig.
BF_codebook_mismatch) go through the same code; beams without an estimate (NaN range)
or with an invalid direction are dropped.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from mmfusion.constants import SPEED_OF_LIGHT
from mmfusion.errors import InputError

MARGIN_FULL_DB = 20.0
"""Detection margin over the threshold [dB] at which the margin confidence reaches 1."""
SPREAD_HALF_M = 0.5
"""Cluster / candidate range spread [m] at which the spread confidence falls to 1/2."""


@dataclass(frozen=True)
class DepthSamples:
    """K sparse metric depth samples on the image, one per beam with an estimate.

    Attributes:
        uv: ``[K, 2] float64`` image position (u right, v down) [px], COLMAP convention
            (pixel (i, j) has its centre at (i + 0.5, j + 0.5)).
        depth_m: ``[K] float64`` camera z of the return point [m].
        range_m: ``[K] float64`` range from the array reference point [m].
        points_m: ``[K, 3] float64`` return points in the camera frame [m].
        directions: ``[K, 3] float64`` unit beam directions (camera frame).
        confidence: ``[K] float64`` in [0, 1] (detection margin x cluster spread).
        footprint_px: ``[K] float64`` radius on the image of the area the beam stands
            for [px] (half the distance to the nearest other sample, at least 0.5 px).
        beam: ``[K] int64`` index of the beam each sample came from.
        origin_m: ``[3]`` the array reference point o in the camera frame [m].
        strength_w: ``[K] float64`` detected power of each return [W] (or any linear
            power unit: only ratios are used; NaN: unknown), or None when the source
            gives none.
    """

    uv: np.ndarray
    depth_m: np.ndarray
    range_m: np.ndarray
    points_m: np.ndarray
    directions: np.ndarray
    confidence: np.ndarray
    footprint_px: np.ndarray
    beam: np.ndarray
    origin_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    strength_w: np.ndarray | None = None

    @property
    def k(self) -> int:
        return int(self.depth_m.shape[0])

    def subset(self, keep: np.ndarray) -> DepthSamples:
        """The samples where ``keep`` (``[K] bool``) is true."""
        keep = np.asarray(keep, dtype=bool)
        return DepthSamples(*(getattr(self, f)[keep] for f in (
            "uv", "depth_m", "range_m", "points_m", "directions", "confidence",
            "footprint_px", "beam")), origin_m=self.origin_m,
            strength_w=None if self.strength_w is None else self.strength_w[keep])


def beam_confidence(
    strength: np.ndarray | None,
    threshold_w: float | np.ndarray | None,
    spread_m: np.ndarray | None,
    n: int,
) -> np.ndarray:
    """``[n]`` per-beam confidence in [0, 1].

    margin term: c_a = clip(10 log10(strength / threshold) / MARGIN_FULL_DB, 0, 1) — a
    return just over the detection threshold is barely trusted, one 20 dB over it fully;
    spread term: c_s = 1 / (1 + (spread / SPREAD_HALF_M)^2) — a beam whose returns are
    spread over a long range interval (grazing floor, several surfaces in the beam) has an
    uncertain range. Missing inputs count as 1; NaN strength gives 0.
    """
    conf = np.ones(n)
    if strength is not None and threshold_w is not None:
        s = np.asarray(strength, dtype=np.float64).reshape(-1)
        th = np.broadcast_to(np.asarray(threshold_w, dtype=np.float64), s.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            margin_db = 10.0 * np.log10(s / th)
        conf = conf * np.clip(np.nan_to_num(margin_db, nan=0.0) / MARGIN_FULL_DB, 0.0, 1.0)
    if spread_m is not None:
        sp = np.nan_to_num(np.asarray(spread_m, dtype=np.float64).reshape(-1), nan=0.0)
        conf = conf / (1.0 + (sp / SPREAD_HALF_M) ** 2)
    return conf


def ranges_spread_m(ranges) -> np.ndarray:
    """``[M]`` range spread [m] of each beam's cluster (``meta['cluster_lo'/'cluster_hi']``)
    or else of its candidate delay set, from a :class:`mmfusion.estimates.BeamRanges`."""
    to_m = ranges.sample_period_s * SPEED_OF_LIGHT / 2.0
    meta = ranges.meta or {}
    if "cluster_lo" in meta and "cluster_hi" in meta:
        lo = np.asarray(meta["cluster_lo"], dtype=np.float64)
        hi = np.asarray(meta["cluster_hi"], dtype=np.float64)
        return np.abs(hi - lo) * to_m
    return np.array([float(np.ptp(c)) * to_m if len(c) else 0.0 for c in ranges.candidates])


def align_ranges(
    range_m: np.ndarray,
    directions: np.ndarray,
    array_offset_m,
    camera,
    confidence: np.ndarray | None = None,
    strength_w: np.ndarray | None = None,
) -> DepthSamples:
    """Per-beam ranges -> 3-D points -> camera image: the sparse depth samples.

    Args:
        range_m: ``[M]`` ranges from the array reference point [m]; NaN = no estimate.
        directions: ``[M, 3]`` beam directions in the camera frame (normalised here).
        array_offset_m: ``[3]`` array reference point in the camera frame [m].
        camera: :class:`mmfusion.world.camera.Camera` (pycolmap intrinsics, distortion).
        confidence: ``[M]`` per-beam confidence in [0, 1] (default 1).
        strength_w: ``[M]`` detected power of each return [W] (NaN: unknown), or None.

    Samples whose point is behind the camera or projects outside the image are dropped.
    """
    rho = np.asarray(range_m, dtype=np.float64).reshape(-1)
    d = np.asarray(directions, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] != 3:
        raise InputError("beams.directions", f"must be [M, 3], got {d.shape}")
    if d.shape[0] != rho.shape[0]:
        raise InputError("ranges.range_m",
                         f"has {rho.shape[0]} values for {d.shape[0]} beam directions")
    if not np.all(np.isfinite(d)):
        raise InputError("beams.directions", "must be finite (no NaN/inf)")
    norm = np.linalg.norm(d, axis=1)
    if np.any(norm < 1e-12):
        raise InputError("beams.directions", "must be non-zero vectors")
    d = d / norm[:, None]
    o = np.asarray(array_offset_m, dtype=np.float64).reshape(-1)
    if o.shape != (3,) or not np.all(np.isfinite(o)):
        raise InputError("array.offset_m", "must be 3 finite numbers [m]")
    conf = np.ones_like(rho) if confidence is None else np.asarray(confidence, np.float64)
    if conf.shape != rho.shape:
        raise InputError("ranges.confidence", f"must be [M={rho.shape[0]}], got {conf.shape}")
    power = None
    if strength_w is not None:
        power = np.asarray(strength_w, dtype=np.float64).reshape(-1)
        if power.shape != rho.shape:
            raise InputError("ranges.strength", f"must be [M={rho.shape[0]}], got {power.shape}")
    ok = np.isfinite(rho) & (rho > 0)
    idx = np.flatnonzero(ok)
    pts = o + rho[idx, None] * d[idx]  # P_m = o + rho_m u_m
    uv = camera.project(pts)
    inside = (np.all(np.isfinite(uv), axis=1) & (uv[:, 0] >= 0) & (uv[:, 0] < camera.width)
              & (uv[:, 1] >= 0) & (uv[:, 1] < camera.height) & (pts[:, 2] > 0))
    idx, pts, uv = idx[inside], pts[inside], uv[inside]
    return DepthSamples(
        uv=uv,
        depth_m=pts[:, 2].copy(),
        range_m=rho[idx],
        points_m=pts,
        directions=d[idx],
        confidence=np.clip(np.nan_to_num(conf[idx], nan=0.0), 0.0, 1.0),
        footprint_px=footprints_px(uv),
        beam=idx.astype(np.int64),
        origin_m=o.copy(),
        strength_w=None if power is None else power[idx],
    )


def footprints_px(uv: np.ndarray) -> np.ndarray:
    """``[K]`` half the distance from each image point to its nearest neighbour [px]
    (>= 0.5 px): the radius of the image area a sample stands for."""
    if uv.shape[0] < 2:
        return np.full(uv.shape[0], 0.5)
    dist, _ = cKDTree(uv).query(uv, k=2)
    return np.maximum(0.5 * dist[:, 1], 0.5)


def samples_from_ranges(ranges, beams, array_offset_m, camera, array=None,
                        carrier_hz: float | None = None) -> DepthSamples:
    """Depth samples of a run's :class:`BeamRanges` taken with :class:`Beams`, with the
    confidence of :func:`beam_confidence` (margin over ``meta['threshold_w']``, spread).

    With the ``array`` (:class:`mmfusion.radio.array.UPA`) and carrier, each footprint is
    at least the beam's half-power half-width on the image (:func:`beam_halfwidth_rad`
    of the beam nearest boresight, times the focal length)."""
    meta = ranges.meta or {}
    conf = beam_confidence(ranges.strength, meta.get("threshold_w"), ranges_spread_m(ranges),
                           beams.m)
    smp = align_ranges(ranges.range_m, beams.directions, array_offset_m, camera, conf,
                       ranges.strength)
    if array is not None and carrier_hz is not None and smp.k:
        hw = beam_halfwidth_rad(beams, array, carrier_hz)
        radius = float(np.mean(camera.focal_px)) * np.tan(hw)
        smp = dataclasses.replace(smp, footprint_px=np.maximum(smp.footprint_px, radius))
    return smp


def beam_halfwidth_rad(beams, array, carrier_hz: float, n: int = 721) -> float:
    """Half-power half-width [rad] of the two-way pattern |g|^2 of the beam nearest
    boresight, the mean of its horizontal and vertical cuts (``Beams.gains``)."""
    m = int(np.argmax(beams.directions[:, 2]))
    u0 = beams.directions[m]
    ang = np.linspace(-np.pi / 4, np.pi / 4, n)
    widths = []
    for axis in (np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])):
        # rotate u0 about ``axis`` by each angle (Rodrigues)
        c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]
        u = u0 * c + np.cross(axis, u0) * s + axis * (axis @ u0) * (1 - c)
        one = _one_beam(beams, m)
        p = np.abs(one.gains(u, u, array, carrier_hz)[0]) ** 2
        above = p >= 0.5 * p.max()
        i0 = int(np.argmax(p))
        lo = i0
        while lo > 0 and above[lo - 1]:
            lo -= 1
        hi = i0
        while hi < n - 1 and above[hi + 1]:
            hi += 1
        widths.append(0.5 * (ang[hi] - ang[lo]))
    return float(np.mean(widths))


def _one_beam(beams, m: int):
    """The one-beam :class:`mmfusion.beams.Beams` holding beam ``m`` of ``beams``."""
    from mmfusion.beams import Beams

    f = None if beams.factors is None else tuple(x[m:m + 1] for x in beams.factors)
    return Beams(beams.tx[m:m + 1], beams.rx[m:m + 1], (1, 1), beams.directions[m:m + 1],
                 beams.image_points[m:m + 1], beams.name, f)


def sample_image(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Values ``[K]`` of an ``[H, W]`` image at the pixels holding ``uv`` (nearest)."""
    h, w = img.shape[:2]
    j = np.clip(np.floor(uv[:, 0]).astype(np.int64), 0, w - 1)
    i = np.clip(np.floor(uv[:, 1]).astype(np.int64), 0, h - 1)
    return img[i, j]

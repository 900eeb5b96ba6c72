"""Edge-on panes (mmfusion.fuse.edge_on) in a synthetic glass corridor with known truth.

Camera frame: x right, y down, z forward; up = (0, -1, 0). The corridor has a floor
1.5 m below the camera, a ceiling 1.2 m above it, a far wall at z = 12 m, a right wall
at x = 1.2 m and, on the left, either a glass wall at x = -1.5 m with an office behind
it (its wall at x = -5 m) or an opaque wall there. mmWave returns from the first opaque
surface along each beam; the glass returns a beam only at its bottom and top edge (the
dihedral corners it makes with the floor and the ceiling) to the beams whose footprint
(3 deg half-width: a 16-element array's two-way beam) holds an edge.
"""

from __future__ import annotations

import numpy as np
import pytest

from mmfusion.fuse.align import align_ranges
from mmfusion.fuse.edge_on import edge_on_panes, may_occlude, pane_rectangle
from mmfusion.fuse.fused import SOURCE, fuse_depth
from mmfusion.fusion_types import FusionInputs
from mmfusion.metrics import abs_rel
from mmfusion.world.camera import Camera

W, H = 320, 180
CAM = Camera.from_fov(100.0, 16 / 9, W, H)
UP = np.array([0.0, -1.0, 0.0])
FLOOR_Y, CEIL_Y = 1.5, -1.2  # camera y of floor and ceiling (y down)
GLASS_X, OFFICE_X, RIGHT_X, FAR_Z = -1.5, -5.0, 1.2, 12.0
FOOTPRINT_RAD = np.deg2rad(3.0)


def _hit(rays: np.ndarray, axis: int, value: float) -> np.ndarray:
    """Distance along unit rays ``[..., 3]`` to the plane X[axis] = value (inf if none)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = value / rays[..., axis]
    return np.where(np.isfinite(t) & (t > 0), t, np.inf)


def _trace(rays: np.ndarray, glass: bool, opaque_left: bool = False, facing: bool = False):
    """``(t_first, t_opaque)`` [m] along unit rays: the first surface (the glass
    included) and the first opaque one (the office wall behind the glass, or the
    opaque left wall). With ``facing`` the glass stands across the corridor at z = 4 m
    instead (and no office: the far wall is behind it)."""
    t_floor, t_ceil = _hit(rays, 1, FLOOR_Y), _hit(rays, 1, CEIL_Y)
    t_far, t_right = _hit(rays, 2, FAR_Z), _hit(rays, 0, RIGHT_X)
    t_left = _hit(rays, 2, 4.0) if facing else _hit(rays, 0, GLASS_X)
    t_office = np.inf if facing else _hit(rays, 0, OFFICE_X)
    base = np.minimum.reduce([t_floor, t_ceil, t_far, t_right])
    if opaque_left:
        t = np.minimum(base, t_left)
        return t, t
    if not glass:
        return base, base
    t_opaque = np.minimum(base, t_office)
    return np.minimum(t_opaque, t_left), t_opaque


def _beams(step_deg: float = 1.5) -> np.ndarray:
    """Unit beam directions on an azimuth x elevation grid (+-48 deg x +-26 deg)."""
    az, el = np.meshgrid(np.deg2rad(np.arange(-48, 48.1, step_deg)),
                         np.deg2rad(np.arange(-26, 26.1, step_deg)))
    d = np.stack([np.sin(az) * np.cos(el), -np.sin(el), np.cos(az) * np.cos(el)], -1).reshape(-1, 3)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _samples(kind: str):
    """The corridor's mmWave samples: ``kind`` 'glass' (edges only), 'opaque' (the left
    wall returns everywhere), 'none' (no left wall) or 'facing' (the glass across the
    corridor, edges only)."""
    d = _beams()
    t_first, t_opaque = _trace(d, kind in ("glass", "facing"), kind == "opaque", kind == "facing")
    rng = t_opaque.copy()
    if kind in ("glass", "facing"):
        on_glass = t_first < t_opaque
        y = (d * t_first[:, None])[:, 1]
        reach = t_first * np.tan(FOOTPRINT_RAD)
        edge = on_glass & ((np.abs(y - FLOOR_Y) < reach) | (np.abs(y - CEIL_Y) < reach))
        rng = np.where(edge, t_first, t_opaque)
    ok = np.isfinite(rng)
    return align_ranges(rng[ok], d[ok], np.zeros(3), CAM, np.full(int(ok.sum()), 0.6))


def test_glass_wall_seen_edge_on_is_found_by_its_edges():
    """One pane: normal within 1 deg of the x axis, plane within 5 cm of x = -1.5 m,
    bottom and top edge within 0.3 m of the floor and the ceiling."""
    panes = edge_on_panes(_samples("glass"), UP)
    assert len(panes) == 1
    p = panes[0]
    assert np.degrees(np.arccos(min(1.0, abs(p.normal[0])))) < 1.0, p.normal
    assert abs(p.offset_m / abs(p.normal[0]) - abs(GLASS_X)) < 0.05
    assert abs(p.bottom_m - (-FLOOR_Y)) < 0.3 and abs(p.top_m - (-CEIL_Y)) < 0.3


@pytest.mark.parametrize("kind", ["opaque", "none"])
def test_no_edge_on_pane_on_an_opaque_wall_or_through_the_device(kind):
    """An opaque wall returns at every height; without a left wall the floor and ceiling
    returns of each beam column lie on an upright plane through the device: neither is
    a pane."""
    assert edge_on_panes(_samples(kind), UP) == []


def test_no_edge_on_pane_without_up_or_head_on():
    """Without gravity nothing is sought; a glass wall that a beam meets head-on (the
    glass across the corridor) is left to the specular path."""
    assert edge_on_panes(_samples("glass"), None) == []
    assert edge_on_panes(_samples("facing"), UP) == []


def test_pane_rectangle_lies_on_the_plane_between_its_edges():
    """Pixels of the rectangle have depths on the plane x = -1.5 m and heights between
    the edges; none lies right of the camera."""
    p = edge_on_panes(_samples("glass"), UP)[0]
    rays = CAM.pixel_rays().astype(np.float32)
    dp = pane_rectangle(p, rays, UP)
    ok = np.isfinite(dp)
    assert ok.sum() > 0.15 * ok.size
    pts = (dp[ok] / rays[ok][:, 2])[:, None] * rays[ok]
    assert np.median(np.abs(pts[:, 0] - GLASS_X)) < 0.05 and np.max(np.abs(pts[:, 0] - GLASS_X)) < 0.15
    assert np.all(-pts[:, 1] >= p.bottom_m - 0.31) and np.all(-pts[:, 1] <= p.top_m + 0.31)


@pytest.mark.parametrize("lit", [True, False])
def test_fused_paints_the_edge_on_pane(lit):
    """The net sees through the glass (the office), mmWave sees its edges: with
    ``edge_on_panes`` the glass pixels are the plane within 5 cm (90 %), the pane does
    not spill onto the opaque pixels (2 %) nor makes them worse (AbsRel + 0.002), and
    the map's AbsRel is less than half of that without it."""
    rays = CAM.pixel_rays()
    t_first, t_opaque = _trace(rays, glass=True)
    truth = (t_first * rays[..., 2]).astype(np.float32)
    seen = (t_opaque * rays[..., 2]).astype(np.float32)
    glass = t_first < t_opaque - 1e-6
    assert glass.mean() > 0.15
    rgb = np.full((H, W, 3), 150 if lit else 3, np.uint8)
    rgb += np.random.default_rng(0).integers(0, 4, rgb.shape, dtype=np.uint8)
    mm = np.full((H, W), np.nan, np.float32)
    inp = FusionInputs(mm, np.zeros((H, W), np.float32), rgb, seen, "metric", _samples("glass"), CAM,
                       up=UP)
    det = fuse_depth(inp, {"dark_walls": False})  # the pane alone (walls in the dark: their own test)
    err = np.abs(det.fused.depth - truth)
    assert np.mean(err[glass] < 0.05) > 0.9
    assert np.mean(det.fused.source[glass] == SOURCE["plane"]) > 0.9
    off = fuse_depth(inp, {"edge_on_panes": False, "dark_walls": False})
    assert np.mean(det.plane[~glass] & ~off.plane[~glass]) < 0.02  # the pane stays on the glass
    opaque = ~glass & np.isfinite(truth)
    worse = abs_rel(det.fused.depth[opaque], truth[opaque]) - abs_rel(off.fused.depth[opaque], truth[opaque])
    assert worse <= 0.002
    assert abs_rel(det.fused.depth, truth) < 0.5 * abs_rel(off.fused.depth, truth)


def _rot_y(deg: float) -> np.ndarray:
    a = np.deg2rad(deg)
    return np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])


def test_pane_normal_snaps_to_a_known_wall_within_the_snap_angle():
    """A pane seen head-on with normal (0, 0, 1) turned by 4 deg about up: the edge-on
    pane's normal becomes its horizontal perpendicular exactly; turned by 12 deg (past
    SNAP_DEG) it is ignored and the normal stays within 1 deg of the true x axis."""
    smp = _samples("glass")
    for deg, snapped in ((4.0, True), (12.0, False)):
        axis = _rot_y(deg) @ np.array([0.0, 0.0, 1.0])
        p = edge_on_panes(smp, UP, [(axis, 100.0)])[0]
        perp = _rot_y(deg) @ np.array([1.0, 0.0, 0.0])
        if snapped:
            assert abs(abs(float(p.normal @ perp)) - 1.0) < 1e-9
        else:
            assert np.degrees(np.arccos(min(1.0, abs(p.normal[0])))) < 1.0


def test_nearer_pane_wins_a_pixel_two_panes_claim():
    """Where two panes' masks overlap, the pixel takes the nearer plane's depth (what
    its ray meets first), whichever pane came first."""
    from mmfusion.fuse.fused import _claim

    for order in ((4.0, 2.0), (2.0, 4.0)):
        plane = np.zeros((2, 2), bool)
        depth = np.full((2, 2), np.nan, np.float32)
        conf = np.zeros((2, 2), np.float32)
        for d in order:
            mask = np.array([[True, True], [d == 4.0, d == 2.0]])
            _claim(plane, depth, conf, mask, np.full((2, 2), d, np.float32), d / 10)
        assert depth[0, 0] == depth[0, 1] == 2.0 and conf[0, 0] == np.float32(0.2)
        assert depth[1, 0] == 4.0 and depth[1, 1] == 2.0


def test_only_returns_between_the_camera_and_the_pane_may_occlude_it():
    """Points on the segments from the camera to points of the pane's rectangle (more
    than 6 cm inside its edges) may stand in front of it (every one is flagged); the
    floor and the ceiling of the corridor, and points 10 cm below the bottom edge or
    above the top edge, are never in front of it (none is flagged)."""
    from mmfusion.fuse.align import DepthSamples

    p = edge_on_panes(_samples("glass"), UP)[0]
    rays = CAM.pixel_rays().astype(np.float32)
    dp = pane_rectangle(p, rays, UP)
    ok = np.isfinite(dp)
    on_pane = ((dp[ok] / rays[ok][:, 2])[:, None] * rays[ok])[::7]
    h = -on_pane[:, 1]  # the edges' own 5 cm are left out by design
    on_pane = on_pane[(h > p.bottom_m + 0.06) & (h < p.top_m - 0.06)]
    frac = np.random.default_rng(1).uniform(0.05, 1.0, (on_pane.shape[0], 1))
    front = on_pane * frac  # between the camera (the origin) and the pane
    xz = np.random.default_rng(2).uniform([-1.4, 1.0], [1.1, 11.0], (500, 2))
    floor = np.stack([xz[:, 0], np.full(500, FLOOR_Y), xz[:, 1]], 1)
    ceiling = np.stack([xz[:, 0], np.full(500, CEIL_Y), xz[:, 1]], 1)
    below = np.stack([xz[:, 0], np.full(500, -(p.bottom_m - 0.1)), xz[:, 1]], 1)
    above = np.stack([xz[:, 0], np.full(500, -(p.top_m + 0.1)), xz[:, 1]], 1)

    def flags(pts):
        k = pts.shape[0]
        smp = DepthSamples(np.zeros((k, 2)), pts[:, 2], np.linalg.norm(pts, axis=1), pts,
                           pts / np.linalg.norm(pts, axis=1, keepdims=True), np.ones(k),
                           np.ones(k), np.arange(k))
        return may_occlude(smp, p, UP)

    assert np.all(flags(front.astype(np.float64)))
    for pts in (floor, ceiling, below, above):
        assert not np.any(flags(pts))


def _corridor_inputs(lit=True):
    rays = CAM.pixel_rays()
    _, t_opaque = _trace(rays, glass=True)
    rgb = np.full((H, W, 3), 150 if lit else 3, np.uint8)
    rgb += np.random.default_rng(0).integers(0, 4, rgb.shape, dtype=np.uint8)
    return FusionInputs(np.full((H, W), np.nan, np.float32), np.zeros((H, W), np.float32), rgb,
                        (t_opaque * rays[..., 2]).astype(np.float32), "metric", _samples("glass"),
                        CAM, up=UP)


def test_the_second_core_changes_nothing(monkeypatch):
    """The Hough transforms and the floor run on a background thread: the maps are
    bit-identical to running them in line."""
    from concurrent.futures import Future

    import mmfusion.fuse.fused as fused_mod

    class InLine:
        def submit(self, fn, *args):
            f = Future()
            f.set_result(fn(*args))
            return f

    inp = _corridor_inputs()
    threaded = fuse_depth(inp).fused
    monkeypatch.setattr(fused_mod, "_worker", lambda: InLine())
    inline = fuse_depth(inp).fused
    for a, b in ((threaded.depth, inline.depth), (threaded.confidence, inline.confidence),
                 (threaded.source, inline.source)):
        assert np.array_equal(a, b, equal_nan=True)


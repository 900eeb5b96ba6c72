"""Floor and ceiling in the dark from mmWave alone (mmfusion.fuse.dark_levels), in a
synthetic box room with known truth.

Camera frame: x right, y down, z forward; up = (0, -1, 0). Floor 1.5 m below the camera,
ceiling 1.2 m above it, side walls at x = -2 m and 2.5 m, far wall at z = 7 m. mmWave
returns from the first surface along each beam; a quarter of the floor and ceiling
returns read short (the nearest strong point of a grazing footprint: up to 25 % of the
range nearer along the beam), as grazing beams do.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mmfusion.fuse.align import align_ranges
from mmfusion.fuse.dark_levels import dark_levels
from mmfusion.fuse.floor import level_height
from mmfusion.fuse.fused import SOURCE, fuse_depth
from mmfusion.fuse.planes import within_px
from mmfusion.fusion_types import FusionInputs
from mmfusion.metrics import abs_rel
from mmfusion.world.camera import Camera

W, H = 320, 180
CAM = Camera.from_fov(100.0, 16 / 9, W, H)
UP = np.array([0.0, -1.0, 0.0])
FLOOR_Y, CEIL_Y, LEFT_X, RIGHT_X, FAR_Z = 1.5, -1.2, -2.0, 2.5, 7.0


def _trace(rays):
    """``(t, which)``: distance [m] along unit rays to the first surface, and which
    (0 floor, 1 ceiling, 2 wall)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = [v / rays[..., a] for a, v in ((1, FLOOR_Y), (1, CEIL_Y), (0, LEFT_X), (0, RIGHT_X), (2, FAR_Z))]
    ts = np.stack([np.where(np.isfinite(t) & (t > 0), t, np.inf) for t in ts], -1)
    k = np.argmin(ts, -1)
    return np.min(ts, -1), np.minimum(k, 2)


def _samples(short=0.25, seed=0):
    az, el = np.meshgrid(np.deg2rad(np.arange(-48, 48.1, 1.5)), np.deg2rad(np.arange(-26, 26.1, 1.5)))
    d = np.stack([np.sin(az) * np.cos(el), -np.sin(el), np.cos(az) * np.cos(el)], -1).reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t, which = _trace(d)
    rng = np.random.default_rng(seed)
    reads_short = (which < 2) & (rng.uniform(size=t.size) < 0.25)
    t = np.where(reads_short, t * (1 - rng.uniform(0, short, t.size)), t)
    return align_ranges(t, d, np.zeros(3), CAM, np.full(t.size, 0.6))


def test_level_heights_are_the_floor_and_the_ceiling():
    """The farthest layer of returns below and above the camera is the floor (1.5 m)
    and the ceiling (1.2 m) within 3 cm, although a quarter of their returns read up
    to 25 % short (they lie nearer the camera's height)."""
    smp = _samples()
    assert abs(level_height(smp.points_m @ -UP) - FLOOR_Y) < 0.03
    assert abs(level_height(smp.points_m @ UP) - (-CEIL_Y)) < 0.03
    assert level_height(np.array([0.1, 0.2, 0.25])) is None  # nothing beyond 0.3 m


def test_dark_fused_map_takes_floor_and_ceiling_planes():
    """Lights off: with ``dark_levels`` more than 70 % of the floor and ceiling pixels
    (those the mmWave map's agreement reaches from the beams' support) are the plane,
    98 % of them within 2 cm; under 8 % of the wall pixels are taken (near the corners,
    where the planes meet the walls and the spread map agrees with both), the walls'
    AbsRel rising by at most 0.002; the map's AbsRel drops below 0.7 of that without it.
    Lit, with ``lit_ceiling`` off nothing changes (the net draws the floor there)."""
    rays = CAM.pixel_rays()
    t, which = _trace(rays)
    truth = (t * rays[..., 2]).astype(np.float32)
    level = which < 2
    smp = _samples()
    for lit in (False, True):
        rgb = np.full((H, W, 3), 3 if not lit else 150, np.uint8)
        net = truth * np.float32(1.3)  # a net that is metric but off by 30 %
        inp = FusionInputs(np.full((H, W), np.nan, np.float32), np.zeros((H, W), np.float32), rgb,
                           net, "metric", smp, CAM, up=UP)
        on = fuse_depth(inp, {"dark_walls": False, "lit_ceiling": not lit}).fused
        off = fuse_depth(inp, {"dark_levels": False, "dark_walls": False}).fused
        if lit:
            assert np.array_equal(on.depth, off.depth, equal_nan=True)
            continue
        err = np.abs(on.depth - truth)
        taken = on.source == SOURCE["plane"]
        assert np.mean(taken[level]) > 0.7  # the beams reach 26 deg up and down, the image 34
        assert np.mean(err[taken & level] < 0.02) > 0.98
        wall = ~level
        assert np.mean(taken[wall]) < 0.08  # near the corners, where the planes meet the walls
        assert abs_rel(on.depth[wall], truth[wall]) <= abs_rel(off.depth[wall], truth[wall]) + 0.002
        assert abs_rel(on.depth, truth) < 0.7 * abs_rel(off.depth, truth)


def test_lit_ceiling_takes_the_ceiling_and_leaves_the_floor_to_the_net():
    """Lights on, with ``lit_ceiling``: over 70 % of the ceiling's pixels are its plane,
    98 % of them within 2 cm, where a net off by 30 % had them; the floor is what it is
    without (step 6, the net's floor, and not mmWave's) and under 8 % of the walls are
    taken. Where the net sees a surface at 0.4 of the ceiling's depth, the plane is
    vetoed, and kept elsewhere."""
    rays = CAM.pixel_rays()
    t, which = _trace(rays)
    truth = (t * rays[..., 2]).astype(np.float32)
    inp = FusionInputs(np.full((H, W), np.nan, np.float32), np.zeros((H, W), np.float32),
                       np.full((H, W, 3), 150, np.uint8), truth * np.float32(1.3), "metric", _samples(),
                       CAM, up=UP)
    on = fuse_depth(inp, {"dark_walls": False}).fused
    off = fuse_depth(inp, {"dark_walls": False, "lit_ceiling": False}).fused
    ceiling, floor, wall = which == 1, which == 0, which == 2
    taken = (on.source == SOURCE["plane"]) & (off.source != SOURCE["plane"])
    assert np.mean(taken[ceiling]) > 0.7
    assert np.mean(np.abs(on.depth - truth)[taken & ceiling] < 0.02) > 0.98
    assert abs_rel(on.depth[ceiling], truth[ceiling]) < 0.5 * abs_rel(off.depth[ceiling], truth[ceiling])
    assert np.array_equal(on.depth[floor], off.depth[floor], equal_nan=True)
    assert np.mean(taken[wall]) < 0.08
    # where the lit net sees a surface at under half the plane's depth (a pane no step
    # found, seen through to a room whose ceiling the plane overshoots), no plane
    patch = np.zeros((H, W), bool)
    patch[5:40, 100:220] = True
    patch &= ceiling & taken
    net = truth * np.float32(1.3)
    net[patch] = 0.4 * truth[patch]
    vetoed = fuse_depth(dataclasses.replace(inp, net_depth=net), {"dark_walls": False}).fused
    assert patch.sum() > 1000
    assert not np.any(vetoed.source[patch] == SOURCE["plane"])
    assert np.mean(vetoed.source[ceiling & taken & ~within_px(patch, 3)] == SOURCE["plane"]) > 0.95


def test_no_levels_without_up_or_in_the_light():
    smp = _samples()
    rays = CAM.pixel_rays().astype(np.float32)
    mm = np.full((H, W), 3.0, np.float32)
    assert dark_levels(smp, rays, None, mm, np.zeros((H, W)), 4.0, 0.15, 0.1) == []
    assert dark_levels(smp, rays, UP, mm, np.ones((H, W)), 4.0, 0.15, 0.1) == []
    lit = dark_levels(smp, rays, UP, mm, np.ones((H, W)), 4.0, 0.15, 0.1, lit_ceiling=True)
    assert [round(f.height_m, 1) for f in lit] == [-CEIL_Y]  # the ceiling only


def test_dark_walls_are_the_room_walls():
    """The walls found in the dark are the box room's three walls: each plane within
    2 deg and 5 cm of one of them (x = -2 m, x = 2.5 m, z = 7 m; the plane through the
    mask's points), none elsewhere, and all three found."""
    from mmfusion.fuse.dark_walls import dark_walls

    smp = _samples()
    rays = CAM.pixel_rays().astype(np.float32)
    mm = fuse_depth(FusionInputs(np.full((H, W), np.nan, np.float32), np.zeros((H, W), np.float32),
                                 np.full((H, W, 3), 3, np.uint8), None, "metric", smp, CAM, up=UP)
                    ).fused.depth
    walls = dark_walls(smp, rays, UP, mm, np.zeros((H, W)), 4.0, 0.15, 0.1)
    planes = {"left": (np.array([1.0, 0, 0]), LEFT_X), "right": (np.array([1.0, 0, 0]), RIGHT_X),
              "far": (np.array([0, 0, 1.0]), FAR_Z)}
    seen = set()
    for wall in walls:
        ok = np.isfinite(wall.depth_m)
        pts = (wall.depth_m[ok] / rays[ok][:, 2])[:, None] * rays[ok]
        centre = pts.mean(axis=0)
        normal = np.linalg.svd(pts - centre, full_matrices=False)[2][-1]
        match = [k for k, (n, v) in planes.items()
                 if np.degrees(np.arccos(min(1.0, abs(normal @ n)))) < 2.0 and abs(centre @ n - v) < 0.05]
        assert match, f"a wall that is none of the room's: normal {normal.round(3)}, centre {centre.round(2)}"
        seen.update(match)
    assert seen == set(planes)


def test_dark_walls_take_the_wall_pixels():
    """Lights off: with ``dark_walls`` the walls' AbsRel drops below 0.7 of that
    without it (the spread mmWave map rounds their corners), and the map's too; nothing
    changes lit."""
    rays = CAM.pixel_rays()
    t, which = _trace(rays)
    truth = (t * rays[..., 2]).astype(np.float32)
    wall = which == 2
    smp = _samples()
    for lit in (False, True):
        rgb = np.full((H, W, 3), 3 if not lit else 150, np.uint8)
        inp = FusionInputs(np.full((H, W), np.nan, np.float32), np.zeros((H, W), np.float32), rgb,
                           truth * np.float32(1.3), "metric", smp, CAM, up=UP)
        on = fuse_depth(inp).fused
        off = fuse_depth(inp, {"dark_walls": False}).fused
        if lit:
            assert np.array_equal(on.depth, off.depth, equal_nan=True)
            continue
        assert abs_rel(on.depth[wall], truth[wall]) < 0.7 * abs_rel(off.depth[wall], truth[wall])
        assert abs_rel(on.depth, truth) < abs_rel(off.depth, truth)


def test_dark_floor_takes_the_footprints_of_its_returns_where_the_map_spreads_a_box():
    """A box 0.8 m tall stands on the floor 3 m away (its front face, 0.6 m wide). Every
    beam within 6 px of it returns the box (the nearest strong point of its skirt), and
    the mmWave map, spread over the neighbouring beams, carries the box's depth 12 px
    onto the floor around it. Of the floor 9 to 12 px from the box that the map reads
    too near (beyond the tolerance of 0.15 m and 10 %), beside it (no beam reaches below
    its foot), under 10 % is the floor without ``footprints``, over 90 % with them (the
    floor-seeing returns' footprints, 1.5 x 4 px, reach up to the box), within 2 cm of
    the truth; they take no pixel of the box."""
    import cv2

    rays = CAM.pixel_rays()
    t, which = _trace(rays)
    truth = t * rays[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        at = 3.0 / rays[..., 2]  # along the ray to the face z = 3 m
        x, y = at * rays[..., 0], at * rays[..., 1]
    box = (np.abs(x) <= 0.3) & (y >= FLOOR_Y - 0.8) & (y <= FLOOR_Y) & (at < t)
    truth = np.where(box, 3.0, truth)
    dist = cv2.distanceTransform((~box).astype(np.uint8), cv2.DIST_L2, 5)
    mm = np.where(dist <= 12, 3.0, truth).astype(np.float32)  # the spread map
    smp = _samples(short=0.0)
    i = np.clip(smp.uv[:, 1].astype(int), 0, H - 1)
    j = np.clip(smp.uv[:, 0].astype(int), 0, W - 1)
    rho = np.where(dist[i, j] <= 6, 3.0 / smp.directions[:, 2], smp.range_m)
    smp = align_ranges(rho, smp.directions, np.zeros(3), CAM, np.full(smp.k, 0.6))
    lit = np.zeros((H, W), np.float32)
    floor_px = (which == 0) & ~box
    # the floor around the box that the map reads too near (beside its upper part the
    # floor lies farther than the box's foot)
    halo = floor_px & (dist >= 9) & (dist <= 12) & (np.abs(mm - truth) > np.maximum(0.15, 0.1 * truth))
    halo[np.flatnonzero(box.any(axis=1)).max():] = False  # below it no beam (26 deg down) sees it
    assert halo.sum() > 100, halo.sum()

    def floor_mask(footprints):
        levels = dark_levels(smp, rays, UP, mm, lit, 4.0, 0.15, 0.1, footprints=footprints)
        return levels[0]

    off, on = floor_mask(False), floor_mask(True)
    assert np.mean(off.mask[halo]) < 0.1, np.mean(off.mask[halo])
    assert np.mean(on.mask[halo]) > 0.9, np.mean(on.mask[halo])
    assert np.array_equal(on.mask[box], off.mask[box])  # its foot, at the floor's depth
    got = on.mask & floor_px
    assert np.percentile(np.abs(on.depth_m[got] - truth[got]), 98) < 0.02

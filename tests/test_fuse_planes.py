"""Pane detection (mmfusion.fuse.planes) on synthetic scenes with known truth: sidelobe
returns of one specular point group into one pane with the right normal, an opaque face
that the net missed is not taken for a pane, and edges ignore render noise."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mmfusion.fuse.align import align_ranges
from mmfusion.fuse.fused import SOURCE, fuse_depth
from mmfusion.fuse.masks import noise_sigma
from mmfusion.fuse.planes import image_edges, is_head_on, is_specular, panes_from_seeds, returns_coplanar
from mmfusion.metrics import abs_rel
from tests.test_fusers import CAM, H, W, _inputs, _rgb, _samples, _scene


def test_sidelobe_returns_make_one_pane_with_the_true_normal():
    """Beams all over the image report the range 3.5 m of one specular point on the
    normal (0, 0, 1) (main lobe near it, sidelobes far from it, symmetric): one pane,
    normal within 2 deg of the truth, at 3.5 m."""
    depth, _ = _scene()
    smp, _ = _samples(depth)
    ang = np.degrees(np.arccos(np.clip(smp.directions[:, 2], -1, 1)))
    cross = (np.abs(smp.directions[:, 0]) < 0.03) | (np.abs(smp.directions[:, 1]) < 0.03)
    ghost = (ang < 4.0) | cross
    rho = np.where(ghost, 3.5, smp.range_m)
    smp2 = align_ranges(rho, smp.directions, np.zeros(3), CAM, np.where(ghost, 0.9, 0.5))
    panes = panes_from_seeds(smp2, ghost, np.zeros(3))
    assert len(panes) == 1
    p = panes[0]
    assert np.degrees(np.arccos(p.normal[2])) < 2.0, p.normal
    assert abs(p.offset_m - 3.5) < 0.01
    assert is_specular(p, smp2)


def _specular_ring(max_deg):
    """``(samples, plain samples, ranges, ring)``: the test room's beams, those within
    ``max_deg`` of the normal (0, 0, 1) reporting the range 3.5 m of one specular point
    (confidence 0.9; the rest 0.5), the room's own samples and the ranges used."""
    depth, _ = _scene()
    smp, _ = _samples(depth)
    ring = np.degrees(np.arccos(np.clip(smp.directions[:, 2], -1, 1))) < max_deg
    rho = np.where(ring, 3.5, smp.range_m)
    return align_ranges(rho, smp.directions, np.zeros(3), CAM, np.where(ring, 0.9, 0.5)), smp, rho, ring


def test_pane_normal_from_every_same_range_return_around_it():
    """A specular point on the normal (0, 0, 1) at 3.5 m, seen by the beams within 8 deg
    (symmetric around it); only the returns on one side are seeds (the other side lies
    in a lit reflection, say). The seeds' mean direction is tilted; the confident
    returns at the pane's range within the normal's cone (any lighting) put it back
    within 0.3 deg, and returns at other ranges in the pool do not pull it."""
    smp2, _, _, ring = _specular_ring(8.0)
    seeds = ring & (smp2.directions[:, 0] > 0.02)

    def tilt(pool):
        p = panes_from_seeds(smp2, seeds, np.zeros(3), pool)
        assert len(p) == 1
        return np.degrees(np.arccos(p[0].normal[2]))

    assert tilt(None) > 2.0
    assert tilt(np.ones(smp2.k, bool)) < 0.3


def test_head_on_beam_must_report_the_pane_range():
    """A pane whose normal beam reports rho_perp is head-on; when that one beam reports
    another range (the same-range returns lie on an arc, not around a specular point),
    it is not."""
    good, smp, rho, ring = _specular_ring(4.0)
    pane = panes_from_seeds(good, ring, np.zeros(3))[0]
    assert is_head_on(pane, good)
    k = int(np.argmax(good.directions @ pane.normal))
    rho_bad = rho.copy()
    rho_bad[k] = 3.5 * 1.1  # 35 cm off: beyond max(5 cm, 2 %)
    bad = align_ranges(rho_bad, smp.directions, np.zeros(3), CAM, np.where(ring, 0.9, 0.5))
    assert not is_head_on(pane, bad)
    # a multi-target estimator: the same beam's second return at rho_perp makes it head-on
    two = align_ranges(np.append(rho_bad, 3.5), np.vstack([smp.directions, smp.directions[k]]),
                       np.zeros(3), CAM, np.append(np.where(ring, 0.9, 0.5), 0.9))
    beam = np.append(np.arange(smp.k), k)
    assert is_head_on(pane, dataclasses.replace(two, beam=beam))
    assert not is_head_on(pane, dataclasses.replace(two, beam=np.arange(smp.k + 1)))


def test_opaque_face_missed_by_the_net_is_no_pane():
    """The box face z = 3 m returns diffusely in every beam that covers it; a net that
    misses it (sees the wall at 6 m) makes those returns 'seen through', but the face's
    off-axis beams lie on its plane, so no plane is grown and the box keeps mmWave depth."""
    depth, oid = _scene()
    smp, _ = _samples(depth)
    net = np.where(oid == 2, 6.0, depth)  # the net does not see the box
    rgb = _rgb(np.where(oid == 2, 0, oid))  # nor does the image show it
    det = fuse_depth(_inputs(net, rgb, smp), {"planes": True})
    assert not det.plane.any()
    # the face keeps mmWave's 3 m, not the net's 6 m: checked 20 px (2.5 beam spacings)
    # inside it, beyond the band where the spreading blurs mmWave's own step (the image
    # shows no edge to stop it)
    inner = np.zeros((H, W), bool)
    inner[80:100, 60:100] = True
    assert np.mean(np.abs(det.fused.depth[inner] - 3.0) < 0.15) > 0.9
    assert np.mean(det.fused.source[inner] == SOURCE["plane"]) == 0.0


def test_edges_ignore_noise_and_find_steps():
    """A flat grey image with strong noise (std 20/255) has almost no edges; a step of
    100/255 in it is found along its whole length."""
    rng = np.random.default_rng(0)
    g = np.full((H, W), 0.4, np.float32)
    noisy = np.clip(g + rng.normal(0, 20 / 255, g.shape), 0, 1).astype(np.float32)
    assert abs(noise_sigma(noisy) - 20 / 255) < 3 / 255
    lit = np.ones((H, W), np.float32)
    assert image_edges(noisy, lit).mean() < 0.005
    step = noisy.copy()
    step[:, W // 2:] += 100 / 255
    e = image_edges(np.clip(step, 0, 1), lit)
    col = e[10:-10, W // 2 - 3:W // 2 + 3].any(axis=1)
    assert col.mean() > 0.95


def test_only_upright_panes_when_gravity_is_known():
    """A pane's normal must be within PANE_TILT_DEG of horizontal once world up is known:
    the normal (0, 0, 1) is upright for a level camera (up = -y) and 45 deg off for a
    camera pitched 45 deg down (up = (0, -1, -1)/sqrt 2); unknown up accepts it."""
    from mmfusion.fuse.planes import PANE_TILT_DEG, Pane, is_upright
    from mmfusion.world.scene import Device

    pane = Pane(np.array([0.0, 0.0, 1.0]), 3.5, np.arange(5), 0.9, 3.5)
    assert is_upright(pane, None)
    level = Device().up_camera
    np.testing.assert_allclose(level, [0.0, -1.0, 0.0], atol=1e-12)
    assert is_upright(pane, level)
    down45 = Device(pitch_deg=-45.0).up_camera
    np.testing.assert_allclose(down45, [0.0, -np.sqrt(0.5), -np.sqrt(0.5)], atol=1e-12)
    assert not is_upright(pane, down45)
    just = Device(pitch_deg=-(PANE_TILT_DEG - 1.0)).up_camera
    assert is_upright(pane, just) and not is_upright(pane, Device(pitch_deg=-(PANE_TILT_DEG + 1.0)).up_camera)


def test_sidelobe_beams_inside_a_pane_join_it():
    """A pane z = 3.5 m in front of the wall z = 6 m fills the view. Beams
    near its normal see it head-on; the other beams on it report its range 3.5 m through
    their sidelobes (a strong specular point), which puts their points *nearer* than the
    plane (3.5 cos(theta)); the beams off the pane see the wall. The grown pane covers the
    sidelobe beams' footprints too (they see the pane's specular point, not a nearer
    object)."""
    depth, oid = _scene()
    depth[:], oid[:] = 6.0, 0  # only the wall behind the pane
    pane = np.zeros((H, W), bool)
    pane[5:-5, 5:-5] = True  # the pane fills the view, centred on its normal (as in
    # conference-room-outside): sidelobe points up to 40 % nearer than the plane
    smp, _ = _samples(depth)
    on_pane = pane[smp.uv[:, 1].astype(int), smp.uv[:, 0].astype(int)]
    ang = np.degrees(np.arccos(np.clip(smp.directions[:, 2], -1, 1)))
    head_on = on_pane & (ang < 4.0)
    cross = on_pane & ~head_on  # every other beam on the pane: a sidelobe detection
    assert head_on.sum() >= 3 and cross.sum() >= 3
    ghost = head_on | cross
    rho = np.where(ghost, 3.5, smp.range_m)
    smp2 = align_ranges(rho, smp.directions, np.zeros(3), CAM, np.where(ghost, 0.95, 0.6))
    net = depth.copy()  # the net sees the wall through the pane
    det = fuse_depth(_inputs(net, _rgb(oid), smp2), {"planes": True})
    cross_px = np.zeros((H, W), bool)
    for u, v in smp2.uv[cross]:
        cross_px[int(v), int(u)] = True
    assert np.mean(det.plane[cross_px]) > 0.9
    truth = np.where(pane, 3.5, depth)
    assert np.mean(np.abs(det.fused.depth[cross_px] - truth[cross_px]) < 0.05) > 0.9


def test_pane_pieces_inside_its_hull_join_it():
    """A pane z = 3.5 m fills the left part of the view, in front of a wall at 6 m. A
    chair back (a square frame at 1.5 m) stands in front of it; through the frame's
    opening both sensors see the wall, so that opening is the same pane, cut off from
    the rest in the image. It joins the pane with ``fill_holes`` and not without; a strip
    beyond a full-height post at the right edge is outside the pane's hull and never
    joins."""
    from mmfusion.fuse.planes import Pane, grow_pane

    net = np.full((H, W), 6.0, np.float32)
    net[40:140, 100:180] = 1.5          # the chair back's frame ...
    net[60:120, 120:160] = 6.0          # ... and its opening
    net[:, 250:262] = 1.5               # a post; right of it, a strip outside the pane
    smp, _ = _samples(net.astype(np.float64))
    seeds = np.flatnonzero((smp.uv[:, 0] < 90) & (smp.uv[:, 1] > 20) & (smp.uv[:, 1] < 160))
    pane = Pane(np.array([0.0, 0.0, 1.0]), 3.5, seeds, 0.9, 3.5)
    mm = np.full((H, W), np.nan, np.float32)  # no return beyond the pane
    rays = CAM.pixel_rays().astype(np.float32)
    edges = np.zeros((H, W), bool)
    opening = np.zeros((H, W), bool)
    opening[62:118, 122:158] = True
    strip = np.zeros((H, W), bool)
    strip[:, 264:] = True
    plain, _ = grow_pane(pane, smp, rays, net, mm, edges, 0.05, fill_holes=False)
    filled, dp = grow_pane(pane, smp, rays, net, mm, edges, 0.05, fill_holes=True)
    assert plain[10:170, 10:90].all() and not plain[opening].any()
    assert filled[opening].all()
    assert not filled[strip].any() and not filled[net < 2.0].any()
    np.testing.assert_allclose(dp[filled], 3.5, atol=1e-4)


def test_mmwave_spread_of_a_chair_does_not_cut_the_pane():
    """A chair back (net: exact, 1.5 m) stands in front of a pane z = 3.5 m; mmWave's
    spread map draws the chair 8 px too wide on every side (its beams' footprints). The
    pane then stops 8 px short of the chair unless mmWave's test allows a footprint of
    spread (``mm_spread_px`` = 8) or the image is lit (the net alone decides); never
    does the pane cover the chair itself."""
    from mmfusion.fuse.planes import Pane, grow_pane

    net = np.full((H, W), 6.0, np.float32)
    chair = np.zeros((H, W), bool)
    chair[60:150, 120:180] = True
    net[chair] = 1.5
    mm = np.full((H, W), 6.0, np.float32)
    mm[52:158, 112:188] = 1.5  # the chair, 8 px fatter
    band = np.zeros((H, W), bool)
    band[54:156, 114:186] = True
    band &= ~chair
    smp, _ = _samples(net.astype(np.float64))
    seeds = np.flatnonzero(smp.uv[:, 0] < 90)
    pane = Pane(np.array([0.0, 0.0, 1.0]), 3.5, seeds, 0.9, 3.5)
    rays = CAM.pixel_rays().astype(np.float32)
    edges = np.zeros((H, W), bool)
    args = (pane, smp, rays, net, mm, edges, 0.05)
    short, _ = grow_pane(*args)
    spread, _ = grow_pane(*args, mm_spread_px=8.0)
    lit, _ = grow_pane(*args, lit=np.ones((H, W), np.float32))
    dark, _ = grow_pane(*args, lit=np.zeros((H, W), np.float32))
    assert not short[band].any() and not dark[band].any()
    assert spread[band].all() and lit[band].all()
    for m in (short, spread, lit, dark):
        assert not m[chair].any() and m[:, :100].all()


def test_edge_lines_drawn_on_a_pane_join_it():
    """A reflection on a pane (z = 3.5 m, wall at 6 m behind) draws a 3 px edge line
    inside it and a short one that ends at its border: the pane covers both lines; the
    edge pixels of a chair back in front of it (net 1.5 m) stay out."""
    from mmfusion.fuse.planes import Pane, grow_pane

    net = np.full((H, W), 6.0, np.float32)
    net[60:150, 200:260] = 1.5  # a chair back
    edges = np.zeros((H, W), bool)
    edges[89:92, 20:150] = True     # a line inside the pane
    edges[120:123, 150:200] = True  # a line running into the chair
    edges[58:62, 198:262] = True    # the chair's top edge
    smp, _ = _samples(net.astype(np.float64))
    seeds = np.flatnonzero(smp.uv[:, 0] < 100)
    pane = Pane(np.array([0.0, 0.0, 1.0]), 3.5, seeds, 0.9, 3.5)
    mm = np.full((H, W), np.nan, np.float32)
    rays = CAM.pixel_rays().astype(np.float32)
    mask, _ = grow_pane(pane, smp, rays, net, mm, edges, 0.05)
    assert mask[89:92, 20:150].all()
    assert mask[120:123, 150:198].all()
    assert not mask[net < 2.0].any()


def test_a_reflection_the_net_sees_on_the_pane_joins_it():
    """A pane z = 3.5 m over the whole view, a wall at 6 m behind it; a lit reflection
    in the glass, where the net sees a surface at the pane's own depth (3.55 m, within
    5 %), inside the pane: it joins the pane when the image is lit, not in the dark; a
    box at 3.4 m outside the pane's region (beyond its hull, past an image edge) does
    not join, although it too is within 5 % of the plane."""
    from mmfusion.fuse.planes import Pane, grow_pane

    net = np.full((H, W), 6.0, np.float32)
    net[40:80, 60:200] = 3.55   # the reflection, inside the pane
    net[:, 260:] = 1.0          # a wall piece in front, the pane ends at u = 260
    net[60:120, 280:310] = 3.4  # a box in front of that wall piece, near the plane
    edges = np.zeros((H, W), bool)
    edges[:, 258:262] = True
    smp, _ = _samples(net.astype(np.float64))
    seeds = np.flatnonzero(smp.uv[:, 0] < 40)
    pane = Pane(np.array([0.0, 0.0, 1.0]), 3.5, seeds, 0.9, 3.5)
    mm = np.full((H, W), np.nan, np.float32)
    rays = CAM.pixel_rays().astype(np.float32)
    lit, _ = grow_pane(pane, smp, rays, net, mm, edges, 0.05, lit=np.ones((H, W), np.float32))
    dark, _ = grow_pane(pane, smp, rays, net, mm, edges, 0.05, lit=np.zeros((H, W), np.float32))
    assert lit[40:80, 60:200].all()
    assert not dark[40:80, 60:200].any()
    assert not lit[60:120, 280:310].any() and not lit[:, 262:].any()
    assert lit[:, :60].all()


def test_returns_on_one_plane_are_coplanar_and_a_specular_ring_is_not():
    """:func:`returns_coplanar`: returns from a diffuse wall z = 4 m (1 cm range noise) lie
    on one plane; returns of one specular point at 3.5 m seen by every beam (one range,
    so on a sphere) do not; fewer than 4 returns cannot tell (True)."""
    rng = np.random.default_rng(2)
    vv, uu = np.mgrid[4:H:8, 4:W:8]
    uv = np.stack([uu.ravel(), vv.ravel()], 1).astype(float)
    dirs = CAM.rays(uv)
    wall = align_ranges(4.0 / dirs[:, 2] + 0.01 * rng.standard_normal(len(uv)), dirs, np.zeros(3), CAM,
                        np.full(len(uv), 0.9))
    ring = align_ranges(np.full(len(uv), 3.5), dirs, np.zeros(3), CAM, np.full(len(uv), 0.9))
    pane = panes_from_seeds(ring, dirs[:, 2] > np.cos(np.deg2rad(4.0)), np.zeros(3))[0]
    everywhere = np.ones((H, W), bool)
    assert returns_coplanar(pane, wall, everywhere)
    assert not returns_coplanar(pane, ring, everywhere)
    corner = np.zeros((H, W), bool)
    corner[:8, :12] = True  # holds 2 returns
    assert returns_coplanar(pane, ring, corner)


def test_dark_pane_that_reflects_more_than_it_transmits():
    """Lights off, a glass wall z = 2.7 m across the view that returns every beam from its
    specular point (range 2.7 m through main lobe and sidelobes) and lets nothing back
    through: mmWave never sees beyond the plane, but its returns lie on no one plane (a
    diffuse wall's would), so it is a pane and covers the glass; without the coplanarity
    rule (``dark_coplanar`` off) it is dropped and the glass takes the spread ring, read
    too near."""
    z = 2.7
    depth, oid = _scene()
    glass = depth > z
    truth = np.where(glass, z, depth)
    smp, _ = _samples(depth)
    on_glass = glass[smp.uv[:, 1].astype(int), smp.uv[:, 0].astype(int)]
    head_on = on_glass & (smp.directions[:, 2] > np.cos(np.deg2rad(4.0)))
    assert head_on.sum() >= 3
    smp2 = align_ranges(np.where(on_glass, z, smp.range_m), smp.directions, np.zeros(3), CAM,
                        np.where(head_on, 0.95, 0.6))
    net = np.random.default_rng(5).uniform(1, 10, (H, W))
    inp = _inputs(net, _rgb(oid, lit=False), smp2)
    det = fuse_depth(inp)
    # the pane grows where mmWave does not see nearer than it; the ring's depths
    # rho cos(theta) fall short of the plane by over 10 % beyond about 26 deg
    assert np.mean(det.plane[glass]) > 0.7
    assert np.mean(np.abs(det.fused.depth[glass] - z) < 0.05) > 0.7
    off = fuse_depth(inp, {"dark_coplanar": False})
    assert np.mean(off.plane[glass]) < 0.1
    assert np.mean(np.abs(off.fused.depth[glass] - z) < 0.05) < 0.5
    assert abs_rel(det.fused.depth, truth) < 0.5 * abs_rel(off.fused.depth, truth)


def test_sidelobe_footprint_is_centred_on_the_pixel_holding_the_sample():
    """A beam at uv (10.9, 5.9) (pixel centres at +0.5) lies in pixel (row 5, col 10): its
    footprint disc must cover that pixel and be symmetric about it."""
    from mmfusion.fuse.planes import Pane, _sidelobe_footprints

    uv = np.array([[10.9, 5.9]])
    d = CAM.rays(uv)
    smp = align_ranges(np.array([3.0]), d, np.zeros(3), CAM, np.array([0.9]))
    smp = dataclasses.replace(smp, footprint_px=np.array([1.0]))
    pane = Pane(np.array([0.0, 0.0, 1.0]), 3.0, np.array([0]), 0.9, 3.0)
    fp = _sidelobe_footprints(pane, smp, (H, W))
    rows, cols = np.nonzero(fp)
    assert fp[5, 10]
    assert rows.mean() == 5.0 and cols.mean() == 10.0


def test_hull_from_row_ends_is_the_hull_of_every_pixel():
    """The convex hull drawn from each row's first and last pixel is pixel for pixel the
    one OpenCV draws from all the mask's pixels (random blobs, a single pixel, a line)."""
    import cv2

    from mmfusion.fuse.planes import _hull

    rng = np.random.default_rng(5)
    masks = [rng.uniform(size=(60, 90)) > 0.97, np.zeros((60, 90), bool), np.zeros((60, 90), bool)]
    masks[1][20, 30] = True
    masks[2][10:50, 40] = True
    for _ in range(5):
        m = np.zeros((60, 90), np.uint8)
        for _ in range(3):
            centre = (int(rng.integers(0, 90)), int(rng.integers(0, 60)))
            cv2.circle(m, centre, int(rng.integers(2, 15)), 1, -1)
        masks.append(m > 0)
    for m in masks:
        ref = np.zeros(m.shape, np.uint8)
        cv2.fillConvexPoly(ref, cv2.convexHull(cv2.findNonZero(m.astype(np.uint8))), 1)
        assert np.array_equal(_hull(m), ref)


def test_a_lamp_seen_alone_through_a_dark_pane_is_the_pane():
    """Lights off, the dark glass wall z = 2.7 m of the test above, with a lamp beyond it
    lit in the image (16x28 px; its lit region, grown by the luma box, about 2.4 % of the
    frame) where the net, with no context around it, reads 2.0 m. Counted as lit, the
    net alone decides there and the lamp is a hole in the pane (0.2 m off the glass);
    with ``lit_context`` = 5 % the island counts as dark, the net only vetoes what is
    clearly nearer, and most of it is the pane, within 5 cm of the glass."""
    z = 2.7
    depth, oid = _scene()
    glass = depth > z
    smp, _ = _samples(depth)
    on_glass = glass[smp.uv[:, 1].astype(int), smp.uv[:, 0].astype(int)]
    head_on = on_glass & (smp.directions[:, 2] > np.cos(np.deg2rad(4.0)))
    smp2 = align_ranges(np.where(on_glass, z, smp.range_m), smp.directions, np.zeros(3), CAM,
                        np.where(head_on, 0.95, 0.6))
    rgb = _rgb(oid, lit=False)
    lamp = np.zeros((H, W), bool)
    lamp[20:36, 150:178] = True
    rgb[lamp] = 230
    net = depth.copy()
    net[lamp] = 2.0
    inp = _inputs(net, rgb, smp2)
    without = fuse_depth(inp, {"lit_context": 0.0})
    with_ctx = fuse_depth(inp, {"lit_context": 0.05})
    assert with_ctx.lit[lamp].min() >= 0.5  # the lamp is lit
    assert not without.plane[lamp].any()
    assert np.median(np.abs(without.fused.depth[lamp] - z)) > 0.15
    assert np.mean(with_ctx.plane[lamp]) > 0.6
    assert np.median(np.abs(with_ctx.fused.depth[lamp] - z)) < 0.05


def test_lit_islands_below_the_context_share_count_as_dark():
    """A 10x10 lit square (1 % of a 100x100 frame) and a 40x40 one: with a share of 5 %
    the small one is zeroed and the large one kept as it was; with 0.5 % both stay; a
    frame with no dark pixel comes back as it was."""
    from mmfusion.fuse.masks import lit_with_context

    lit = np.zeros((100, 100), np.float32)
    lit[5:15, 5:15] = 0.8
    lit[50:90, 50:90] = 1.0
    out = lit_with_context(lit, 0.05)
    assert not out[5:15, 5:15].any()
    np.testing.assert_array_equal(out[50:90, 50:90], 1.0)
    np.testing.assert_array_equal(lit_with_context(lit, 0.005), lit)
    full = np.full((100, 100), 0.9, np.float32)  # no dark pixel: one region, kept
    np.testing.assert_array_equal(lit_with_context(full, 0.05), full)


@pytest.mark.parametrize("radius", [3.0, 8.4, 17.0, 30.0])
def test_within_px_is_the_disk_dilation_within_two_percent(radius):
    """Against scipy's exact Euclidean distance transform: every pixel nearer than
    0.98 r to a mask pixel is in, every pixel farther than 1.02 r is out (the chamfer
    distance's bound)."""
    from scipy.ndimage import distance_transform_edt

    from mmfusion.fuse.planes import within_px

    rng = np.random.default_rng(int(radius * 10))
    mask = rng.uniform(size=(150, 260)) < 0.003
    mask[75, 130] = True
    exact = distance_transform_edt(~mask)
    r = round(radius)
    got = within_px(mask, radius)
    assert np.all(got[exact <= 0.98 * r])
    assert not np.any(got[exact > 1.02 * r])


def test_pane_normal_from_the_strongest_return_at_the_edge_of_the_view():
    """A pane whose normal points at the image's top-right corner: the beams within 25 deg
    of it report its range (the specular point through their sidelobes), but the view
    cuts that cone to one side, so their mean direction tilts toward the image's centre
    (over 5 deg off). With the returns' powers (a main lobe of 3 deg falling to a
    sidelobe floor of -20 dB) the normal is the strongest return's, within 1.5 deg of
    the truth, and the beam aimed along it reports the pane's range (head-on). I checked
    that this fails without the powers' rule (10.4 deg)."""
    depth, _ = _scene()
    smp, _ = _samples(depth)
    n_true = CAM.pixel_rays()[20, 300]
    ang = np.degrees(np.arccos(np.clip(smp.directions @ n_true, -1, 1)))
    ring = ang < 25.0
    rho = np.where(ring, 3.5, smp.range_m)
    power = np.where(ring, 1e-9 * (np.exp(-(ang / 3.0) ** 2) + 0.01), 1e-12)
    conf = np.where(ring, 0.9, 0.5)
    plain = align_ranges(rho, smp.directions, np.zeros(3), CAM, conf)
    powered = align_ranges(rho, smp.directions, np.zeros(3), CAM, conf, power)

    def tilt(s, group, truth):
        n = panes_from_seeds(s, group, np.zeros(3), group)[0].normal
        return np.degrees(np.arccos(np.clip(n @ truth, -1, 1)))

    assert tilt(plain, ring, n_true) > 5.0, tilt(plain, ring, n_true)
    assert tilt(powered, ring, n_true) < 1.5, tilt(powered, ring, n_true)
    pane = panes_from_seeds(powered, ring, np.zeros(3), ring)[0]
    assert is_head_on(pane, powered) and abs(pane.offset_m - 3.5) < 0.01
    # a full ring around the image's centre, between four beams of equal power: within
    # 0.3 deg of the truth, finer than the strongest beam's direction (over 1 deg off)
    axis = np.array([0.0, 0.0, 1.0])
    ang = np.degrees(np.arccos(np.clip(smp.directions @ axis, -1, 1)))
    ring = ang < 12.0
    power = np.where(ring, 1e-9 * (np.exp(-(ang / 3.0) ** 2) + 0.01), 1e-12)
    full = align_ranges(np.where(ring, 3.5, smp.range_m), smp.directions, np.zeros(3), CAM,
                        np.where(ring, 0.9, 0.5), power)
    assert np.degrees(np.arccos(smp.directions[np.argmax(np.where(ring, power, 0))] @ axis)) > 1.0
    assert tilt(full, ring, axis) < 0.3, tilt(full, ring, axis)


def _leaking_box(max_deg=25.0):
    """The test room whose box face (3 m, seen by the net and the image) is a specular
    pillar: its specular point lies at the face's centre pixel, and every beam within
    ``max_deg`` of it reports that point's range, strongest in the main lobe (3 deg)
    over a sidelobe floor of -20 dB, as a metal pillar leaks into the beams beside it.
    ``(depth, oid, samples)``."""
    depth, oid = _scene()
    smp, _ = _samples(depth)
    n = CAM.pixel_rays()[90, 80]  # the face's centre (rows 60:120, columns 40:120)
    rho = 3.0 / n[2]
    ang = np.degrees(np.arccos(np.clip(smp.directions @ n, -1, 1)))
    ring = ang < max_deg
    power = np.where(ring, 1e-9 * (np.exp(-(ang / 3.0) ** 2) + 0.01), 1e-12)
    rng = np.where(ring, rho, smp.range_m)
    return depth, oid, align_ranges(rng, smp.directions, np.zeros(3), CAM, np.where(ring, 0.9, 0.5), power)


def test_a_specular_point_on_a_surface_the_camera_sees_is_no_pane():
    """A specular box face leaks its range into the beams beside it, where the net sees
    the wall at 6 m: those returns pass for a pane seen through, and without
    ``opaque_peak`` a pane at 3 m takes over 10000 of the wall's pixels (AbsRel 0.29 on
    the wall). With it (the lit net sees the face at the strongest return's depth) no
    wall pixel is a plane and the wall's AbsRel falls by over a third (0.17: the leaked
    returns still mark a third of it seen through, and mmWave's map fills it). The same
    returns with a net that sees the wall through the face's place (a pane, not a
    pillar) keep the pane."""
    depth, oid, smp = _leaking_box()
    inp = _inputs(depth.astype(np.float32), _rgb(oid), smp)
    wall = oid == 0
    off = fuse_depth(inp, {"opaque_peak": False})
    assert np.sum(off.plane & wall) > 10000, np.sum(off.plane & wall)
    on = fuse_depth(inp)
    assert not (on.plane & wall).any()
    err_on, err_off = (abs_rel(d.fused.depth[wall], depth[wall]) for d in (on, off))
    assert err_on < 2 / 3 * err_off, (err_on, err_off)
    through = np.where(oid == 2, 6.0, depth).astype(np.float32)  # no face: glass there
    pane = fuse_depth(_inputs(through, _rgb(np.where(oid == 2, 0, oid)), smp))
    assert np.sum(pane.plane & (oid == 2)) > 0.5 * np.sum(oid == 2)

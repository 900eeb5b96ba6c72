"""The floor plane (mmfusion.fuse.floor) on a synthetic room with known truth: the floor
1.2 m below the camera, a back wall at 6 m, a box face at 3 m; half of the floor's
mmWave returns read the nearer floor in their beam's skirt (too near, as a grazing
floor's beams do)."""

from __future__ import annotations

import dataclasses

import numpy as np

from mmfusion.fuse.align import align_ranges
from mmfusion.fuse.floor import Floor, floor_plane
from mmfusion.fuse.fused import SOURCE, fuse_depth
from tests.test_fusers import CAM, H, W, _drift, _inputs, _rgb, _samples, _scene

UP = np.array([0.0, -1.0, 0.0])  # camera frame: y points down
FLOOR_Y = 1.2


def _room_with_table():
    """The test room plus a table top 0.5 m below the camera over a patch of the image
    (a horizontal surface that is not the floor)."""
    depth, oid = _scene()
    rays = CAM.pixel_rays()
    top = np.zeros((H, W), bool)
    top[100:125, 30:130] = True
    z_top = 0.5 / np.where(rays[..., 1] > 1e-3, rays[..., 1], np.nan) * rays[..., 2]
    top &= np.isfinite(z_top) & (z_top < depth)
    depth[top], oid[top] = z_top[top], 3
    return depth, oid


def _contaminated(depth, oid, share=0.5, seed=1, below_px=12, all_near_from_u=None):
    """Samples of the depth map where ``share`` of the floor's beams read the range of the
    floor ``below_px`` lower in the image (the nearer floor in the beam's lower skirt);
    with ``all_near_from_u``, every floor beam right of that image column does."""
    smp, dirs = _samples(depth, noise=0.005)
    rng = np.random.default_rng(seed)
    j = smp.uv[:, 0].astype(int)
    i = smp.uv[:, 1].astype(int)
    on_floor = oid[i, j] == 1
    near = on_floor & (rng.random(smp.k) < share)
    if all_near_from_u is not None:
        near |= on_floor & (j >= all_near_from_u)
    i2 = np.clip(i + below_px, 0, H - 1)
    rho_near = depth[i2, j] / CAM.pixel_rays()[i2, j, 2]
    rho = np.where(near, np.minimum(rho_near, smp.range_m), smp.range_m)
    return align_ranges(rho, smp.directions, np.zeros(3), CAM, np.full(smp.k, 0.9)), on_floor


def _floor_pixels(oid):
    return oid == 1


def test_floor_height_from_the_upper_quantile_of_the_returns():
    """Half the floor's returns read too near; the floor's height is still 1.2 m within
    2 cm, its depth within 1 % of the truth on the floor, and the table top (a higher
    horizontal surface) is not taken for it."""
    depth, oid = _room_with_table()
    smp, _ = _contaminated(depth, oid)
    lit = np.ones((H, W), np.float32)
    fl = floor_plane(depth.astype(np.float32), CAM.pixel_rays().astype(np.float32), UP, lit, smp, 4.0)
    assert fl is not None
    assert abs(fl.height_m - FLOOR_Y) < 0.02, fl.height_m
    floor = _floor_pixels(oid)
    assert np.mean(fl.mask[floor]) > 0.8
    assert not fl.mask[oid == 3].any()  # the table top
    rel = np.abs(fl.depth_m[fl.mask] - depth[fl.mask]) / depth[fl.mask]
    assert np.percentile(rel, 95) < 0.01


def test_floor_grows_up_to_image_edges_past_beams_that_read_too_near():
    """Every floor beam in the right half of the image reads too near, so no return there
    sees the floor: the support of the returns alone keeps little of that half; grown up to
    the image's edges the floor covers it, and stops at the box and the table top, which
    stand in front of the plane (none of their pixels is taken, but for their outline's
    corners, under 5 % of it, where the edge line's band bends: step 9's fringe). The height is found
    within 2 cm; on the floor the mask's depth is within 2 % of the truth, and the few
    pixels it takes off the floor (at the wall's foot, under 1 % of the rest) within the
    growth's 5 % tolerance plus that."""
    from mmfusion.fuse.planes import image_edges
    from mmfusion.fuse.spread import gray01

    depth, oid = _room_with_table()
    smp, _ = _contaminated(depth, oid, share=0.2, all_near_from_u=W // 2)
    lit = np.ones((H, W), np.float32)
    rays = CAM.pixel_rays().astype(np.float32)
    right = _floor_pixels(oid) & (np.arange(W) >= W // 2)[None, :]
    seeded = floor_plane(depth.astype(np.float32), rays, UP, lit, smp, 4.0)
    edges = image_edges(gray01(_rgb(oid)), lit)
    grown = floor_plane(depth.astype(np.float32), rays, UP, lit, smp, 4.0, edges, 0.05)
    assert seeded is not None and grown is not None
    assert np.mean(seeded.mask[right]) < 0.5, np.mean(seeded.mask[right])
    assert np.mean(grown.mask[right]) > 0.9, np.mean(grown.mask[right])
    import cv2

    things = oid >= 2  # the box face and the table top
    inside = cv2.erode(things.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    assert not grown.mask[inside].any()
    assert np.mean(grown.mask[things & ~inside]) < 0.05, np.mean(grown.mask[things & ~inside])
    assert abs(grown.height_m - FLOOR_Y) < 0.02, grown.height_m
    rel = np.abs(grown.depth_m - depth) / depth
    floor = _floor_pixels(oid)
    # on the floor: the height's error; off it (the wall's foot) within the tolerance
    assert np.percentile(rel[grown.mask & floor], 99) < 0.02
    assert np.mean(grown.mask[~floor]) < 0.01
    assert np.all(rel[grown.mask & ~floor & ~things] < 0.05 + 0.02)


def test_no_floor_without_up_or_in_the_dark():
    depth, oid = _scene()
    smp, _ = _contaminated(depth, oid)
    rays = CAM.pixel_rays().astype(np.float32)
    assert floor_plane(depth.astype(np.float32), rays, None, np.ones((H, W)), smp, 4.0) is None
    assert floor_plane(depth.astype(np.float32), rays, UP, np.zeros((H, W)), smp, 4.0) is None


def test_fused_floor_fixes_the_near_floor_returns():
    """A net with a drifting scale and mmWave floor returns half too near: with the floor
    plane the fused floor's AbsRel is under 2 % and it is marked ``plane``; without it
    (``floor_plane`` off) the same inputs give more, over 3.5 % when the returns that
    match a nearer surface in their main lobe count in the local scale too
    (``lobe_beams`` off: the local scale follows the near returns)."""
    depth, oid = _scene()
    smp, _ = _contaminated(depth, oid)
    net = 0.8 * depth * _drift() + 0.3
    inp = _inputs(net, _rgb(oid), smp)
    inp = dataclasses.replace(inp, up=UP)
    floor = _floor_pixels(oid)
    det = fuse_depth(inp)
    off = fuse_depth(inp, {"floor_plane": False, "lit_ceiling": False})
    bare = fuse_depth(inp, {"floor_plane": False, "lit_ceiling": False, "lobe_beams": 0.0})

    def err_of(d):
        return np.mean(np.abs(d.fused.depth[floor] - depth[floor]) / depth[floor])

    err = err_of(det)
    assert err < 0.02, err
    assert err_of(off) > err
    assert err_of(bare) > 0.035, err_of(bare)
    assert np.mean(det.fused.source[floor] == SOURCE["plane"]) > 0.8
    # no up: no floor (nor ceiling), the same map as with the options off
    no_up = fuse_depth(dataclasses.replace(inp, up=None))
    np.testing.assert_array_equal(no_up.fused.depth, off.fused.depth)


def test_floor_under_a_rolled_and_pitched_head():
    """The head rolled 12 deg and pitched 8 deg down: up in the camera frame is no longer
    -y. A floor 1.6 m below the camera (along up) and a wall 7 m ahead; the height is
    found along up within 2 cm and the floor's depth within 1 %."""
    r, p = np.deg2rad(12.0), np.deg2rad(8.0)
    roll = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    pitch = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    up = roll @ pitch @ UP
    rays = CAM.pixel_rays()
    down = -(rays @ up)
    with np.errstate(divide="ignore", invalid="ignore"):
        z_floor = np.where(down > 1e-3, 1.6 / down * rays[..., 2], np.inf)
    depth = np.minimum(z_floor, 7.0)
    oid = np.where(z_floor < 7.0, 1, 0)
    smp, _ = _contaminated(depth, oid)
    fl = floor_plane(depth.astype(np.float32), rays.astype(np.float32), up, np.ones((H, W)), smp, 4.0)
    assert fl is not None
    assert abs(fl.height_m - 1.6) < 0.02, fl.height_m
    assert np.mean(fl.mask[oid == 1]) > 0.8
    rel = np.abs(fl.depth_m[fl.mask] - depth[fl.mask]) / depth[fl.mask]
    assert np.percentile(rel, 95) < 0.01


def _heights(rng, floor_m, n_floor, n_short, short_lo_m):
    """Return heights [m] below the camera: ``n_floor`` on the floor (1 cm noise) and
    ``n_short`` reading short, spread uniformly from ``short_lo_m`` down to 5 cm above
    the floor (legs in the floor's beams)."""
    return np.concatenate([floor_m + 0.01 * rng.standard_normal(n_floor),
                           rng.uniform(short_lo_m, floor_m - 0.05, n_short)])


def test_floor_height_when_most_of_the_floor_region_reads_short():
    """With 85 % of the floor region's returns short (chair and table legs under and
    between a table, as in `conference-room`), its 75 % quantile lies over 5 cm above the
    floor; the farthest layer of the returns, beyond it by more than a floor-seeing
    tolerance, is taken: within 2 cm of 1.5 m."""
    from mmfusion.fuse.floor import HEIGHT_QUANTILE, floor_height

    rng = np.random.default_rng(3)
    y = _heights(rng, 1.5, 45, 255, 1.0)
    assert 1.5 - np.percentile(y, HEIGHT_QUANTILE) > 0.05  # the quantile alone is off
    assert abs(floor_height(y, y) - 1.5) < 0.02


def test_floor_height_keeps_the_quantile_on_a_clean_floor_and_past_another_level():
    """With a quarter of the returns short the quantile is the floor (within 1.5 cm) and
    is kept as it is; a layer of returns 0.4 m farther (a lower floor seen through a
    glass balustrade, beyond 10 %) does not replace it."""
    from mmfusion.fuse.floor import HEIGHT_QUANTILE, floor_height

    rng = np.random.default_rng(4)
    y = _heights(rng, 1.5, 150, 50, 1.0)
    q = float(np.percentile(y, HEIGHT_QUANTILE))
    assert abs(q - 1.5) < 0.015
    assert floor_height(y, y) == q
    lower = 1.9 + 0.01 * rng.standard_normal(200)
    assert floor_height(y, np.concatenate([y, lower])) == q


def _halo_net(depth, oid, px=12, factor=0.85):
    """The net's depth with the floor within ``px`` of the box and the table read
    ``factor`` of its depth (a low-resolution net blurs the furniture into the floor
    around it: nearer than the plane by more than step 6's 5 %), that band, and the
    band's pixels 4 px or more from any other surface (the image's edges and the colour
    blur of 2 px lie within that)."""
    import cv2

    things = ((oid >= 2) * 255).astype(np.uint8)
    near = cv2.dilate(things, np.ones((2 * px + 1, 2 * px + 1), np.uint8)) > 0
    halo = near & _floor_pixels(oid)
    inner = halo & (cv2.distanceTransform(halo.astype(np.uint8), cv2.DIST_L2, 5) >= 4)
    return np.where(halo, factor * depth, depth).astype(np.float32), halo, inner


def _plain_and_coloured(net, smp, rgb):
    """The lit floor grown up to the image's edges (step 6), and with the floor's colours
    too (step 7, ``colour_rel`` 0.2), from the net depth, the returns and the image."""
    from mmfusion.fuse.planes import image_edges
    from mmfusion.fuse.spread import gray01

    lit = np.ones((H, W), np.float32)
    rays = CAM.pixel_rays().astype(np.float32)
    edges = image_edges(gray01(rgb), lit)
    return (floor_plane(net, rays, UP, lit, smp, 4.0, edges, 0.05),
            floor_plane(net, rays, UP, lit, smp, 4.0, edges, 0.05, rgb, 0.2))


def test_floor_grows_over_the_nets_halo_by_the_floors_colour():
    """Around the box and the table the net reads the floor 15 % near: step 6 alone keeps
    under a third of that band; grown on over the floor's colour (``colour_rel`` 0.2) it
    covers over 90 % of the band away from other surfaces at the plane's depth (within
    2 % of the truth), marked ``by_colour``, and takes no pixel of the box or the table
    (other colours, and far nearer than the plane)."""
    depth, oid = _room_with_table()
    smp, _ = _contaminated(depth, oid, share=0.2)
    net, halo, inner = _halo_net(depth, oid)
    plain, col = _plain_and_coloured(net, smp, _rgb(oid))
    assert plain is not None and col is not None and plain.by_colour is None
    assert np.mean(plain.mask[halo]) < 1 / 3, np.mean(plain.mask[halo])
    assert np.mean(col.mask[inner]) > 0.9, np.mean(col.mask[inner])
    # the colour's pixels, apart from each floor's fringe on the edge lines (step 9)
    assert np.all(col.by_colour == (col.mask & ~col.fringe & ~(plain.mask & ~plain.fringe)))
    assert not col.mask[oid >= 2].any()
    rel = np.abs(col.depth_m[halo & col.mask] - depth[halo & col.mask]) / depth[halo & col.mask]
    assert np.percentile(rel, 99) < 0.02
    # a net 30 % near there is beyond colour_rel: the band stays out
    far_off, _, _ = _halo_net(depth, oid, factor=0.7)
    assert np.mean(_plain_and_coloured(far_off, smp, _rgb(oid))[1].mask[halo]) < 1 / 3


def test_fused_floor_by_colour_stops_where_mmwave_sees_nearer():
    """The fused map takes the floor's colour band as ``plane`` where mmWave sees the
    floor (over 80 % of it away from other surfaces, AbsRel under 2 % there; with
    ``floor_colour`` 0 under a third), but not where every beam over the band
    returns a surface at 0.4 of the floor's range, nearer than anything the net sees
    within the beams' leak radius (a pane standing on the floor, which looks like the
    floor): there under 10 % of the band is plane and its median depth under 0.7 of the
    floor's."""
    depth, oid = _room_with_table()
    smp, _ = _contaminated(depth, oid, share=0.2)
    net, halo, inner = _halo_net(depth, oid)
    inp = dataclasses.replace(_inputs(net, _rgb(oid), smp), up=UP)
    det = fuse_depth(inp)
    on_band = det.fused.source[inner] == SOURCE["plane"]
    assert np.mean(on_band) > 0.8, np.mean(on_band)
    rel = np.abs(det.fused.depth[inner] - depth[inner]) / depth[inner]
    assert np.mean(rel) < 0.02, np.mean(rel)
    off = fuse_depth(inp, {"floor_colour": 0.0})
    assert np.mean(off.fused.source[inner] == SOURCE["plane"]) < 1 / 3
    # a pane on the band: its beams return 0.6 of the floor's depth
    j = smp.uv[:, 0].astype(int)
    i = smp.uv[:, 1].astype(int)
    pane = halo[i, j]
    rho = np.where(pane, 0.4 * smp.range_m, smp.range_m)
    seen = align_ranges(rho, smp.directions, np.zeros(3), CAM, np.full(smp.k, 0.9))
    with_pane = fuse_depth(dataclasses.replace(inp, samples=seen))
    assert np.mean(with_pane.fused.source[inner] == SOURCE["plane"]) < 0.1
    assert np.median(with_pane.fused.depth[inner] / depth[inner]) < 0.7


def test_colour_distance2_is_the_mahalanobis_distance():
    """On a random image the per-channel sums equal scipy's Mahalanobis distance on the
    blurred image's CIELAB (the covariance of the region plus one level squared on its
    diagonal), to 1e-3 relative."""
    import cv2
    from scipy.spatial.distance import mahalanobis

    from mmfusion.fuse.floor import COLOUR_BLUR_PX, colour_distance2

    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, (40, 60, 3), dtype=np.uint8)
    region = np.zeros((40, 60), bool)
    region[5:25, 10:40] = True
    at = rng.random((40, 60)) < 0.1
    lab = cv2.cvtColor(cv2.GaussianBlur(img, (0, 0), COLOUR_BLUR_PX), cv2.COLOR_RGB2LAB).astype(np.float64)
    f = lab[region]
    vi = np.linalg.inv(np.cov(f.T) + np.eye(3))
    want = np.array([mahalanobis(p, f.mean(0), vi) ** 2 for p in lab[at]])
    np.testing.assert_allclose(colour_distance2(img, region, at), want, rtol=1e-3)


def test_floor_leaves_out_what_is_far_from_its_colour():
    """A dark foot (a leg's base, 10 % nearer than the floor) that the net draws into the
    floor: without the image the floor plane takes over half of it (the support of the
    floor-seeing returns around it); with the floor's colours (``colour_rel`` 0.2) none
    of it 3 px or more inside its border and under 15 % in all, and the floor away from
    it keeps over 95 % of what it had."""
    import cv2

    depth, oid = _room_with_table()
    foot = np.zeros((H, W), bool)
    foot[140:160, 200:240] = True
    assert np.all(oid[foot] == 1)
    net = depth.astype(np.float32)  # the net sees the floor there
    oid_img = np.where(foot, 3, oid)  # albedo 0.1: dark
    truth = np.where(foot, 0.9 * depth, depth)
    smp, _ = _contaminated(truth, np.where(foot, 4, oid), share=0.2)
    plain, col = _plain_and_coloured(net, smp, _rgb(oid_img))
    assert plain is not None and col is not None
    assert np.mean(plain.mask[foot]) > 0.5, np.mean(plain.mask[foot])
    # its border, blurred into the floor's colour by the 2 px blur, may stay
    inner = foot & (cv2.distanceTransform(foot.astype(np.uint8), cv2.DIST_L2, 5) >= 3)
    assert not col.mask[inner].any()
    assert np.mean(col.mask[foot]) < 0.15, np.mean(col.mask[foot])
    rest = plain.mask & ~foot
    assert np.mean(col.mask[rest]) > 0.95, np.mean(col.mask[rest])


def _pane_on_floor(rows, cols, ratio=0.5):
    """The test room whose floor beams inside ``rows`` x ``cols`` (slices of the image)
    return ``ratio`` of their range (a pane standing there, seen head-on by none), with
    a net that sees the floor through it; ``(inputs, truth, patch)``: the truth is the
    floor (the pane's depth does not matter to what is asserted), ``patch`` its pixels."""
    depth, oid = _scene()
    smp, _ = _contaminated(depth, oid, share=0.2)
    patch = np.zeros((H, W), bool)
    patch[rows, cols] = True
    assert np.all(oid[patch] == 1)
    i, j = smp.uv[:, 1].astype(int), smp.uv[:, 0].astype(int)
    rho = np.where(patch[i, j], ratio * smp.range_m, smp.range_m)
    seen = align_ranges(rho, smp.directions, np.zeros(3), CAM, np.full(smp.k, 0.9))
    inp = dataclasses.replace(_inputs(depth.astype(np.float32), _rgb(oid), seen), up=UP)
    return inp, depth, patch


def test_fused_floor_leaves_out_the_floor_seen_through_a_pane_on_it():
    """A pane stands on the floor (its beams return half the floor's range; the net sees
    the floor through it, in depth and colour): with ``floor_panes`` under 10 % of the
    patch is the floor plane and the fused depth there reads nearer, toward the pane
    (median under 0.8 of the floor's); with it off over 90 % of the patch is the floor plane. The same
    returns do not take the floor out where they stand nearer the image's bottom than
    their leak window (a surface below the frame may send them) or where they are too
    few for a piece of :data:`MIN_PIECE` of the image (a chair's base leaking far)."""
    from mmfusion.fuse.floor import MIN_PIECE

    inp, depth, patch = _pane_on_floor(slice(136, 164), slice(200, 280))
    assert patch.sum() > 4 * MIN_PIECE * H * W
    on = fuse_depth(inp)
    assert np.mean(on.fused.source[patch] == SOURCE["plane"]) < 0.1
    assert np.median(on.fused.depth[patch] / depth[patch]) < 0.8
    off = fuse_depth(inp, {"floor_panes": False})
    assert np.mean(off.fused.source[patch] == SOURCE["plane"]) > 0.9
    # the floor beside it stays, beyond the returns' spread (a Gaussian of 4 px here)
    import cv2

    beside = cv2.dilate(patch.astype(np.uint8), np.ones((13, 13), np.uint8)) == 0
    rest = (off.fused.source == SOURCE["plane"]) & beside
    assert rest.sum() > 5 * patch.sum() and np.all(on.fused.source[rest] == SOURCE["plane"])
    for rows, cols in ((slice(168, H), slice(200, 280)),  # within 3 x 4 px of the bottom
                       (slice(140, 148), slice(224, 240))):  # 128 px: two returns
        inp, depth, patch = _pane_on_floor(rows, cols)
        kept = fuse_depth(inp).fused.source[patch] == SOURCE["plane"]
        assert np.mean(kept) > 0.9, (rows, cols, np.mean(kept))


def _frame_on_floor(frame_oid=2, opening=None):
    """The test room with a frame standing on the floor 2.5 m away (bars 5 px wide, the
    object id ``frame_oid`` in the image: 2 another colour, 1 the floor's): through its
    opening (or ``opening``, ``[H, W] bool`` inside it) the camera sees the floor behind
    it, a pocket of floor enclosed by the frame's edges. ``(depth, oid_img, frame,
    pocket)``, the last two ``[H, W] bool``."""
    depth, oid = _scene()
    frame = np.zeros((H, W), bool)
    frame[128:167, 109:212] = True
    pocket = np.zeros((H, W), bool)
    pocket[133:162, 114:207] = True
    if opening is not None:
        pocket = opening & frame
    frame &= ~pocket
    assert np.all(oid[pocket] == 1) and np.all(depth[pocket] > 2.5)
    depth[frame], oid[frame] = 2.5, 2
    return depth, np.where(frame, frame_oid, oid), frame, pocket


def _pocket_floor(depth, oid, smp, oid_img, pocket, veto, seen_through=None):
    """The floor (steps 6-8) from a net that reads the pocket 0.75 of its depth (a coarse
    net blurs the frame into the floor it encloses: beyond step 7's 0.2), pockets on
    with the net's veto share ``veto`` (0: off), mmWave's returns ``seen_through``
    (``[H, W] bool`` or None)."""
    from mmfusion.fuse.planes import image_edges
    from mmfusion.fuse.spread import gray01

    net = np.where(pocket, 0.75 * depth, depth).astype(np.float32)
    rgb = _rgb(oid_img)
    lit = np.ones((H, W), np.float32)
    edges = image_edges(gray01(rgb), lit)
    return floor_plane(net, CAM.pixel_rays().astype(np.float32), UP, lit, smp, 4.0, edges, 0.05,
                       rgb, 0.2, veto, seen_through)


def test_floor_takes_its_pockets_enclosed_by_edges_where_mmwave_sees_the_floor(monkeypatch):
    """The floor seen through a frame standing on it: steps 6 and 7 take under 5 % of the
    pocket (cut off by the frame's edges, the net 25 % near); with pockets (veto 0.5)
    over 90 % of it 4 px or more from the frame (an edge's line is 2 px wide), marked
    ``pockets``, at the plane's depth (99th percentile within 2 % of the truth), and no
    pixel of the frame. When every beam in it returns the frame's range (mmWave does not
    see the floor there, as between chairs) it is still taken (2 700 px, past
    :data:`POCKET_MIN_PIECE`), unless it lies where those returns are seen through (a
    pane in the frame: ``seen_through``), and a pocket of 6 x 6 px is not (a speck).
    Not taken: the pocket and the frame when the frame has the floor's colour (no edge
    encloses them: the pixels around are the floor's; without that rule they are)."""
    import cv2

    from mmfusion.fuse import floor as floor_module

    depth, oid_img, frame, pocket = _frame_on_floor()
    oid = np.where(frame, 2, oid_img)  # the objects' ids (the image's too, the frame's being 2)
    smp, _ = _contaminated(depth, oid, share=0.2)
    inner = pocket & (cv2.distanceTransform(pocket.astype(np.uint8), cv2.DIST_L2, 5) >= 4)
    off = _pocket_floor(depth, oid, smp, oid_img, pocket, 0.0)
    on = _pocket_floor(depth, oid, smp, oid_img, pocket, 0.5)
    assert off is not None and on is not None and off.pockets is None
    assert np.mean(off.mask[pocket]) < 0.05, np.mean(off.mask[pocket])
    assert np.mean(on.mask[inner]) > 0.9, np.mean(on.mask[inner])
    assert np.all(on.pockets == (on.mask & ~on.fringe & ~(off.mask & ~off.fringe)))
    assert not on.mask[frame].any()
    got = on.mask & pocket
    assert np.percentile(np.abs(on.depth_m[got] - depth[got]) / depth[got], 99) < 0.02
    # mmWave sees the frame, not the floor, in every beam over the pocket
    i, j = smp.uv[:, 1].astype(int), smp.uv[:, 0].astype(int)
    rho = np.where(pocket[i, j], 2.5 / smp.directions[:, 2], smp.range_m)
    blind = align_ranges(rho, smp.directions, np.zeros(3), CAM, np.full(smp.k, 0.9))
    unseen = _pocket_floor(depth, oid, blind, oid_img, pocket, 0.5)
    assert pocket.sum() >= floor_module.POCKET_MIN_PIECE * H * W
    assert np.mean(unseen.mask[inner]) > 0.9, np.mean(unseen.mask[inner])
    through = unseen.without_seen_through(pocket)  # ... seen through: a pane in the frame
    assert np.mean(through.mask[pocket]) < 0.05 and not through.pockets[pocket].any()
    assert np.array_equal(through.mask, unseen.mask & ~unseen.pockets)
    assert np.all(np.isnan(through.depth_m[~through.mask]))
    seen_through = _pocket_floor(depth, oid, blind, oid_img, pocket, 0.5, pocket)
    assert np.array_equal(seen_through.mask, through.mask)
    # a speck: the frame's opening 12 x 12 px, every beam over it the frame's, with the
    # least pocket 288 px (5e-3 of this small image)
    monkeypatch.setattr(floor_module, "POCKET_MIN_PIECE", 5e-3)
    speck = np.zeros((H, W), bool)
    speck[142:154, 154:166] = True
    depth_s, oid_s, frame_s, _ = _frame_on_floor(opening=speck)
    rho_s = np.where((frame_s | speck)[i, j], 2.5 / smp.directions[:, 2], smp.range_m)
    blind_s = align_ranges(rho_s, smp.directions, np.zeros(3), CAM, np.full(smp.k, 0.9))
    small = _pocket_floor(depth_s, np.where(frame_s, 2, oid_s), blind_s, oid_s, speck, 0.5)
    assert not small.mask[speck].any()
    seen = _pocket_floor(depth_s, np.where(frame_s, 2, oid_s), smp, oid_s, speck, 0.5)
    core = speck & (cv2.distanceTransform(speck.astype(np.uint8), cv2.DIST_L2, 5) >= 4)
    assert np.mean(seen.mask[core]) > 0.8, np.mean(seen.mask[core])  # seen by mmWave: kept
    monkeypatch.setattr(floor_module, "POCKET_MIN_PIECE", 2e-4)
    # a frame of the floor's colour: no edges around it, nothing of it or of its opening
    # is a pocket (without the rule of the edges both are, the frame at the floor's depth)
    depth_c, oid_c, frame_c, _ = _frame_on_floor(frame_oid=1)
    same = _pocket_floor(depth_c, oid, smp, oid_c, pocket, 0.5)
    assert np.mean(same.mask[pocket]) < 0.05, np.mean(same.mask[pocket])
    assert not same.pockets[frame_c | pocket].any()
    monkeypatch.setattr(floor_module, "POCKET_EDGE", 0.0)
    unruled = _pocket_floor(depth_c, oid, smp, oid_c, pocket, 0.5)
    assert np.mean(unruled.pockets[frame_c]) > 0.2 and np.mean(unruled.pockets[pocket]) > 0.5


def test_fused_floor_pockets_join_the_plane_source(monkeypatch):
    """In the fused map the frame's pocket (as above) is the floor plane with
    ``floor_pockets`` (over 90 % of it 4 px or more from the frame, AbsRel under 2 %
    there) and not without it (under 10 %, the net's 25 % near depth showing). When
    every beam over the opening returns the frame's range (and the net reads 25 %
    near: a coarse net blurring the frame in, mmWave not seeing the floor past
    the things around, as between chairs) it is still the floor (over 90 %), unless
    step 3 finds those returns seen through there (its map, handed to
    :meth:`Floor.without_seen_through`, made the pocket's pixels: under 10 %)."""
    import cv2

    depth, oid_img, frame, pocket = _frame_on_floor()
    oid = np.where(frame, 2, oid_img)  # the objects' ids (the image's too, the frame's being 2)
    smp, _ = _contaminated(depth, oid, share=0.2)
    net = np.where(pocket, 0.75 * depth, depth).astype(np.float32)
    inp = dataclasses.replace(_inputs(net, _rgb(oid_img), smp), up=UP)
    inner = pocket & (cv2.distanceTransform(pocket.astype(np.uint8), cv2.DIST_L2, 5) >= 4)
    on = fuse_depth(inp)
    assert np.mean(on.fused.source[inner] == SOURCE["plane"]) > 0.9
    assert np.mean(np.abs(on.fused.depth[inner] - depth[inner]) / depth[inner]) < 0.02
    off = fuse_depth(inp, {"floor_pockets": False})
    assert np.mean(off.fused.source[inner] == SOURCE["plane"]) < 0.1
    i, j = smp.uv[:, 1].astype(int), smp.uv[:, 0].astype(int)
    rho = np.where((frame | pocket)[i, j], 2.5 / smp.directions[:, 2], smp.range_m)
    blind = align_ranges(rho, smp.directions, np.zeros(3), CAM, np.full(smp.k, 0.9))
    chairs = fuse_depth(dataclasses.replace(inp, samples=blind))
    assert np.mean(chairs.fused.source[inner] == SOURCE["plane"]) > 0.9
    # the pockets are tested against step 3's map of returns seen through
    seen = []
    real = Floor.without_seen_through
    monkeypatch.setattr(Floor, "without_seen_through", lambda fl, st: seen.append(st) or real(fl, pocket))
    pane = fuse_depth(dataclasses.replace(inp, samples=blind))
    assert len(seen) == 1 and np.array_equal(seen[0], pane.transparent)
    assert np.mean(pane.fused.source[inner] == SOURCE["plane"]) < 0.1


def test_floor_takes_the_layer_of_an_edge_lines_band_on_its_side(monkeypatch):
    """The image's edge lines are dilated by one pixel (a band 3 px wide), and steps 6-8
    stop at the band: the floor's side of it is floor the plane leaves out (between a
    chair and the floor, 1 px of every 3). Step 9 takes the band's layer that touches
    the floor off the band, not its centre line. In the test room, of the floor's
    pixels on a band, 4-connected to the floor off it and not on the floor without
    step 9 (monkeypatched out; step 4's seeds may lie on a band), over 90 % are the floor
    with it, at the plane's depth (within 2 %); of the box's and the table's pixels none
    but their outline's corners, under 5 % of it, where the band bends."""
    import cv2

    from mmfusion.fuse import floor as floor_module
    from mmfusion.fuse.planes import image_edges
    from mmfusion.fuse.spread import gray01

    depth, oid = _room_with_table()
    smp, _ = _contaminated(depth, oid, share=0.2, all_near_from_u=W // 2)  # the right half grown
    lit = np.ones((H, W), np.float32)
    rays = CAM.pixel_rays().astype(np.float32)
    edges = image_edges(gray01(_rgb(oid)), lit)
    fl = floor_plane(depth.astype(np.float32), rays, UP, lit, smp, 4.0, edges, 0.05)
    real = floor_module.edge_fringe
    monkeypatch.setattr(floor_module, "edge_fringe", lambda floor, e, may: np.zeros_like(may))
    bare = floor_plane(depth.astype(np.float32), rays, UP, lit, smp, 4.0, edges, 0.05)
    monkeypatch.setattr(floor_module, "edge_fringe", real)
    assert fl is not None and bare is not None and fl.fringe.any() and not bare.fringe.any()
    assert np.all(edges[fl.fringe]) and np.array_equal(bare.mask, fl.mask & ~fl.fringe)
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    beside = cv2.dilate((bare.mask & ~edges).astype(np.uint8), cross) > 0
    layer = edges & beside & (oid == 1) & ~bare.mask
    assert layer.sum() > 50, layer.sum()
    assert np.mean(fl.mask[layer]) > 0.9, np.mean(fl.mask[layer])
    got = fl.fringe & (oid == 1)
    assert np.all(np.abs(fl.depth_m[got] - depth[got]) / depth[got] < 0.02)
    things = oid >= 2
    inside = cv2.erode(things.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    assert not fl.fringe[inside].any()
    assert np.mean(fl.fringe[things & ~inside]) < 0.05

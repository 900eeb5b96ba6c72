"""Fusers global-ls and fused on synthetic inputs with known truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from mmfusion.errors import InputError
from mmfusion.fuse.align import align_ranges
from mmfusion.fuse.fused import SOURCE, fuse_depth, global_ls
from mmfusion.fusion_types import FusionInputs
from mmfusion.metrics import abs_rel
from mmfusion.world.camera import Camera

W, H = 320, 180
CAM = Camera.from_fov(90.0, 16 / 9, W, H)


def _scene():
    """A room: back wall z = 6 m, a box face at z = 3 m over a patch, floor below.
    Returns depth [H, W], object id [H, W]."""
    rays = CAM.pixel_rays()
    depth = np.full((H, W), 6.0)
    oid = np.zeros((H, W), np.int64)
    t_floor = 1.2 / np.where(rays[..., 1] > 1e-3, rays[..., 1], np.nan)  # floor y = 1.2
    zf = t_floor * rays[..., 2]
    floor = np.isfinite(zf) & (zf < 6.0)
    depth[floor], oid[floor] = zf[floor], 1
    box = np.zeros((H, W), bool)
    box[60:120, 40:120] = True
    depth[box], oid[box] = 3.0, 2
    return depth, oid


def _rgb(oid, lit=True, seed=0):
    rng = np.random.default_rng(seed)
    alb = np.array([[0.7, 0.7, 0.6], [0.4, 0.3, 0.2], [0.2, 0.5, 0.8], [0.1, 0.1, 0.1]])
    img = alb[oid] + rng.normal(0, 0.01, (H, W, 3))
    if not lit:
        img = 0.04 * img + rng.normal(0, 0.06, (H, W, 3))
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def _samples(depth, step=8, noise=0.01, seed=0, conf=0.9):
    """Beams on a grid of image points, ranges from the depth map (1 % noise)."""
    rng = np.random.default_rng(seed)
    vv, uu = np.mgrid[step / 2:H:step, step / 2:W:step]
    uv = np.stack([uu.ravel(), vv.ravel()], 1)
    dirs = CAM.rays(uv)
    d = depth[vv.astype(int), uu.astype(int)].ravel()
    rho = d / dirs[:, 2] * (1 + noise * rng.standard_normal(d.size))
    return align_ranges(rho, dirs, np.zeros(3), CAM, np.full(d.size, conf)), dirs


def _drift():
    yy, xx = np.mgrid[0:H, 0:W] / np.array([H, W])[:, None, None]
    return 1.0 + 0.15 * np.sin(2.5 * xx + 1.0) * np.cos(1.7 * yy)


def _inputs(net, rgb, smp, kind="metric"):
    mm = np.full((H, W), np.nan, np.float32)
    return FusionInputs(mm, np.zeros((H, W), np.float32), rgb, net.astype(np.float32), kind,
                        smp, CAM)


@pytest.mark.parametrize("kind", ["metric", "relative-depth", "relative-disparity"])
def test_global_ls_recovers_affine_net(kind):
    depth, oid = _scene()
    smp, _ = _samples(depth, noise=0.0)
    net = 1.0 / depth * 3.0 + 0.2 if kind == "relative-disparity" else 0.5 * depth - 0.3
    out = global_ls(_inputs(net, _rgb(oid), smp, kind))
    np.testing.assert_allclose(out.depth, depth, rtol=1e-4)
    assert np.all(out.source == SOURCE["rgb"])


def test_fused_fixes_drift_lit():
    depth, oid = _scene()
    smp, _ = _samples(depth)
    net = 0.6 * depth * _drift() + 0.4  # wrong scale and shift, smooth drift
    inp = _inputs(net, _rgb(oid), smp)
    ls = abs_rel(global_ls(inp).depth, depth)
    det = fuse_depth(inp)
    fz = abs_rel(det.fused.depth, depth)
    assert fz < 0.03 and fz < 0.5 * ls, (fz, ls)
    assert np.mean(det.fused.source == SOURCE["rgb"]) > 0.9
    assert np.all((det.fused.confidence >= 0) & (det.fused.confidence <= 1))


def _caught_by_the_box():
    """The test room's beams aimed at the wall within 7 px (under 2 footprint radii of 4
    px) of the box report the box's 3 m: its edge in their main lobe is nearer and
    stronger. Returns (depth, oid, samples, caught [K] bool)."""
    depth, oid = _scene()
    smp, dirs = _samples(depth)
    box = oid == 2
    u = smp.uv.astype(int)
    near = cv2.dilate(box.astype(np.uint8), np.ones((15, 15), np.uint8)) > 0
    caught = near[u[:, 1], u[:, 0]] & ~box[u[:, 1], u[:, 0]] & (depth[u[:, 1], u[:, 0]] > 5)
    rho = np.where(caught, 3.0 / dirs[:, 2], smp.range_m)
    return depth, oid, align_ranges(rho, dirs, np.zeros(3), CAM, np.full(rho.size, 0.9)), caught


def test_main_lobe_catches_are_found():
    """Of the returns of the wall's beams that caught the box, at least 80 % are found
    (nearer than the net at their centre, on the nearest surface within 2 footprint
    radii); none of the box's own or of the beams over 3 footprint radii from it is."""
    from mmfusion.fuse.fused import _lobe_catches

    depth, oid, smp, caught = _caught_by_the_box()
    assert caught.sum() >= 20
    net = 0.6 * depth * _drift() + 0.4
    det = fuse_depth(_inputs(net, _rgb(oid), smp))
    with np.errstate(divide="ignore"):
        lk = np.log(smp.depth_m / det.aligned[smp.uv[:, 1].astype(int), smp.uv[:, 0].astype(int)])
    found = _lobe_catches(det.aligned, smp, lk, 2 * 4.0, 0.1)
    assert np.mean(found[caught]) >= 0.8
    far = ~(cv2.dilate((oid == 2).astype(np.uint8), np.ones((25, 25), np.uint8)) > 0)
    u = smp.uv.astype(int)
    assert not found[(oid == 2)[u[:, 1], u[:, 0]] | far[u[:, 1], u[:, 0]]].any()


def test_main_lobe_catches_do_not_pull_the_local_scale():
    """With those catches left out of the local scale (``lobe_beams`` = 2) the fused map
    on the wall within 7 px of the box is off by under half what it is with them in
    (median relative error), and the locally scaled net there within 1 %."""
    depth, oid, smp, _ = _caught_by_the_box()
    net = 0.6 * depth * _drift() + 0.4
    inp = _inputs(net, _rgb(oid), smp)
    ring = (cv2.dilate((oid == 2).astype(np.uint8), np.ones((15, 15), np.uint8)) > 0) & (depth > 5)
    on, off = fuse_depth(inp, {"lobe_beams": 2.0}), fuse_depth(inp, {"lobe_beams": 0.0})
    err_on = np.median(np.abs(on.fused.depth - depth)[ring] / depth[ring])
    err_off = np.median(np.abs(off.fused.depth - depth)[ring] / depth[ring])
    assert err_on < 0.5 * err_off
    assert np.median(np.abs(on.rgb_depth - depth)[ring] / depth[ring]) < 0.01


def test_fused_dark_falls_back_to_mmwave():
    depth, oid = _scene()
    smp, _ = _samples(depth)
    rng = np.random.default_rng(3)
    net = rng.uniform(1, 10, (H, W))  # a net that sees nothing in the dark
    det = fuse_depth(_inputs(net, _rgb(oid, lit=False), smp))
    assert np.mean(det.fused.source == SOURCE["mmwave"]) > 0.9
    assert abs_rel(det.fused.depth, depth) < 0.08
    assert abs_rel(global_ls(_inputs(net, _rgb(oid, lit=False), smp)).depth, depth) > 0.3


def test_fused_pane_from_head_on_return():
    """A glass pane z = 3.5 m in front of the wall z = 6 m, framed (dark frame in the
    image), above the floor line; the net sees the wall through it, mmWave sees the pane only head-on (range =
    the perpendicular distance), the wall elsewhere."""
    depth, oid = _scene()
    truth = depth.copy()
    pane = np.zeros((H, W), bool)
    pane[20:100, 150:300] = True
    truth[pane] = 3.5
    rgb_oid = oid.copy()
    frame = np.zeros((H, W), bool)
    frame[17:103, 147:303] = True
    frame[20:100, 150:300] = False
    rgb_oid[frame] = 3
    smp, dirs = _samples(depth)
    # head-on: beams within 4 deg of the pane normal (0, 0, 1) that hit the pane
    on_pane = pane[smp.uv[:, 1].astype(int), smp.uv[:, 0].astype(int)]
    head_on = on_pane & (smp.directions[:, 2] > np.cos(np.deg2rad(4.0)))
    assert head_on.sum() >= 3
    rho = np.where(head_on, 3.5, smp.range_m)
    conf = np.where(head_on, 0.95, 0.6)
    smp2 = align_ranges(rho, smp.directions, np.zeros(3), CAM, conf)
    net = 0.8 * depth + 0.1
    det = fuse_depth(_inputs(net, _rgb(rgb_oid), smp2), {"planes": True})
    inner = np.zeros((H, W), bool)
    inner[24:96, 154:296] = True
    assert np.mean(det.plane[inner]) > 0.9
    assert np.mean(np.abs(det.fused.depth[inner] - 3.5) < 0.05) > 0.9
    assert np.mean(det.plane[~pane]) < 0.02  # the plane stays inside the frame
    assert np.mean(det.fused.source[inner] == SOURCE["plane"]) > 0.9


def test_fused_dark_pane_facing_the_device():
    """Lights off, a glass wall z = 2.7 m across the whole view (the room behind it, the
    floor in front of it below): mmWave sees the pane head-on (range 2.7 m within 4 deg of
    its normal) and the room through it elsewhere; the dark net sees nothing. The pane is
    found from mmWave alone and covers the glass; with ``dark_panes`` off it is not."""
    z = 2.7
    depth, oid = _scene()
    glass = depth > z
    truth = np.where(glass, z, depth)
    smp, _ = _samples(depth)
    head_on = glass[smp.uv[:, 1].astype(int), smp.uv[:, 0].astype(int)] & (
        smp.directions[:, 2] > np.cos(np.deg2rad(4.0)))
    assert head_on.sum() >= 3
    smp2 = align_ranges(np.where(head_on, z, smp.range_m), smp.directions, np.zeros(3), CAM,
                        np.where(head_on, 0.95, 0.6))
    net = np.random.default_rng(5).uniform(1, 10, (H, W))
    inp = _inputs(net, _rgb(oid, lit=False), smp2)
    det = fuse_depth(inp)
    assert np.mean(det.plane[glass]) > 0.9
    assert np.mean(np.abs(det.fused.depth[glass] - z) < 0.05) > 0.9
    # the floor clearly in front of the pane stays mmWave's (floor points whose range
    # equals the pane's, nearer the pane, may join it: the dark image cannot tell)
    front = depth < 0.85 * z
    assert front.sum() > 1000 and np.mean(det.plane[front]) < 0.1
    off = fuse_depth(inp, {"dark_panes": False})
    assert not off.plane.any()
    assert abs_rel(det.fused.depth, truth) < 0.5 * abs_rel(off.fused.depth, truth)


def test_bad_shapes():
    depth, oid = _scene()
    smp, _ = _samples(depth)
    with pytest.raises(InputError, match="fusion.net_depth"):
        fuse_depth(_inputs(np.ones((10, 10)), _rgb(oid), smp))
    with pytest.raises(InputError, match="depth_net.kind"):
        global_ls(_inputs(depth, _rgb(oid), smp, "inverse"))
    # a float image in [0, 1] would read as dark everywhere: refused, naming the field
    with pytest.raises(InputError, match=r"fusion\.rgb.*uint8"):
        fuse_depth(_inputs(depth, _rgb(oid) / np.float32(255.0), smp))


def test_fused_options_zero_turns_off_only_where_documented():
    """Through the plugin registry: ``lobe_beams`` and ``lit_context`` accept 0 (off) and
    refuse a negative value; every other numeric option still refuses 0, each with an
    error naming the field."""
    from mmfusion.errors import InputError as Err
    from mmfusion.registry import Registry

    registry = Registry()
    off = registry.create("fuser", "fused", {"lobe_beams": 0.0, "lit_context": 0.0})
    assert off.options["lobe_beams"] == 0 and off.options["lit_context"] == 0
    for key in ("lobe_beams", "lit_context"):
        with pytest.raises(Err, match=f"fuser.{key}"):
            registry.create("fuser", "fused", {key: -1.0})
    with pytest.raises(Err, match="fuser.huber_rel"):
        registry.create("fuser", "fused", {"huber_rel": 0.0})


def test_every_fused_option_has_a_help_line():
    """``mmfusion plugins`` shows a help line for each option of the fused fuser: every
    default has one and no help line names an option that does not exist."""
    from mmfusion.fuse.fused import FUSED_DEFAULTS, FUSED_HELP

    assert set(FUSED_HELP) == set(FUSED_DEFAULTS)
    assert all(line.strip() for line in FUSED_HELP.values())


def test_a_metric_net_is_not_flattened_onto_a_pane_that_fills_half_the_view(monkeypatch):
    """Half the beams (the middle columns) report a pane's perpendicular distance, 1.5 m,
    and the rest the room; the metric net reads the room 10 % far. The affine fit goes
    flat (scale at MIN_SCALE: one depth explains the pane's returns); step 1 then takes
    the net's own scale (t = 0), which keeps its shape, and the fused map beside the pane
    is within 1 % of the truth (panes off, to see step 1 alone) where the flattened net
    leaves over 2 %."""
    import mmfusion.fuse.fused as fused_mod
    from mmfusion.fuse.scale_fit import MIN_SCALE

    depth, oid = _scene()
    smp, _ = _samples(depth)
    pane = np.abs(smp.uv[:, 0] - W / 2) < W / 4
    smp2 = align_ranges(np.where(pane, 1.5, smp.range_m), smp.directions, np.zeros(3), CAM,
                        np.full(smp.k, 0.9))
    inputs = _inputs(depth * 1.1, _rgb(oid), smp2)
    beside = np.abs(np.arange(W)[None, :] + 0.5 - W / 2) * np.ones((H, 1)) > W / 4 + 16
    det = fuse_depth(inputs, {"planes": False})
    assert 0.3 < det.scale_shift[0] and det.scale_shift[1] == 0.0
    assert abs_rel(det.fused.depth[beside], depth[beside]) < 0.01
    monkeypatch.setattr(fused_mod, "METRIC_MIN_SCALE", 0.0)
    flat = fuse_depth(inputs, {"planes": False})
    assert flat.scale_shift[0] == pytest.approx(MIN_SCALE)
    assert abs_rel(flat.fused.depth[beside], depth[beside]) > 0.02

"""``mmfusion fuse``: round trip from a simulated run, COLMAP / PLY exports, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from mmfusion import api
from mmfusion.cli import main
from mmfusion.fuse.user_io import export_inputs

SETS = ["camera.width=96", "camera.height=54", "codebook.oversampling_h=1",
        "codebook.oversampling_v=1", "render.spp=2", "depth_net.name=test-luma",
        "array.offset_m=[0.03,0.01,0.0]"]
NET = ["--depth-net", "test-luma", "--plugin", "bench_blur_net"]


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    result = api.run("two-walls", fuser="fused", sets=SETS, plugins=("bench_blur_net",))
    folder = tmp_path_factory.mktemp("inputs")
    export_inputs(result, folder)
    return result, folder


def _read_colmap_depth(path):
    """Independent reader of COLMAP's depth format: header 'W&H&C&', then <f4 row-major."""
    raw = path.read_bytes()
    parts = raw.split(b"&", 3)
    w, h, c = (int(x) for x in parts[:3])
    return np.frombuffer(parts[3], dtype="<f4").reshape(h, w, c)[..., 0] if c > 1 else \
        np.frombuffer(parts[3], dtype="<f4").reshape(h, w)


def _read_colmap_map(path):
    """Independent reader of a COLMAP multi-channel map: header 'W&H&C&', then <f4, one
    channel after the other, each row by row; returned [H, W, C]."""
    raw = path.read_bytes()
    parts = raw.split(b"&", 3)
    w, h, c = (int(x) for x in parts[:3])
    return np.moveaxis(np.frombuffer(parts[3], dtype="<f4").reshape(c, h, w), 0, -1)


def _read_ply(path):
    raw = path.read_bytes()
    head, body = raw.split(b"end_header\n", 1)
    n = int([ln for ln in head.decode().splitlines() if ln.startswith("element vertex")][0].split()[2])
    dt = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("r", "u1"), ("g", "u1"), ("b", "u1")])
    return np.frombuffer(body, dtype=dt, count=n)


def test_round_trip_and_exports(exported, tmp_path, capsys):
    import pycolmap

    result, folder = exported
    with np.load(folder / "ranges.npz") as z:  # the powers travel too (a pane's normal)
        np.testing.assert_array_equal(z["strength"], result.ranges.strength)
    out = tmp_path / "fused"
    rc = main(["fuse", "--rgb", str(folder / "rgb.png"), "--ranges", str(folder / "ranges.npz"),
               "--camera", str(folder / "cameras.txt"), "--out", str(out),
               "--export", "colmap", "--export", "ply", *NET])
    assert rc == 0, capsys.readouterr().err
    depth = np.load(out / "depth.npy")
    ref = result.fused.depth
    assert np.array_equal(np.isnan(depth), np.isnan(ref))
    np.testing.assert_allclose(depth[np.isfinite(ref)], ref[np.isfinite(ref)], atol=1e-5)
    # COLMAP workspace, read back with pycolmap and with an independent depth reader
    rec = pycolmap.Reconstruction(str(out / "colmap" / "sparse"))
    cam = rec.cameras[1]
    assert (cam.width, cam.height) == (96, 54)
    np.testing.assert_allclose(list(cam.params), result.setup.camera.params, rtol=1e-12)
    assert [im.name for im in rec.images.values()] == ["rgb.png"]
    dm = _read_colmap_depth(out / "colmap" / "stereo" / "depth_maps" / "rgb.png.geometric.bin")
    np.testing.assert_allclose(dm, np.nan_to_num(depth, nan=0.0), atol=0)
    nm = _read_colmap_map(out / "colmap" / "stereo" / "normal_maps" / "rgb.png.geometric.bin")
    ok = np.isfinite(depth) & (depth > 0)
    has_n = np.linalg.norm(nm, axis=-1) > 0
    np.testing.assert_allclose(np.linalg.norm(nm[has_n], axis=-1), 1.0, atol=1e-5)
    assert has_n.sum() > 0.9 * ok.sum() and not has_n[~ok].any()
    # COLMAP's own stereo_fusion reads the workspace and puts every pixel's point where its
    # depth says; its dense stages take pixel (row, col) at image point (col, row), half a
    # pixel from the sparse model's centres (col + 0.5, row + 0.5)
    opt = pycolmap.StereoFusionOptions()
    opt.min_num_pixels = 1
    (tmp_path / "colmap_fused").mkdir()
    fused_rec = pycolmap.stereo_fusion(str(tmp_path / "colmap_fused"), str(out / "colmap"), options=opt)
    pts = np.array([p.xyz for p in fused_rec.points3D.values()])
    assert pts.shape[0] > 0.95 * ok.sum()
    vv, uu = np.nonzero(ok)
    rays = result.setup.camera.rays(np.stack([uu, vv], 1).astype(np.float64))
    mine = rays * (depth[ok] / rays[:, 2])[:, None]
    from scipy.spatial import cKDTree

    gap, _ = cKDTree(mine).query(pts)
    assert gap.max() < 1e-4, gap.max()  # [m]
    # PLY: one vertex per pixel with a depth, z = the depth
    v = _read_ply(out / "fused.ply")
    ok = np.isfinite(depth) & (depth > 0)
    assert v.shape[0] == ok.sum()
    np.testing.assert_allclose(np.sort(v["z"]), np.sort(depth[ok]), rtol=1e-6)


def _bad_ranges(folder, tmp_path, **change):
    with np.load(folder / "ranges.npz") as z:
        data = {k: z[k] for k in z.files}
    data.update(change)
    p = tmp_path / "bad.npz"
    np.savez(p, **data)
    return p


BAD_CAMERAS = {  # cameras.txt lines for the image of the exported run (96x54)
    "distorted_colmap": "1 OPENCV 96 54 40 40 48 27 -0.2 0.03 0 0\n",  # with --export colmap
    "zero_focal": "1 PINHOLE 96 54 0 0 48 27\n",
    "camera_size": "1 PINHOLE 640 360 300 300 320 180\n",
}


@pytest.mark.parametrize("case,field", [
    ("nan_dirs", "ranges.directions"), ("short_ranges", "ranges.range_m"),
    ("camera_size", "--camera"), ("unreadable_image", "--rgb"), ("unknown_fuser", "fuser"),
    ("zero_up", "ranges.up"), ("distorted_colmap", "--export"), ("zero_focal", "--camera"),
    ("text_directions", "ranges.directions"), ("threshold_shape", "ranges.threshold"),
    ("negative_threshold", "ranges.threshold"), ("npz_net_depth", "--net-depth"),
])
def test_bad_inputs(exported, tmp_path, capsys, case, field):
    result, folder = exported
    rgb, ranges, camera = folder / "rgb.png", folder / "ranges.npz", folder / "cameras.txt"
    extra = []
    if case in BAD_CAMERAS:
        camera = tmp_path / "cameras.txt"
        camera.write_text(BAD_CAMERAS[case])
    elif case == "nan_dirs":
        d = result.beams.directions.copy()
        d[3] = np.nan
        ranges = _bad_ranges(folder, tmp_path, directions=d)
    elif case == "short_ranges":
        ranges = _bad_ranges(folder, tmp_path, range_m=result.ranges.range_m[:-1])
    elif case == "zero_up":
        ranges = _bad_ranges(folder, tmp_path, up=np.zeros(3))
    elif case == "text_directions":
        ranges = _bad_ranges(folder, tmp_path, directions=np.full((result.beams.m, 3), "x"))
    elif case == "threshold_shape":
        ranges = _bad_ranges(folder, tmp_path, threshold=np.ones(result.beams.m + 1))
    elif case == "negative_threshold":
        ranges = _bad_ranges(folder, tmp_path, threshold=np.array(-1.0))
    elif case == "npz_net_depth":
        net = tmp_path / "net.npz"
        np.savez(net, depth=np.ones((54, 96)))
        extra = ["--net-depth", str(net)]
    elif case == "unreadable_image":
        rgb = tmp_path / "broken.png"
        rgb.write_text("not an image")
    else:
        extra = ["--fuser", "nope"]
    out = tmp_path / "out"
    rc = main(["fuse", "--rgb", str(rgb), "--ranges", str(ranges), "--camera", str(camera),
               "--out", str(out), "--export", "colmap", *NET, *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and field in err[0], err
    assert not out.exists()


def test_strength_needs_a_threshold_only_without_confidence(exported, tmp_path):
    """The exported file carries confidence and powers and loads; without the
    confidence, the powers need the detection threshold (the margin), named in the
    error."""
    from mmfusion.errors import InputError
    from mmfusion.fuse.user_io import load_ranges

    _, folder = exported
    assert "strength" in load_ranges(folder / "ranges.npz")
    with np.load(folder / "ranges.npz") as z:
        data = {k: z[k] for k in z.files if k != "confidence"}
    p = tmp_path / "no_conf.npz"
    np.savez(p, **data)
    with pytest.raises(InputError, match="ranges.threshold"):
        load_ranges(p)

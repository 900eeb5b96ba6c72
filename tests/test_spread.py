"""Spreading sparse samples (mmfusion.fuse.spread): the depth-guided normalized
convolution keeps a depth step that a plain blur smears, and reduces to the plain blur
when the guide is flat."""

from __future__ import annotations

import numpy as np

from mmfusion.fuse.spread import guided_blur_by_depth, normalized_blur

H, W = 90, 160


def _step_scene():
    """A pillar (x < 60) at 2 m in front of a wall at 5 m; samples every 8 px."""
    depth = np.where(np.arange(W)[None, :] < 60, 2.0, 5.0) * np.ones((H, 1))
    vv, uu = np.mgrid[4:H:8, 4:W:8]
    uv = np.stack([uu.ravel() + 0.5, vv.ravel() + 0.5], 1).astype(np.float64)
    vals = depth[vv.ravel(), uu.ravel()]
    return depth, uv, vals


def test_depth_guide_keeps_the_step_a_plain_blur_smears():
    """Guide = the log-depth of the scene: within 2 px of the step, every pixel keeps its
    own side's depth within 1 cm; the plain blur of the same samples is off there by
    more than 0.5 m (so the test can tell them apart)."""
    depth, uv, vals = _step_scene()
    wts = np.ones_like(vals)
    plain, _ = normalized_blur((H, W), uv, vals, wts, 8.0)
    guided, dens = guided_blur_by_depth((H, W), uv, vals, wts, 8.0, np.log(depth), 0.1)
    band = np.zeros((H, W), bool)
    band[:, 57:63] = True
    assert np.max(np.abs(plain - depth)[band]) > 0.5
    assert np.max(np.abs(guided - depth)[band]) < 0.01
    assert np.max(np.abs(guided - depth)) < 0.01
    assert np.all(dens > 0)


def test_flat_guide_is_the_plain_blur():
    """A constant guide weighs every sample alike: the result is the plain normalized
    convolution (to float32 rounding) for any sample values."""
    rng = np.random.default_rng(3)
    _, uv, _ = _step_scene()
    vals = rng.uniform(1.0, 9.0, uv.shape[0])
    wts = rng.uniform(0.2, 1.0, uv.shape[0])
    plain, dp = normalized_blur((H, W), uv, vals, wts, 6.0)
    flat, df = guided_blur_by_depth((H, W), uv, vals, wts, 6.0, np.full((H, W), 0.7, np.float32), 0.1)
    np.testing.assert_allclose(flat, plain, rtol=1e-4)
    np.testing.assert_allclose(df, dp, rtol=1e-3)


def test_pixels_no_sample_of_their_depth_reaches_fall_back_to_the_plain_blur():
    """Where the guide says 9 m but every sample lies at 2 or 5 m (more than 4 sigma
    away in log-depth), the map is the plain blur, not NaN."""
    depth, uv, vals = _step_scene()
    guide = np.log(depth)
    guide[30:60, 100:130] = np.log(9.0)
    wts = np.ones_like(vals)
    plain, _ = normalized_blur((H, W), uv, vals, wts, 8.0)
    out, _ = guided_blur_by_depth((H, W), uv, vals, wts, 8.0, guide, 0.1)
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(out[35:55, 105:125], plain[35:55, 105:125], rtol=1e-5)


def test_extreme_guide_values_cost_no_levels_and_change_nothing_near_the_samples():
    """A few guide pixels at ln(1e30) (a degenerate alignment) leave the map where the
    samples' depths are unchanged and fall back to the plain blur themselves."""
    depth, uv, vals = _step_scene()
    wts = np.ones_like(vals)
    guide = np.log(depth)
    ref, _ = guided_blur_by_depth((H, W), uv, vals, wts, 8.0, guide, 0.1)
    guide[0, :3] = np.log(1e30)
    plain, _ = normalized_blur((H, W), uv, vals, wts, 8.0)
    out, _ = guided_blur_by_depth((H, W), uv, vals, wts, 8.0, guide, 0.1)
    np.testing.assert_allclose(out[1:], ref[1:], rtol=1e-5)
    np.testing.assert_allclose(out[0, :3], plain[0, :3], rtol=1e-5)


def test_blur_read_at_points_is_the_full_map_read_there():
    """normalized_blur_at gives what the full map of normalized_blur holds at the pixels
    of the query points (within 5 um on depths of 2-5 m: the full map is float32, 1e-6
    relative), for every
    coarsening factor (sigma 1.5, 5, 9, 30 px: f = 1, 2, 4, 4), for queries anywhere in
    the image (border pixels included), and NaN exactly where the map is NaN (samples
    only in the left half, so the far right has no weight)."""
    from mmfusion.fuse.align import sample_image
    from mmfusion.fuse.spread import normalized_blur_at

    rng = np.random.default_rng(3)
    uv = rng.uniform([0, 0], [W / 2, H], (300, 2))
    vals = rng.uniform(2.0, 5.0, 300)
    wts = rng.uniform(0.1, 1.0, 300)
    q = np.concatenate([rng.uniform([0, 0], [W, H], (2000, 2)),
                        [[0.0, 0.0], [W - 0.01, H - 0.01], [0.0, H - 0.01], [W - 0.01, 0.0]]])
    for sigma in (1.5, 5.0, 9.0, 30.0):
        full, _ = normalized_blur((H, W), uv, vals, wts, sigma)
        ref = sample_image(full, q)
        got = normalized_blur_at((H, W), uv, vals, wts, sigma, q)
        assert np.array_equal(np.isnan(ref), np.isnan(got)), sigma
        assert np.isnan(ref).any() or sigma > 5.0  # the empty right half shows for small sigma
        assert np.nanmax(np.abs(got - ref)) < 5e-6, sigma


def test_mmwave_map_guided_by_depth_keeps_a_pillar_edge_on_a_dense_codebook():
    """Step 4 of the fused fuser on a dense codebook (samples 5.6 px apart, Gaussian 2.8
    px, at 1/BILATERAL_SCALE resolution): a return is blurred over a beam
    spacing, so the plain map is off by more than 0.5 m at 1 px from the step; guided by
    the scene's log-depth every pixel 3 px or more from it (one half-resolution cell
    beyond the one that holds the step) keeps its own side's depth within 5 cm, and a
    NaN guide (the dark) gives the plain spread: smeared as much across the step, and
    beyond 3 Gaussian sigmas of it (9 px), where every sample it weighs lies on one
    surface, within 2 mm of the full-resolution plain spread."""
    from mmfusion.fuse.align import DepthSamples
    from mmfusion.fuse.fused import _mmwave_map

    h, w = 90, 160
    x = np.arange(w)
    depth = (np.where(x < 61, 2.0, 5.0) * np.ones((h, 1))).astype(np.float32)
    vv, uu = np.mgrid[2.8:h:5.6, 2.8:w:5.6]
    uv = np.stack([uu.ravel(), vv.ravel()], 1)
    d = depth[uv[:, 1].astype(int), uv[:, 0].astype(int)].astype(np.float64)
    k = d.size
    smp = DepthSamples(uv, d, d, np.zeros((k, 3)), np.tile([0.0, 0.0, 1.0], (k, 1)), np.ones(k),
                       np.full(k, 2.8), np.arange(k))
    plain, _ = _mmwave_map(smp, (h, w), np.ones(k), 2.8, None, 6, 4e-3)
    by_depth, conf = _mmwave_map(smp, (h, w), np.ones(k), 2.8, None, 6, 4e-3, np.log(depth), 0.1)
    nan = np.full((h, w), np.nan, np.float32)
    dark, _ = _mmwave_map(smp, (h, w), np.ones(k), 2.8, None, 6, 4e-3, nan, 0.1)
    assert np.max(np.abs(plain - depth)[:, [59, 61]]) > 0.5
    far = np.abs(x - 60.5) >= 3
    assert np.max(np.abs(by_depth - depth)[:, far]) < 0.05
    assert np.all((conf > 0) & (conf <= 1))
    one_side = np.abs(x - 60.5) >= 9
    assert np.max(np.abs(dark - plain)[:, one_side]) < 0.002
    assert np.max(np.abs(dark - depth)[:, [59, 61]]) > 0.5


def test_nearest_sample_map_is_the_voronoi_of_the_samples():
    """Against the brute-force nearest sample (pixel centres, Euclidean): the same value
    on at least 90 % of the pixels at full resolution and 80 % at half (only cell borders
    differ), and every pixel holds some sample's value."""
    from mmfusion.fuse.spread import nearest_sample_map

    rng = np.random.default_rng(5)
    h, w = 72, 128
    uv = rng.uniform([0, 0], [w, h], (60, 2))
    vals = rng.uniform(1.0, 6.0, 60).astype(np.float32)
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    truth = vals[np.argmin((xx[..., None] - uv[:, 0]) ** 2 + (yy[..., None] - uv[:, 1]) ** 2, axis=-1)]
    for scale, share in ((1, 0.9), (2, 0.8)):
        got = nearest_sample_map((h, w), uv, vals, scale)
        assert got.shape == (h, w)
        assert np.mean(got == truth) >= share
        assert np.all(np.isin(got, vals))
    assert np.all(np.isnan(nearest_sample_map((h, w), uv[:0], vals[:0])))


def test_dark_mmwave_map_guided_by_the_nearest_return_keeps_to_one_surface():
    """In the dark (no image guide) a box at 2 m before a wall at 5 m, beams 20 px apart
    (the step between two columns of them): the plain spread blends the two into depths
    that are neither (over 20 % of the pixels within a beam spacing of the step more than
    10 % off both surfaces); guided by the nearest return each pixel more than two
    half-resolution cells (2 BILATERAL_SCALE px) from the border of the beams' cells keeps
    to one surface (none of them is neither), and away from the step both maps agree
    within 1 mm."""
    from mmfusion.fuse.align import DepthSamples
    from mmfusion.fuse.fused import BILATERAL_SCALE, _mmwave_map

    h, w = 100, 200
    x = np.arange(w)
    depth = (np.where(x < 100, 2.0, 5.0) * np.ones((h, 1))).astype(np.float32)
    vv, uu = np.mgrid[10:h:20, 10:w:20]
    uv = np.stack([uu.ravel() + 0.5, vv.ravel() + 0.5], 1).astype(np.float64)
    d = depth[vv.ravel(), uu.ravel()].astype(np.float64)
    k = d.size
    smp = DepthSamples(uv, d, d, np.zeros((k, 3)), np.tile([0.0, 0.0, 1.0], (k, 1)), np.ones(k),
                       np.full(k, 10.0), np.arange(k))
    dark = np.ones((h, w), bool)
    plain, _ = _mmwave_map(smp, (h, w), np.ones(k), 10.0, None, 10, 4e-3)
    kept, _ = _mmwave_map(smp, (h, w), np.ones(k), 10.0, None, 10, 4e-3, None, 0.1, dark)

    def neither(m):
        return (np.abs(m / 2.0 - 1) > 0.1) & (np.abs(m / 5.0 - 1) > 0.1)

    near_step = np.abs(x - 99.5) <= 20
    assert np.mean(neither(plain)[:, near_step]) > 0.2
    off_border = np.abs(x - 99.5) > 2 * BILATERAL_SCALE
    assert np.mean(neither(plain)[:, near_step & off_border]) > 0.2
    assert not np.any(neither(kept)[:, off_border])
    far = np.abs(x - 99.5) >= 60
    assert np.max(np.abs(kept - plain)[:, far]) < 1e-3

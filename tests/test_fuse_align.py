"""Alignment of per-beam ranges to image depth samples (mmfusion.fuse.align)."""

from __future__ import annotations

import numpy as np
import pytest

from mmfusion import api
from mmfusion.errors import InputError
from mmfusion.fuse.align import align_ranges, beam_confidence, samples_from_ranges
from mmfusion.metrics import abs_rel
from mmfusion.world.camera import Camera


def _wall_ranges(dirs, offset, z_wall):
    """Closed form: range from o along u to the plane z = z_wall is (z_wall - o_z) / u_z."""
    return (z_wall - offset[2]) / dirs[:, 2]


@pytest.mark.parametrize("model,dist", [("PINHOLE", ()), ("OPENCV", (-0.1, 0.02, 0.001, -0.002))])
def test_wall_with_offset_closed_form(model, dist):
    cam = Camera.from_fov(90.0, 16 / 9, 320, 180, model, dist)
    offset = np.array([0.12, -0.05, 0.03])
    rng = np.random.default_rng(1)
    dirs = cam.rays(rng.uniform([20, 20], [300, 160], size=(200, 2)))
    z = 4.0
    rho = _wall_ranges(dirs, offset, z)
    smp = align_ranges(rho, dirs, offset, cam)
    assert smp.k == 200
    np.testing.assert_allclose(smp.depth_m, z, atol=1e-9)  # every point on the wall
    # the image point is where the camera sees the wall point o + rho u (independent
    # re-derivation: pinhole plus the OpenCV distortion polynomial)
    p = offset + rho[:, None] * dirs
    x, y = p[:, 0] / p[:, 2], p[:, 1] / p[:, 2]
    if model == "OPENCV":
        k1, k2, p1, p2 = dist
        r2 = x * x + y * y
        rad = 1 + k1 * r2 + k2 * r2 * r2
        x, y = (x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
                y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)
    fx, fy, cx, cy = cam.params[:4]
    np.testing.assert_allclose(smp.uv[:, 0], fx * x + cx, atol=1e-6)
    np.testing.assert_allclose(smp.uv[:, 1], fy * y + cy, atol=1e-6)
    # the offset moves the samples off the beams' own image points by the parallax
    shift = np.linalg.norm(smp.uv - cam.project(dirs), axis=1)
    assert np.all(shift > 1.0)


def test_missing_beams_and_bad_inputs():
    cam = Camera.from_fov(90.0, 16 / 9, 160, 90)
    dirs = cam.rays(np.array([[80.0, 45.0], [10.0, 10.0], [150.0, 80.0]]))
    smp = align_ranges(np.array([2.0, np.nan, 3.0]), dirs, np.zeros(3), cam)
    assert smp.beam.tolist() == [0, 2]
    with pytest.raises(InputError, match="beams.directions"):
        align_ranges(np.ones(3), np.where(np.eye(3) > 0, np.nan, dirs), np.zeros(3), cam)
    with pytest.raises(InputError, match="ranges.range_m"):
        align_ranges(np.ones(2), dirs, np.zeros(3), cam)
    # the returns' powers follow the beams kept, and a subset keeps its share
    power = np.array([1e-9, 2e-9, 3e-9])
    smp = align_ranges(np.array([2.0, np.nan, 3.0]), dirs, np.zeros(3), cam, None, power)
    assert smp.strength_w.tolist() == [1e-9, 3e-9]
    assert smp.subset(np.array([False, True])).strength_w.tolist() == [3e-9]
    with pytest.raises(InputError, match="ranges.strength"):
        align_ranges(np.ones(3), dirs, np.zeros(3), cam, None, power[:2])


def test_confidence_margin_and_spread():
    c = beam_confidence(np.array([1.0, 10.0, 100.0, 100.0, np.nan]), 1.0,
                        np.array([0.0, 0.0, 0.0, 0.5, 0.0]), 5)
    np.testing.assert_allclose(c, [0.0, 0.5, 1.0, 0.5, 0.0])


@pytest.fixture(scope="module")
def codebook_runs():
    sets = ["camera.width=320", "camera.height=180", "codebook.oversampling_h=1",
            "codebook.oversampling_v=1", "array.offset_m=[0.04,0.02,0.0]"]
    return {cb: api.run("two-walls", codebook=cb, sets=sets) for cb in ("rectangular", "dft")}


def test_dft_aligned_within_margin_of_rectangular(codebook_runs):
    """Fig. BF_codebook_mismatch: DFT beams fall off the camera grid; aligned as samples
    and spread on the image, their map scores within 0.03 AbsRel of the rectangular one."""
    from mmfusion.fuse.fused import fuse_depth
    from mmfusion.fusion_types import FusionInputs

    scores = {}
    for cb, r in codebook_runs.items():
        smp = samples_from_ranges(r.ranges, r.beams, r.setup.array_offset_m, r.setup.camera,
                                  r.setup.array, r.config["radio"]["carrier_hz"])
        assert smp.k > (0.95 if cb == "rectangular" else 0.85) * r.beams.m  # DFT corners fall off
        inp = FusionInputs(r.depth_px, np.isfinite(r.depth_px).astype(np.float32),
                           samples=smp, camera=r.setup.camera)
        scores[cb] = abs_rel(fuse_depth(inp).fused.depth, r.gt.depth_m)
    assert not codebook_runs["dft"].beams.on_image_grid
    assert scores["dft"] <= scores["rectangular"] + 0.03, scores

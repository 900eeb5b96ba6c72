"""RGB rendering (mmfusion.vision.render): geometry against the ground truth, glass,
lights on/off, determinism, every shipped scene, the disk cache and the CLI."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from mmfusion.errors import InputError
from mmfusion.vision.camera_model import luminance, srgb_decode
from mmfusion.vision.render import RenderSettings, render_cached, render_scene
from mmfusion.world.camera import Camera
from mmfusion.world.ground_truth import render_ground_truth
from mmfusion.world.scene import parse_scene

BLACK = {"color": [0.0, 0.0, 0.0], "texture": "none", "roughness": 1.0}
WHITE = {"color": [0.9, 0.9, 0.9], "texture": "none", "roughness": 1.0}
PATCHES = [(x, z) for x in (-2.4, 0.0, 2.4) for z in (-1.1, 0.0, 1.1)]


def _patch_scene():
    """A black wall 3 m ahead (world +y) with nine 0.3 m white squares, under a sky."""
    objs = [{"kind": "rectangle", "material": "concrete", "label": "wall", "size": [20.0, 20.0],
             "center": [0.0, 3.0, 0.0], "appearance": BLACK}]
    for x, z in PATCHES:
        objs.append({"kind": "rectangle", "material": "concrete", "label": "patch",
                     "size": [0.3, 0.3], "center": [x, 2.99, z], "appearance": WHITE})
    return parse_scene({"name": "patches", "objects": objs,
                        "lights": [{"kind": "sky", "radiance": 1.0}]})


def _coverage(scene, fov, size, model, dist, factor=4):
    """``[H, W]`` fraction of each pixel covered by a patch: the ground truth of a camera
    ``factor`` times finer (same field of view and distortion), averaged in blocks."""
    w, h = size
    fine = Camera.from_fov(fov, 16 / 9, w * factor, h * factor, model, dist)
    gt = render_ground_truth(scene.geometry(), fine, [0.0, 0.0, 0.0])
    patch = np.isin(gt.object_id, [i for i, o in enumerate(scene.objects) if o.label == "patch"])
    return patch.reshape(h, factor, w, factor).mean(axis=(1, 3))


def _centroids(img: np.ndarray, n: int) -> np.ndarray:
    """Centroids (u, v) [px] of the n bright blobs of ``img`` (pixel centres at i + 0.5),
    sorted by position. Each blob is weighted by (img - b) / (w - b) in 0..1, with b the
    median of the ring around it (the wall's own reflection varies over the image) and w
    the median of its inner pixels: the covered fraction of each pixel."""
    mask = (img > 0.5 * (img.max() + np.median(img))).astype(np.uint8)
    count, lab = cv2.connectedComponents(mask)
    assert count - 1 == n
    vv, uu = np.mgrid[: img.shape[0], : img.shape[1]] + 0.5
    out = []
    for k in range(1, count):
        blob = (lab == k).astype(np.uint8)
        grown = cv2.dilate(blob, np.ones((3, 3), np.uint8)) > 0
        ring = (cv2.dilate(blob, np.ones((7, 7), np.uint8)) > 0) & ~(
            cv2.dilate(blob, np.ones((5, 5), np.uint8)) > 0)
        inner = cv2.erode(blob, np.ones((3, 3), np.uint8)) > 0
        inner = inner if inner.any() else blob > 0
        b, w = np.median(img[ring]), np.median(img[inner])
        wk = np.where(grown, np.clip((img - b) / (w - b), 0.0, 1.0), 0.0)
        out.append([(wk * uu).sum() / wk.sum(), (wk * vv).sum() / wk.sum()])
    return np.array(sorted(out, key=lambda c: (round(c[0] / 16), c[1])))


@pytest.mark.parametrize("model,dist", [("PINHOLE", ()), ("OPENCV", (-0.2, 0.03, 0.0, 0.0))])
def test_image_aligns_with_the_ground_truth(model, dist):
    """Each white square lands where the ground truth (exact ray casting, 4x finer) puts
    it, to 0.1 px, with and without lens distortion; the squares have the radiance a
    white surface has under a uniform sky."""
    scene = _patch_scene()
    cam = Camera.from_fov(100.0, 16 / 9, 192, 108, model, dist)
    r = render_scene(scene, cam, RenderSettings(spp=64, seed=0))
    lum = luminance(r.radiance)
    coverage = _coverage(scene, 100.0, (192, 108), model, dist)
    white = np.median(lum[coverage == 1.0])
    # albedo 0.9 under a sky of 1 nit, plus the specular coat's reflection of the sky
    # (F0 = 4 %); a passive surface under a uniform sky never exceeds the sky (furnace test)
    assert 0.85 < white < 1.0
    got = _centroids(lum, len(PATCHES))
    want = _centroids(coverage, len(PATCHES))
    assert np.abs(got - want).max() < 0.1  # Monte Carlo noise: 0.06 px at 256 spp


def test_distortion_moves_the_image():
    """The distorted render differs from the pinhole one where the model says: the
    corner squares move by pixels (so the alignment test above can fail)."""
    scene = _patch_scene()
    pin = _centroids(_coverage(scene, 100.0, (192, 108), "PINHOLE", ()), len(PATCHES))
    dis = _centroids(_coverage(scene, 100.0, (192, 108), "OPENCV", (-0.2, 0.03, 0.0, 0.0)), len(PATCHES))
    assert np.abs(pin - dis).max() > 2.0


def _glass_scene(pane: bool, wall_color, lights):
    objs = [{"kind": "rectangle", "material": "concrete", "label": "wall", "size": [20.0, 20.0],
             "center": [0.0, 4.0, 0.0], "appearance": {"color": wall_color, "texture": "none",
                                                      "roughness": 1.0}}]
    if pane:
        objs.append({"kind": "rectangle", "material": "glass", "label": "glass", "size": [8.0, 8.0],
                     "center": [0.0, 2.0, 0.0]})
    return parse_scene({"name": "pane", "objects": objs, "lights": lights})


def test_glass_is_see_through():
    """A red wall behind a clear pane stays red and keeps most of its radiance."""
    sky = [{"kind": "sky", "radiance": 1.0}]
    cam = Camera.from_fov(60.0, 16 / 9, 48, 27)
    s = RenderSettings(spp=16, seed=0)
    red = [0.8, 0.05, 0.05]
    with_pane = render_scene(_glass_scene(True, red, sky), cam, s).radiance[9:18, 18:30].mean((0, 1))
    without = render_scene(_glass_scene(False, red, sky), cam, s).radiance[9:18, 18:30].mean((0, 1))
    # the slab passes T = 1 - 2 R0 / (1 + R0) = 92.3 % times the red tint (0.90) of the
    # default glass; the wall behind is also lit through the pane, so a bit less again
    t = (1 - 2 * 0.04 / 1.04) * 0.90
    assert 0.75 * t * without[0] < with_pane[0] < 1.02 * t * without[0]
    assert with_pane[0] > 3 * with_pane[1]


def test_glass_reflects_a_faint_image_of_a_light():
    """A light behind the camera appears in the pane with the thin-slab reflectance
    R = 2 R0 / (1 + R0), R0 = ((n - 1) / (n + 1))^2 = 0.04 for n = 1.5 at normal
    incidence: 7.7 % of its radiance (the wall behind the pane is black)."""
    lights = [{"kind": "window", "center": [0.0, -1.0, 0.0], "size": [1.2, 1.2], "radiance": 100.0}]
    cam = Camera.from_fov(60.0, 16 / 9, 48, 27)
    s = RenderSettings(spp=32, seed=0)
    black = [0.0, 0.0, 0.0]
    with_pane = luminance(render_scene(_glass_scene(True, black, lights), cam, s).radiance)
    without = luminance(render_scene(_glass_scene(False, black, lights), cam, s).radiance)
    r0 = (0.5 / 2.5) ** 2
    want = 100.0 * 2 * r0 / (1 + r0)
    centre = (with_pane - without)[12:15, 22:26].mean()
    assert centre == pytest.approx(want, rel=0.1)
    assert without[12:15, 22:26].mean() < 0.05 * want  # no reflection without the pane


@pytest.fixture(scope="module")
def conference_on_off():
    from mmfusion.api import load_scene

    scene, _ = load_scene("conference-room")
    cam = Camera.from_fov(100.0, 16 / 9, 64, 36)
    return {(lights, seed): render_scene(scene, cam, RenderSettings(lights=lights, spp=4, seed=seed))
            for lights in ("on", "off") for seed in (0, 1)}


def test_lights_off_is_dark_and_noisy(conference_on_off):
    on, off = conference_on_off[("on", 0)], conference_on_off[("off", 0)]
    lin = {k: luminance(srgb_decode(r.rgb / 255.0)).mean() for k, r in (("on", on), ("off", off))}
    luma = {k: luminance(r.rgb.astype(float)).mean() for k, r in (("on", on), ("off", off))}
    assert lin["off"] < 0.15 * lin["on"]
    assert luma["off"] < 0.15 * luma["on"]
    assert luma["off"] > 1.0  # not black
    assert off.meta["gain"] == 16.0  # the gain cap is reached
    # noise between two seeds, relative to the signal, is larger in the dark
    rel = {}
    for k in ("on", "off"):
        a, b = (conference_on_off[(k, s)].rgb.astype(float) for s in (0, 1))
        rel[k] = np.std(a - b) / max(a.mean(), 1e-9)
    assert rel["off"] > 1.5 * rel["on"]
    assert np.std(off.rgb.astype(float) - conference_on_off[("off", 1)].rgb) > 2.0  # not clean


def test_same_seed_same_image(conference_on_off):
    from mmfusion.api import load_scene

    scene, _ = load_scene("conference-room")
    cam = Camera.from_fov(100.0, 16 / 9, 64, 36)
    again = render_scene(scene, cam, RenderSettings(lights="on", spp=4, seed=0))
    first = conference_on_off[("on", 0)]
    np.testing.assert_array_equal(again.rgb, first.rgb)
    np.testing.assert_array_equal(again.radiance, first.radiance)
    assert not np.array_equal(first.rgb, conference_on_off[("on", 1)].rgb)


def test_every_shipped_scene_renders():
    from mmfusion.api import load_scene
    from mmfusion.datasets import list_scenes

    cam = Camera.from_fov(100.0, 16 / 9, 32, 18)
    for name, _ in list_scenes():
        scene, _ = load_scene(name)
        r = render_scene(scene, cam, RenderSettings(spp=2, seed=0))
        assert r.rgb.shape == (18, 32, 3) and r.rgb.dtype == np.uint8, name
        assert r.radiance.dtype == np.float32 and np.all(np.isfinite(r.radiance)), name
        assert r.rgb.mean() > 5.0, name  # lit (default panels where the file has no lights)


def test_variant_is_restored_and_sionna_does_not_break_it():
    """The renderer sets its Mitsuba variant and restores the caller's, and gives the same
    image before and after Sionna RT has loaded a scene in its own (polarized) variant
    (a render in a fresh process leaves Sionna its variant: test_render_first_then_sionna)."""
    import mitsuba as mi
    import sionna.rt

    from mmfusion.api import load_scene

    scene, _ = load_scene("one-wall")
    cam = Camera.from_fov(100.0, 16 / 9, 16, 9)
    first = render_scene(scene, cam, RenderSettings(spp=1))
    sionna.rt.load_scene()
    variant = mi.variant()
    assert "polarized" in variant
    again = render_scene(scene, cam, RenderSettings(spp=1))
    assert mi.variant() == variant
    np.testing.assert_array_equal(first.rgb, again.rgb)
    sionna.rt.load_scene()  # Sionna still works after a render


def test_render_first_then_sionna():
    """In a fresh process, a render before Sionna's import still leaves Sionna its own
    polarized variant (Mitsuba cannot unset a variant, so the renderer lets Sionna pick)."""
    import subprocess
    import sys

    code = ("import mitsuba as mi\n"
            "from mmfusion.api import load_scene\n"
            "from mmfusion.vision.render import RenderSettings, render_scene\n"
            "from mmfusion.world.camera import Camera\n"
            "cam = Camera.from_fov(90.0, 1.0, 8, 8)\n"
            "render_scene(load_scene('one-wall')[0], cam, RenderSettings(spp=1))\n"
            "import sionna.rt\n"
            "print(mi.variant())\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                         check=False)
    assert res.returncode == 0, res.stderr
    assert "polarized" in res.stdout.strip().splitlines()[-1]


def test_cache_renders_once_per_key(tmp_path, monkeypatch):
    import mmfusion.vision.render as render_mod
    from mmfusion.api import load_scene

    scene, _ = load_scene("one-wall")
    cam = Camera.from_fov(100.0, 16 / 9, 16, 9)
    s = RenderSettings(spp=1, seed=3)
    first = render_cached(scene, cam, s, tmp_path)
    assert first.meta["cached"] is False

    def boom(*a, **k):
        raise AssertionError("rendered again")

    monkeypatch.setattr(render_mod, "render_scene", boom)
    second = render_cached(scene, cam, s, tmp_path)
    assert second.meta["cached"] is True
    np.testing.assert_array_equal(second.rgb, first.rgb)
    np.testing.assert_array_equal(second.radiance, first.radiance)
    monkeypatch.undo()
    for changed in (RenderSettings(spp=1, seed=3, lights="off"), RenderSettings(spp=2, seed=3)):
        assert render_cached(scene, cam, changed, tmp_path).meta["cached"] is False
    moved, _ = load_scene("one-wall", {"distance_m": 5.0})
    assert render_cached(moved, cam, s, tmp_path).meta["cached"] is False
    assert render_cached(scene, Camera.from_fov(90.0, 16 / 9, 16, 9), s, tmp_path).meta["cached"] is False
    assert len(list(tmp_path.glob("render-*.npz"))) == 5
    assert not list(tmp_path.glob(".*tmp"))


@pytest.mark.parametrize("bad", [{"lights": "dim"}, {"spp": 0}, {"seed": -1}, {"max_depth": 0},
                                 {"variant": "scalar_rgb"}])
def test_bad_settings(bad):
    with pytest.raises(InputError):
        RenderSettings(**bad)


@pytest.mark.parametrize("objects,lights,field", [
    ({"appearance": {"color": [1.2, 0, 0]}}, None, "appearance.color"),
    ({"appearance": {"texture": "marble"}}, None, "appearance.texture"),
    ({"appearance": {"shine": 1}}, None, "appearance.shine"),
    ({}, [{"kind": "laser"}], "lights[0].kind"),
    ({}, [{"kind": "panel"}], "lights[0].center"),
    ({}, [{"kind": "panel", "center": [0, 0, 3], "radiance": 1.0, "flux_lm": 3.0}], "flux_lm"),
])
def test_bad_appearance_and_lights(objects, lights, field):
    doc = {"name": "x", "objects": [{"kind": "rectangle", "material": "wood", "size": [1.0, 1.0],
                                     **objects}]}
    if lights is not None:
        doc["lights"] = lights
    with pytest.raises(InputError, match=field.replace("[", r"\[").replace("]", r"\]")):
        parse_scene(doc)


def test_default_appearance_follows_the_radio_material():
    scene = parse_scene({"name": "x", "objects": [
        {"kind": "rectangle", "material": m, "size": [1.0, 1.0]} for m in ("wood", "glass", "metal")]})
    assert [o.appearance.texture for o in scene.objects] == ["wood", "none", "none"]
    assert [o.appearance.surface for o in scene.objects] == ["opaque", "glass", "metal"]
    assert scene.lights is None


def test_cli_writes_image_and_depth(cli, tmp_path):
    """Default size 640 x 360; depth_gt.png (mm) and .npy (m) of the same camera."""
    out = tmp_path / "r"
    res = cli(["render", "one-wall", "--out", out, "--spp", "1", "--lights", "off", "--quiet"])
    assert res.returncode == 0, res.stderr
    rgb = cv2.imread(str(out / "rgb.png"), cv2.IMREAD_UNCHANGED)
    assert rgb.shape == (360, 640, 3) and rgb.dtype == np.uint8
    depth = np.load(out / "depth_gt.npy")
    mm = cv2.imread(str(out / "depth_gt.png"), cv2.IMREAD_UNCHANGED)
    assert depth.dtype == np.float32 and mm.dtype == np.uint16 and depth.shape == (360, 640)
    np.testing.assert_allclose(mm[depth > 0] / 1000.0, depth[depth > 0], atol=5e-4)
    assert np.nanmin(depth) == pytest.approx(7.0, abs=1e-4)  # the wall, 7 m ahead
    meta = json.loads((out / "render.json").read_text())
    assert meta["lights"] == "off" and meta["spp"] == 1 and meta["width"] == 640


@pytest.mark.parametrize("args", [["--lights", "dim"], ["--spp", "0"], ["--spp", "x"], ["--seed", "-2"],
                                  ["--set", "render.max_depth=0"]])
def test_cli_bad_input(cli, tmp_path, args):
    out = tmp_path / "r"
    res = cli(["render", "one-wall", "--out", out, *args])
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and "error" in res.stderr
    assert not out.exists() and not list(tmp_path.iterdir())


def test_a_seed_beyond_32_bits_renders():
    """Seeds are 64-bit (``run.seed``); Mitsuba's sampler takes the low 32 bits, so seed
    2^32 renders the radiance of seed 0 (the sensor noise follows the full seed)."""
    from mmfusion.api import load_scene

    scene, _ = load_scene("two-walls")
    cam = Camera.from_fov(100.0, 16 / 9, 32, 18)
    big = render_scene(scene, cam, RenderSettings(spp=2, seed=2**32))
    zero = render_scene(scene, cam, RenderSettings(spp=2, seed=0))
    np.testing.assert_array_equal(big.radiance, zero.radiance)

"""Camera images of a scene: Mitsuba 3 path tracing, then the camera model.

>>> from mmfusion.api import load_scene
>>> from mmfusion.world.camera import Camera
>>> from mmfusion.vision.render import RenderSettings, render_scene
>>> scene, _ = load_scene("conference-room")
>>> cam = Camera.from_fov(100.0, 16 / 9, 64, 36)
>>> r = render_scene(scene, cam, RenderSettings(lights="on", spp=4, seed=0))
>>> r.rgb.shape, r.rgb.dtype, r.radiance.dtype
((36, 64, 3), dtype('uint8'), dtype('float32'))

Geometry: the image is taken from the camera centre with the camera's own pycolmap
intrinsics, exactly as :func:`mmfusion.world.ground_truth.render_ground_truth` casts its
rays. A centred, square-pixel pinhole camera is rendered directly (pixel (i, j) of both
images is the same ray); any other camera (lens distortion, an off-centre principal point,
f_x != f_y) is rendered as a square-pixel pinhole image that covers all its pixel rays,
then resampled along ``camera.pixel_rays()`` (``cv2.remap``, bilinear). Radiance is in
cd/m^2 (:mod:`mmfusion.world.appearance`); :mod:`mmfusion.vision.camera_model` turns it
into the 8-bit sRGB image.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from mmfusion.errors import InputError
from mmfusion.vision.camera_model import SensorModel, expose

LIGHTS_MODES: tuple[str, ...] = ("on", "off")
VARIANTS: tuple[str, ...] = ("llvm_ad_rgb",)
CACHE_VERSION = 1
"""Bumped whenever the renderer's output for the same key changes."""
MAX_PROXY_PIXELS_FACTOR = 16
"""A distorted camera's pinhole proxy image holds at most this many times its pixels."""
MIN_RAY_Z = 0.05
"""Pixel rays closer to the image plane than this (over ~87 deg off-axis) cannot be
covered by a pinhole proxy."""


@dataclass(frozen=True)
class RenderSettings:
    """How to render.

    Attributes:
        lights: ``on`` or ``off`` (switchable lights dimmed to their ``off_fraction``).
        spp: samples per pixel (> 0).
        seed: seeds Mitsuba's sampler (which takes 32 bits: seed mod 2^32) and the sensor noise.
        max_depth: longest light path in segments (>= 1, -1 = unlimited): 2 = direct
            light only, 4 (default) = up to two indirect bounces.
        variant: Mitsuba variant (``llvm_ad_rgb``: JIT-compiled, all CPU cores).
        sensor: the camera model (:class:`mmfusion.vision.camera_model.SensorModel`).
    """

    lights: str = "on"
    spp: int = 32
    seed: int = 0
    max_depth: int = 4
    variant: str = "llvm_ad_rgb"
    sensor: SensorModel = field(default_factory=SensorModel)

    def __post_init__(self):
        if self.lights not in LIGHTS_MODES:
            raise InputError("render.lights",
                             f"must be one of {', '.join(LIGHTS_MODES)}, got {self.lights!r}")
        for key, lo in (("spp", 1), ("seed", 0)):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise InputError(f"render.{key}", f"must be an integer >= {lo}, got {v!r}")
        md = self.max_depth
        if isinstance(md, bool) or not isinstance(md, (int, np.integer)) or (md < 1 and md != -1):
            raise InputError("render.max_depth", f"must be an integer >= 1 or -1 (unlimited), got {md!r}")
        if self.variant not in VARIANTS:
            raise InputError("render.variant", f"must be one of {', '.join(VARIANTS)}, got {self.variant!r}")
        if not isinstance(self.sensor, SensorModel):
            raise InputError("render.sensor", "must be a mmfusion.vision.camera_model.SensorModel")

    @classmethod
    def from_config(cls, table: dict, **overrides) -> RenderSettings:
        """From a resolved ``[render]`` config table (spp, lights, max_depth, vignetting)."""
        t = {**table, **overrides}
        sensor = SensorModel(vignetting=bool(t.get("vignetting", False)))
        return cls(lights=t.get("lights", "on"), spp=t.get("spp", 32), seed=t.get("seed", 0),
                   max_depth=t.get("max_depth", 4), sensor=sensor)


@dataclass(frozen=True, eq=False)
class Render:
    """A rendered camera image.

    Attributes:
        rgb: ``[H, W, 3] uint8`` sRGB image after the camera model.
        radiance: ``[H, W, 3] float32`` linear RGB radiance before it [cd/m^2].
        meta: exposure_s, gain, metered_nits, mean_electrons, spp, seed, lights,
            variant, max_depth, proxy (rendered size), render_s (path tracing), total_s.
    """

    rgb: np.ndarray
    radiance: np.ndarray
    meta: dict


@dataclass(frozen=True)
class _Proxy:
    width: int
    height: int
    focal_px: float
    maps: tuple[np.ndarray, np.ndarray] | None  # cv2.remap (map_x, map_y); None: identity


def _proxy(camera) -> _Proxy:
    """The pinhole image to render for ``camera`` and how to resample it."""
    fx, fy, cx, cy = camera.params[:4]
    w, h = camera.width, camera.height
    if (not camera.is_distorted and abs(fx - fy) <= 1e-9 * fx
            and abs(cx - w / 2) <= 1e-9 * w and abs(cy - h / 2) <= 1e-9 * h):
        return _Proxy(w, h, float(fx), None)
    rays = camera.pixel_rays()
    if float(rays[..., 2].min()) < MIN_RAY_Z:
        raise InputError("camera", "pixel rays reach beyond ~87 deg off-axis; "
                         "a pinhole proxy cannot cover them")
    a, b = rays[..., 0] / rays[..., 2], rays[..., 1] / rays[..., 2]
    f = float(max(fx, fy))
    margin = 2.0
    wp, hp = (2 * math.ceil(float(np.abs(a).max()) * f + margin),
              2 * math.ceil(float(np.abs(b).max()) * f + margin))
    if wp * hp > MAX_PROXY_PIXELS_FACTOR * w * h:
        s = math.sqrt(MAX_PROXY_PIXELS_FACTOR * w * h / (wp * hp))
        f *= s
        wp, hp = (2 * math.ceil(float(np.abs(a).max()) * f + margin),
                  2 * math.ceil(float(np.abs(b).max()) * f + margin))
    map_x = (wp / 2 + f * a - 0.5).astype(np.float32)
    map_y = (hp / 2 + f * b - 0.5).astype(np.float32)
    return _Proxy(wp, hp, f, (map_x, map_y))


def _sensor_dict(mi, proxy: _Proxy, spp: int) -> dict:
    fov = math.degrees(2 * math.atan(proxy.width / 2 / proxy.focal_px))
    return {
        "type": "perspective", "fov": fov, "fov_axis": "x",
        "near_clip": 1e-3, "far_clip": 1e5,
        "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 0], target=[0, 0, 1], up=[0, -1, 0]),
        "film": {"type": "hdrfilm", "width": proxy.width, "height": proxy.height,
                 "rfilter": {"type": "box"}, "pixel_format": "rgb"},
        "sampler": {"type": "independent", "sample_count": int(spp)},
    }


def render_radiance(scene, camera, settings: RenderSettings) -> tuple[np.ndarray, dict]:
    """``[H, W, 3] float32`` linear radiance [cd/m^2] seen by ``camera`` and timing meta."""
    import cv2

    from mmfusion.vision.mitsuba_scene import build_scene, variant

    proxy = _proxy(camera)
    t0 = time.perf_counter()
    with variant(settings.variant) as mi:
        mscene = build_scene(mi, scene, _sensor_dict(mi, proxy, settings.spp),
                             settings.lights == "on", settings.max_depth)
        t1 = time.perf_counter()
        img = np.array(mi.render(mscene, spp=int(settings.spp), seed=int(settings.seed) % 2**32),
                       dtype=np.float32)[..., :3]
        t2 = time.perf_counter()
    if proxy.maps is not None:
        img = cv2.remap(img, proxy.maps[0], proxy.maps[1], cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_REPLICATE)
    img = np.nan_to_num(img, nan=0.0, posinf=0.0, neginf=0.0)
    meta = {"build_s": t1 - t0, "render_s": t2 - t1, "proxy": [proxy.width, proxy.height]}
    return np.ascontiguousarray(img, dtype=np.float32), meta


def render_scene(scene, camera, settings: RenderSettings | None = None, array_offset_m=None) -> Render:
    """Render the camera image of ``scene`` (a :class:`mmfusion.world.scene.Scene`).

    Args:
        scene: the scene (objects with appearance, ``[[lights]]`` or default panels).
        camera: :class:`mmfusion.world.camera.Camera` (pinhole or OPENCV).
        settings: :class:`RenderSettings` (default: lights on, 32 spp, seed 0).
        array_offset_m: the array reference point [m], camera frame; recorded in meta
            only (the image is taken from the camera centre, as the ground truth is).
    Returns:
        :class:`Render` with ``rgb [H, W, 3] uint8``, ``radiance [H, W, 3] float32``, meta.
    """
    settings = RenderSettings() if settings is None else settings
    t0 = time.perf_counter()
    radiance, meta = render_radiance(scene, camera, settings)
    rays = camera.pixel_rays() if settings.sensor.vignetting else None
    rgb, cam_meta = expose(radiance, settings.sensor, settings.seed, rays)
    import mitsuba as mi

    meta.update(cam_meta)
    meta.update(spp=int(settings.spp), seed=int(settings.seed), lights=settings.lights,
                variant=settings.variant, max_depth=int(settings.max_depth),
                width=camera.width, height=camera.height, mitsuba=mi.__version__,
                total_s=time.perf_counter() - t0)
    if array_offset_m is not None:
        meta["array_offset_m"] = [float(v) for v in np.asarray(array_offset_m, float).reshape(3)]
    return Render(rgb, radiance, meta)


# --- disk cache --------------------------------------------------------------------------
def _digest(a) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def render_key(scene, camera, settings: RenderSettings, array_offset_m=None) -> str:
    """sha256 of everything the image depends on: objects (geometry, material,
    appearance), lights (as rendered, defaults included), device pose, camera
    intrinsics/distortion/size, array offset, render and sensor settings, renderer version."""
    import mitsuba as mi

    from mmfusion.vision.mitsuba_scene import appearance_of, scene_lights

    objects = []
    for o in scene.objects:
        objects.append({
            "kind": o.kind, "size": list(o.size), "center": list(o.center),
            "rotation_deg": list(o.rotation_deg), "material": o.material, "label": o.label,
            "scale": list(o.scale), "part": o.part, "appearance": asdict(appearance_of(o)),
            "vertices": None if o.vertices is None else _digest(np.asarray(o.vertices, np.float64)),
            "faces": None if o.faces is None else _digest(np.asarray(o.faces, np.int64)),
        })
    doc = {
        "version": CACHE_VERSION, "mitsuba": mi.__version__,
        "objects": objects,
        "lights": [asdict(light) for light in scene_lights(scene)],
        "device": asdict(scene.device),
        "camera": {"model": camera.model, "width": camera.width, "height": camera.height,
                   "params": list(camera.params)},
        "array_offset_m": None if array_offset_m is None else
        [float(v) for v in np.asarray(array_offset_m, float).reshape(3)],
        "settings": asdict(settings),
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=float).encode()).hexdigest()


def render_cached(scene, camera, settings: RenderSettings | None, cache_dir, array_offset_m=None
                  ) -> Render:
    """:func:`render_scene`, kept on disk as ``cache_dir/render-<key>.npz`` (atomic write).

    A second call with the same :func:`render_key` loads the file and renders nothing
    (``meta["cached"]`` is then True).
    """
    from mmfusion.io.atomic import write_atomic

    settings = RenderSettings() if settings is None else settings
    cache = Path(cache_dir)
    key = render_key(scene, camera, settings, array_offset_m)
    path = cache / f"render-{key}.npz"
    if path.is_file():
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            meta["cached"] = True
            return Render(z["rgb"].copy(), z["radiance"].copy(), meta)
    r = render_scene(scene, camera, settings, array_offset_m)
    cache.mkdir(parents=True, exist_ok=True)
    meta_json = json.dumps({**r.meta, "key": key}, sort_keys=True)
    write_atomic(path, lambda fh: np.savez(fh, rgb=r.rgb, radiance=r.radiance, meta=np.array(meta_json)))
    return Render(r.rgb, r.radiance, {**r.meta, "key": key, "cached": False})

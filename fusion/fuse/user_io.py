"""A user's own frame for ``mmfusion fuse``: the image, the per-beam ranges, the camera.

Ranges file (``.npz``, arrays; docs/fusion.md):

* ``directions`` ``[M, 3]`` beam pointing directions in the camera frame (x right, y down,
  z forward; normalised on load), required;
* ``range_m`` ``[M]`` range of each beam's return from the array reference point [m],
  NaN = no return, required;
* ``strength`` ``[M]`` and ``threshold`` (scalar or ``[M]``): detection power and the
  detection threshold (same units) -> confidence from the margin, and the power a
  pane's normal is taken from (its strongest return; optional; the threshold may be
  left out when ``confidence`` is given);
* ``spread_m`` ``[M]``: range spread of each beam's returns [m] (optional);
* ``confidence`` ``[M]`` in [0, 1]: given directly instead (optional; wins);
* ``array_offset_m`` ``[3]``: the array reference point in the camera frame [m]
  (default 0);
* ``beam_halfwidth_deg``: half-power half-width of the beams [deg] (optional; sets the
  footprint radius on the image);
* ``up`` ``[3]``: world up in the camera frame (minus gravity from the headset's IMU;
  optional; normalised on load): lets the ``fused`` fuser keep only upright panes.

Camera: a COLMAP ``cameras.txt``, or a folder with one (a sparse text or binary
reconstruction), read with pycolmap; its first camera (models PINHOLE, SIMPLE_PINHOLE,
OPENCV) must have the image's size.
"""

from __future__ import annotations

import dataclasses
import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from mmfusion.errors import InputError
from mmfusion.fuse.align import DepthSamples, align_ranges, beam_confidence
from mmfusion.io.intrinsics import colmap_cameras_txt
from mmfusion.world.camera import Camera

RANGES_KEYS = ("directions", "range_m", "strength", "threshold", "spread_m", "confidence",
               "array_offset_m", "beam_halfwidth_deg", "up")


def load_rgb(path: Path) -> np.ndarray:
    """``[H, W, 3] uint8`` RGB of an image file (OpenCV; 8-bit; gray is expanded)."""
    import cv2

    p = Path(path)
    if not p.is_file():
        raise InputError("--rgb", f"no such image file: {p}")
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError("--rgb", f"cannot read {p} as an image")
    if img.dtype != np.uint8:
        raise InputError("--rgb", f"must be an 8-bit image, got {img.dtype}")
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise InputError("--rgb", f"must be a gray, RGB or RGBA image, got shape {img.shape}")
    return np.ascontiguousarray(img[..., 2::-1])  # BGR(A) -> RGB


def is_real_array(a) -> bool:
    """Whether ``a`` is a numpy array of real numbers (integer or floating dtype)."""
    return isinstance(a, np.ndarray) and (np.issubdtype(a.dtype, np.integer)
                                          or np.issubdtype(a.dtype, np.floating))


def load_ranges(path: Path) -> dict:
    """The arrays of a ranges ``.npz``, checked (field names ``ranges.<key>``)."""
    p = Path(path)
    if not p.is_file():
        raise InputError("--ranges", f"no such file: {p}")
    try:
        with np.load(p, allow_pickle=False) as z:
            data = {k: np.asarray(z[k]) for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise InputError("--ranges", f"cannot read {p} as .npz ({exc})") from None
    unknown = set(data) - set(RANGES_KEYS)
    if unknown:
        raise InputError(f"ranges.{sorted(unknown)[0]}", f"unknown array (known: {', '.join(RANGES_KEYS)})")
    for key, a in data.items():
        if not is_real_array(a) or a.size == 0:
            raise InputError(f"ranges.{key}", f"must be a non-empty array of real numbers, got dtype "
                                              f"{a.dtype} and shape {a.shape}")
    for key in ("directions", "range_m"):
        if key not in data:
            raise InputError(f"ranges.{key}", "missing (required)")
    d = data["directions"].astype(np.float64)
    if d.ndim != 2 or d.shape[1] != 3:
        raise InputError("ranges.directions", f"must be [M, 3], got {d.shape}")
    m = d.shape[0]
    if not np.all(np.isfinite(d)):
        raise InputError("ranges.directions", "must be finite (NaN/inf found)")
    if np.any(np.linalg.norm(d, axis=1) < 1e-12):
        raise InputError("ranges.directions", "must be non-zero vectors")
    data["directions"] = d
    for key in ("range_m", "strength", "spread_m", "confidence"):
        if key in data:
            a = data[key].astype(np.float64).reshape(-1) if data[key].ndim <= 1 else data[key]
            if a.shape != (m,):
                raise InputError(f"ranges.{key}",
                                 f"must be [M={m}] like ranges.directions, got {data[key].shape}")
            data[key] = a
    if np.any(np.isinf(data["range_m"])) or np.any(data["range_m"][np.isfinite(data["range_m"])] <= 0):
        raise InputError("ranges.range_m", "must be > 0 [m] or NaN (no return)")
    if "confidence" in data and not np.all((data["confidence"] >= 0) & (data["confidence"] <= 1)):
        raise InputError("ranges.confidence", "must be in [0, 1]")
    if "strength" in data and "threshold" not in data and "confidence" not in data:
        raise InputError("ranges.threshold",
                         "is needed with ranges.strength (unless ranges.confidence is given)")
    if "strength" in data and not np.all(np.isnan(data["strength"]) | (np.isfinite(data["strength"])
                                                                         & (data["strength"] >= 0))):
        raise InputError("ranges.strength", "must be >= 0 [W] or NaN (no return)")
    if "threshold" in data:
        t = data["threshold"].astype(np.float64).reshape(-1)
        if t.size not in (1, m):
            raise InputError("ranges.threshold",
                             f"must be one number or [M={m}], got {data['threshold'].shape}")
        if not np.all(np.isfinite(t) & (t > 0)):
            raise InputError("ranges.threshold", "must be finite and > 0")
        data["threshold"] = t if t.size == m else float(t[0])
    off = data.get("array_offset_m", np.zeros(3)).astype(np.float64).reshape(-1)
    if off.shape != (3,) or not np.all(np.isfinite(off)):
        raise InputError("ranges.array_offset_m", "must be 3 finite numbers [m]")
    data["array_offset_m"] = off
    if "beam_halfwidth_deg" in data:
        hw = float(np.asarray(data["beam_halfwidth_deg"]).reshape(-1)[0])
        if not (np.isfinite(hw) and 0 < hw < 90):
            raise InputError("ranges.beam_halfwidth_deg", "must be in (0, 90) degrees")
        data["beam_halfwidth_deg"] = hw
    if "up" in data:
        up = data["up"].astype(np.float64).reshape(-1)
        if up.shape != (3,) or not np.all(np.isfinite(up)) or np.linalg.norm(up) < 1e-9:
            raise InputError("ranges.up", "must be 3 finite numbers, not all 0 "
                                          "(world up in the camera frame)")
        data["up"] = up / np.linalg.norm(up)
    return data


def samples_from_file(data: dict, camera: Camera) -> DepthSamples:
    """The depth samples of a loaded ranges file on ``camera``'s image."""
    m = data["directions"].shape[0]
    conf = data.get("confidence")
    if conf is None:
        conf = beam_confidence(data.get("strength"), data.get("threshold"), data.get("spread_m"), m)
    smp = align_ranges(data["range_m"], data["directions"], data["array_offset_m"], camera, conf,
                       data.get("strength"))
    if "beam_halfwidth_deg" in data and smp.k:
        r = float(np.mean(camera.focal_px)) * np.tan(np.deg2rad(data["beam_halfwidth_deg"]))
        smp = dataclasses.replace(smp, footprint_px=np.maximum(smp.footprint_px, r))
    return smp


def load_camera(path: Path | None, width: int, height: int, default: Camera) -> Camera:
    """The camera of ``--camera`` (cameras.txt or a reconstruction folder), or ``default``;
    its size must be the image's."""
    import pycolmap

    cam = default
    if path is not None:
        p = Path(path)
        if not p.exists():
            raise InputError("--camera", f"no such file or folder: {p}")
        with tempfile.TemporaryDirectory() as tmp:
            folder = p
            if p.is_file():  # a lone cameras.txt: read it as a text model with no images
                folder = Path(tmp)
                shutil.copy(p, folder / "cameras.txt")
                (folder / "images.txt").write_text("")
                (folder / "points3D.txt").write_text("")
            try:
                rec = pycolmap.Reconstruction(str(folder))
            except Exception as exc:  # pycolmap raises plain RuntimeError / ValueError
                raise InputError("--camera", f"cannot read a COLMAP model from {p} ({exc})") from None
        if not rec.cameras:
            raise InputError("--camera", f"{p} holds no camera")
        cc = rec.cameras[sorted(rec.cameras)[0]]
        cam = camera_from_colmap(cc.model.name, cc.width, cc.height, list(cc.params))
    if (cam.width, cam.height) != (width, height):
        raise InputError("--camera", f"is {cam.width}x{cam.height} but the image is {width}x{height}")
    return cam


def camera_from_colmap(model: str, width: int, height: int, params: list[float]) -> Camera:
    """Our :class:`Camera` from a COLMAP model name, size and parameter vector."""
    if model == "SIMPLE_PINHOLE":
        f, cx, cy = params
        model, params = "PINHOLE", [f, f, cx, cy]
    if model not in ("PINHOLE", "OPENCV"):
        raise InputError("--camera", f"model {model} is not supported (PINHOLE, SIMPLE_PINHOLE, OPENCV)")
    fx, fy, cx, cy = (float(v) for v in params[:4])
    if not all(np.isfinite(v) and v > 0 for v in (fx, fy)):
        raise InputError("--camera", f"focal lengths must be finite and > 0 px, got fx={fx}, fy={fy}")
    if not (0 < cx < width and 0 < cy < height):
        raise InputError("--camera", f"the principal point ({cx}, {cy}) must lie inside the "
                                     f"{width}x{height} image")
    fov = float(np.rad2deg(2 * np.arctan(width / 2 / fx)))
    aspect = float((width / 2 / fx) / (height / 2 / fy))
    return Camera(model, int(width), int(height), tuple(float(v) for v in params), fov, aspect)


def export_inputs(result, folder: Path, beam_halfwidth_deg: float | None = None) -> list[Path]:
    """A simulated run's inputs as a user would have them: ``rgb.png``, ``ranges.npz``,
    ``cameras.txt`` (``folder`` must exist). The confidence is stored as computed by the
    pipeline (margin and spread), and the returns' powers with it (a pane's normal), so
    fusing the files repeats the run's fusion."""
    from mmfusion.fuse.align import beam_halfwidth_rad, samples_from_ranges
    from mmfusion.io.atomic import write_atomic, write_png_rgb8, write_text

    folder = Path(folder)
    smp_all = samples_from_ranges(result.ranges, result.beams, result.setup.array_offset_m,
                                  result.setup.camera)
    conf = np.zeros(result.beams.m)
    conf[smp_all.beam] = smp_all.confidence
    if beam_halfwidth_deg is None:
        beam_halfwidth_deg = float(np.rad2deg(beam_halfwidth_rad(
            result.beams, result.setup.array, result.config["radio"]["carrier_hz"])))
    arrays = {"directions": result.beams.directions, "range_m": result.ranges.range_m,
              "confidence": conf, "array_offset_m": result.setup.array_offset_m,
              **({} if result.ranges.strength is None else {"strength": result.ranges.strength}),
              "beam_halfwidth_deg": np.float64(beam_halfwidth_deg),
              "up": result.scene.device.up_camera}
    out = [write_atomic(folder / "ranges.npz", lambda fh: np.savez(fh, **arrays)),
           write_text(folder / "cameras.txt", colmap_cameras_txt(result.setup.camera))]
    if result.rgb is not None:
        out.append(write_png_rgb8(folder / "rgb.png", result.rgb))
    return out

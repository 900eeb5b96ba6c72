"""Exports of a fused depth map: a COLMAP dense workspace and a PLY point cloud.

COLMAP dense workspace (what ``colmap image_undistorter`` makes and ``patch_match_stereo``
/ ``stereo_fusion`` read)::

    images/<name>                           the image
    sparse/cameras.txt, images.txt, points3D.txt   one camera, one image at the origin
    stereo/depth_maps/<name>.geometric.bin  the depth map in COLMAP's format
    stereo/normal_maps/<name>.geometric.bin its surface normals (camera frame, facing the
                                            camera), 3 channels
    stereo/fusion.cfg, patch-match.cfg      the image list stereo_fusion reads

COLMAP's map format (``src/colmap/mvs/mat.h``, ``Mat<float>::Write``): the ASCII header
``<width>&<height>&<channels>&`` followed by ``width * height * channels`` little-endian
float32 values, channel by channel and in each row by row (element (row, col, channel)
at ``(channel * height + row) * width + col``); 0 means no depth (or no normal). The
image's pose is the identity (camera frame = world frame). COLMAP's dense stages build
each view from the calibration matrix alone, so a camera with lens distortion is
refused (:func:`check_colmap_camera`): undistort the image first (``colmap
image_undistorter``) and fuse on that.

PLY: binary little-endian, one vertex per pixel with a depth (x, y, z float32 in the
camera frame [m], red/green/blue uchar from the image).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mmfusion.io.atomic import write_bytes, write_png_rgb8, write_text
from mmfusion.io.intrinsics import colmap_cameras_txt


def colmap_depth_bytes(depth: np.ndarray) -> bytes:
    """``[H, W]`` depth [m] (NaN = none -> 0) in COLMAP's binary depth-map format."""
    return colmap_map_bytes(np.asarray(depth)[..., None])


def colmap_map_bytes(values: np.ndarray) -> bytes:
    """``[H, W, C]`` float map (NaN -> 0) in COLMAP's binary format, channel-major."""
    v = np.nan_to_num(np.asarray(values, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    h, w, c = v.shape
    planes = np.ascontiguousarray(np.moveaxis(v, -1, 0), dtype="<f4")
    return f"{w}&{h}&{c}&".encode("ascii") + planes.tobytes()


def depth_normals(camera, depth: np.ndarray) -> np.ndarray:
    """``[H, W, 3] float32`` unit normals (camera frame) of the surface of ``depth``
    ``[H, W]`` [m]: the cross product of the 3-D points' central differences along the
    image's columns and rows, turned to face the camera; 0 where the pixel or a neighbour
    has no depth."""
    d = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan).astype(np.float64)
    rays = camera.pixel_rays()
    pts = rays * (d / rays[..., 2])[..., None]
    n = np.cross(np.gradient(pts, axis=1), np.gradient(pts, axis=0))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.where(np.sum(n * pts, axis=-1, keepdims=True) > 0, -n, n)
    return np.nan_to_num(n, nan=0.0).astype(np.float32)


def check_colmap_camera(camera) -> None:
    """Refuse a camera with lens distortion for the COLMAP export (its dense stages
    ignore distortion, so every off-centre point would land elsewhere)."""
    from mmfusion.errors import InputError

    if camera.is_distorted:
        raise InputError("--export", f"colmap needs an undistorted camera; this {camera.model} camera has "
                         "distortion (undistort the image first, e.g. colmap image_undistorter)")


def write_colmap_workspace(folder: Path, camera, depth: np.ndarray, rgb: np.ndarray | None,
                           name: str = "rgb.png") -> list[Path]:
    """A COLMAP dense workspace under ``folder`` (created; the camera must be
    undistorted, :func:`check_colmap_camera`)."""
    check_colmap_camera(camera)
    folder = Path(folder)
    for sub in ("images", "sparse", "stereo/depth_maps", "stereo/normal_maps"):
        (folder / sub).mkdir(parents=True, exist_ok=True)
    images = ("# Image list with two lines of data per image:\n"
              "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
              "#   POINTS2D[] as (X, Y, POINT3D_ID)\n# Number of images: 1\n"
              f"1 1 0 0 0 0 0 0 1 {name}\n\n")
    out = [write_text(folder / "sparse" / "cameras.txt", colmap_cameras_txt(camera)),
           write_text(folder / "sparse" / "images.txt", images),
           write_text(folder / "sparse" / "points3D.txt",
                      "# 3D point list with one line of data per point:\n# Number of points: 0\n"),
           write_bytes(folder / "stereo" / "depth_maps" / f"{name}.geometric.bin",
                       colmap_depth_bytes(depth)),
           write_bytes(folder / "stereo" / "normal_maps" / f"{name}.geometric.bin",
                       colmap_map_bytes(depth_normals(camera, depth))),
           write_text(folder / "stereo" / "fusion.cfg", f"{name}\n"),
           write_text(folder / "stereo" / "patch-match.cfg", f"{name}\n__auto__, 20\n")]
    if rgb is not None:
        out.append(write_png_rgb8(folder / "images" / name, rgb))
    return out


def point_cloud(camera, depth: np.ndarray, rgb: np.ndarray | None
                ) -> tuple[np.ndarray, np.ndarray]:
    """``(points [N, 3] float32 [m], colours [N, 3] uint8)`` of the pixels with a depth:
    X = z r / r_z along each pixel's ray r (lens distortion included)."""
    rays = camera.pixel_rays()
    ok = np.isfinite(depth) & (depth > 0)
    pts = rays[ok] * (depth[ok] / rays[ok][:, 2])[:, None]
    col = rgb[ok] if rgb is not None else np.full((pts.shape[0], 3), 200, np.uint8)
    return pts.astype(np.float32), np.asarray(col, np.uint8)


def ply_bytes(points: np.ndarray, colors: np.ndarray) -> bytes:
    """A binary little-endian PLY of coloured points."""
    n = points.shape[0]
    header = ("ply\nformat binary_little_endian 1.0\ncomment mmfusion fused depth, camera frame [m]\n"
              f"element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
              "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n")
    rec = np.zeros(n, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"),
                             ("red", "u1"), ("green", "u1"), ("blue", "u1")])
    rec["x"], rec["y"], rec["z"] = points[:, 0], points[:, 1], points[:, 2]
    rec["red"], rec["green"], rec["blue"] = colors[:, 0], colors[:, 1], colors[:, 2]
    return header.encode("ascii") + rec.tobytes()


def write_ply(path: Path, camera, depth: np.ndarray, rgb: np.ndarray | None) -> Path:
    return write_bytes(Path(path), ply_bytes(*point_cloud(camera, depth, rgb)))

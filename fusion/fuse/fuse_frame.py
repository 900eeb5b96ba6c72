"""What ``mmfusion fuse`` does: load a user's frame, fuse it, write the result folder.

Everything is read and checked, and the fusion computed, before anything is written; the
folder is then written as one atomic unit (:mod:`mmfusion.io.output_dir`), so bad input
or a crash leaves no partial file in ``--out``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from mmfusion.errors import InputError


def mmwave_map(samples, height: int, width: int) -> np.ndarray:
    """``[H, W] float32`` depth of the nearest sample within its footprint (NaN beyond)."""
    out = np.full((height, width), np.nan, np.float32)
    if samples.k == 0:
        return out
    vv, uu = np.mgrid[0:height, 0:width]
    q = np.stack([uu.ravel() + 0.5, vv.ravel() + 0.5], 1)
    dist, idx = cKDTree(samples.uv).query(q)
    val = np.where(dist <= samples.footprint_px[idx], samples.depth_m[idx], np.nan)
    return val.reshape(height, width).astype(np.float32)


def fuse_frame(rgb_path: Path, ranges_path: Path, camera_path: Path | None, out: Path, *,
               fuser: str = "fused", depth_net: str | None = None, net_depth: Path | None = None,
               net_kind: str = "metric", exports: tuple[str, ...] = (),
               plugins: tuple[str, ...] = ()) -> list[Path]:
    from mmfusion.config import resolve
    from mmfusion.fuse.export import check_colmap_camera, write_colmap_workspace, write_ply
    from mmfusion.fuse.scale_fit import check_kind
    from mmfusion.fuse.user_io import is_real_array, load_camera, load_ranges, load_rgb, samples_from_file
    from mmfusion.fusion_types import FusionInputs
    from mmfusion.io.atomic import write_json, write_npy, write_png16_mm, write_png_rgb8
    from mmfusion.io.output_dir import atomic_output_dir, check_output_dir
    from mmfusion.pipeline import build_setup
    from mmfusion.registry import Registry

    check_output_dir(out, kind="fuse")
    registry = Registry(tuple(plugins))
    fz = registry.create("fuser", fuser, {})
    rgb = load_rgb(rgb_path)
    h, w = rgb.shape[:2]
    config = resolve({}, {}, {"camera": {"width": w, "height": h}})
    camera = load_camera(camera_path, w, h, build_setup(config).camera)
    if "colmap" in exports:
        check_colmap_camera(camera)
    data = load_ranges(ranges_path)
    samples = samples_from_file(data, camera)
    if net_depth is not None:
        check_kind(net_kind)
        try:
            net = np.load(net_depth, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise InputError("--net-depth", f"cannot read {net_depth} ({exc})") from None
        if not is_real_array(net):
            raise InputError("--net-depth", f"{net_depth} must hold one .npy array of real numbers")
        if net.shape != (h, w):
            raise InputError("--net-depth", f"must be [H={h}, W={w}] like the image, got {net.shape}")
        net = net.astype(np.float32)
    else:
        name = depth_net or config["depth_net"]["name"]
        opts = config.plugin_options("depth_net") if depth_net is None else {}
        model = registry.create("depth_net", name, opts)
        net = np.asarray(model.predict(rgb), dtype=np.float32)
        net_kind = getattr(model, "output", "metric")
    mm = mmwave_map(samples, h, w)
    fused = fz.fuse(FusionInputs(mmwave_depth=mm, mmwave_confidence=np.isfinite(mm).astype(np.float32),
                                 rgb=rgb, net_depth=net, net_kind=net_kind, samples=samples,
                                 camera=camera, up=data.get("up")))
    with atomic_output_dir(out, kind="fuse") as tmp:
        files = [write_npy(tmp / "depth.npy", np.asarray(fused.depth, np.float32)),
                 write_png16_mm(tmp / "depth.png", fused.depth),
                 write_npy(tmp / "confidence.npy", np.asarray(fused.confidence, np.float32)),
                 write_npy(tmp / "net_depth.npy", net), write_npy(tmp / "mmwave_depth.npy", mm),
                 write_png_rgb8(tmp / "rgb.png", rgb),
                 write_json(tmp / "fuse.json", {"fuser": fuser, "net_kind": net_kind,
                                                "n_samples": samples.k, "width": w, "height": h})]
        if fused.source is not None:
            from mmfusion.fuse.figures import source_figure

            files.append(write_npy(tmp / "fused_source.npy", fused.source))
            files.append(source_figure(fused.source, tmp / "fused_source.png"))
        if "colmap" in exports:
            files += write_colmap_workspace(tmp / "colmap", camera, fused.depth, rgb)
        if "ply" in exports:
            files.append(write_ply(tmp / "fused.ply", camera, fused.depth, rgb))
    return [out / Path(f).relative_to(tmp) for f in files]

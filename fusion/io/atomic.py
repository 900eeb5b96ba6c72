"""Atomic file writing: write to a temporary name in the same folder, then rename.

A killed run therefore never leaves a half-written file under its final name.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np


def write_atomic(path: Path, write: Callable[[io.BufferedWriter], None]) -> Path:
    """Call ``write(fileobj)`` on a temp file beside ``path`` and rename it into place."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def remove_stale_temps(folder: Path) -> list[Path]:
    """Remove the temporaries that a killed writer left in ``folder`` (not below it): the
    hidden ``.<name>.<random>.tmp`` files of :func:`write_atomic` and of the figures
    (``.<stem>.<random>.png.tmp``). A ``kill -9`` between a temporary's creation and its
    rename cannot be caught, so a resumed run clears them; other files, hidden or not,
    stay. Returns the removed paths."""
    folder = Path(folder)
    gone: list[Path] = []
    if not folder.is_dir():
        return gone
    for p in sorted(folder.glob(".*.tmp")):
        if p.is_file():
            try:
                p.unlink()
            except FileNotFoundError:  # removed by someone else meanwhile
                continue
            gone.append(p)
    return gone


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(path: Path, data: bytes) -> Path:
    return write_atomic(path, lambda fh: fh.write(data))


def write_text(path: Path, text: str) -> Path:
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: Path, obj) -> Path:
    return write_text(path, json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n")


def write_npy(path: Path, array: np.ndarray) -> Path:
    return write_atomic(path, lambda fh: np.save(fh, array, allow_pickle=False))


def write_png16_mm(path: Path, metres: np.ndarray) -> Path:
    """Depth/range image as 16-bit PNG in millimetres, 0 = invalid (NYU convention).

    NaN or non-positive values become 0; values above 65.535 m (+inf included) saturate at
    65535.
    """
    import cv2

    m = np.asarray(metres, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        mm = np.where(~np.isnan(m) & (m > 0), np.round(np.minimum(m, 1e6) * 1000.0), 0.0)
    img = np.clip(mm, 0, 65535).astype(np.uint16)
    ok, buf = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover - cv2 failure
        raise OSError(f"PNG encoding failed for {path}")
    return write_bytes(path, buf.tobytes())


def write_png_rgb8(path: Path, rgb: np.ndarray) -> Path:
    """An ``[H, W, 3] uint8`` RGB (sRGB) image as an 8-bit PNG."""
    import cv2

    img = np.asarray(rgb)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"rgb must be [H, W, 3] uint8, got {img.shape} {img.dtype}")
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(img[..., ::-1]))  # OpenCV wants BGR
    if not ok:  # pragma: no cover - cv2 failure
        raise OSError(f"PNG encoding failed for {path}")
    return write_bytes(path, buf.tobytes())

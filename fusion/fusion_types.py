"""What fusers take and return."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

NET_KINDS: tuple[str, ...] = ("metric", "relative-depth", "relative-disparity")
"""What a depth net's output is: metric depth [m], or depth / disparity known only up to
an unknown scale and shift."""

SOURCE_NAMES: tuple[str, ...] = ("none", "rgb", "mmwave", "plane")
"""Codes of :attr:`FusedDepth.source`: 0 none, 1 the RGB net (aligned), 2 mmWave,
3 a pane's plane from a head-on specular mmWave return."""


@dataclass(frozen=True)
class FusionInputs:
    """Inputs of a fuser, all at camera resolution ``[H, W]``.

    Attributes:
        mmwave_depth: ``[H, W] float32`` mmWave depth [m], NaN = no estimate.
        mmwave_confidence: ``[H, W] float32`` in [0, 1] (1 where mmWave has an estimate).
        rgb: ``[H, W, 3] uint8`` camera image, or ``None``.
        net_depth: ``[H, W] float32`` monocular network output, or ``None``: depth [m]
            for a metric net, relative depth or relative disparity otherwise.
        net_kind: what ``net_depth`` holds, one of :data:`NET_KINDS`.
        samples: the sparse mmWave depth samples on the image
            (:class:`mmfusion.fuse.align.DepthSamples`), or ``None``.
        camera: the :class:`mmfusion.world.camera.Camera` of the image, or ``None``.
        oracle_depth: ``[H, W] float32`` ground-truth depth [m], given only to an oracle
            fuser (``Fuser.needs_truth``) when the net is relative; ``None`` otherwise.
        up: ``[3]`` unit vector of world up in the camera frame (minus gravity, from the
            headset's IMU or the scene's device pose), or ``None`` (unknown).
    """

    mmwave_depth: np.ndarray
    mmwave_confidence: np.ndarray
    rgb: np.ndarray | None = None
    net_depth: np.ndarray | None = None
    net_kind: str = "metric"
    samples: Any = None
    camera: Any = None
    oracle_depth: np.ndarray | None = None
    up: np.ndarray | None = None


@dataclass(frozen=True)
class FusedDepth:
    """A fused depth map ``[H, W] float32`` [m] (NaN = none) and confidence in [0, 1].

    ``source`` is an optional ``[H, W] uint8`` map of where each pixel came from, codes
    as in :data:`SOURCE_NAMES` (``None`` for fusers that do not say).
    """

    depth: np.ndarray
    confidence: np.ndarray
    source: np.ndarray | None = None

"""Built-in depth net ``roomdepth``: the compact U-Net trained here (metric log-depth).

Architecture, training and validation: :mod:`mmfusion.vision.roomdepth`, docs/depth-nets.md.
Option ``weights``: a ``.safetensors`` or ``.pt`` state dict of the same architecture
(``""`` = the shipped ``datasets/weights/roomdepth.safetensors``, sha256-checked). A
``.pt`` is read with ``torch.load(weights_only=True)``, so a checkpoint whose unpickling
would run code is refused before any of it runs.
"""

from __future__ import annotations

import numpy as np
import torch

from mmfusion.errors import InputError
from mmfusion.hookspecs import hookimpl
from mmfusion.plugin_api import DepthNet
from mmfusion.vision.roomdepth import check_image, load_net, predict_depth


class RoomDepth(DepthNet):
    """roomdepth: metric depth [m] of the first opaque surface from one RGB image."""

    name = "roomdepth"
    description = "built-in compact U-Net trained here on procedural rooms (metric depth)"
    output = "metric"
    defaults = {"weights": "", "threads": 1}
    option_help = {"weights": "state dict of the roomdepth architecture (.safetensors, or .pt read with "
                              "weights_only=True); \"\" = the shipped, sha256-checked weights",
                   "threads": "torch CPU threads while predicting (0 = leave torch's setting); 1 is "
                              "robust: on a busy machine OpenMP threads that spin-wait for each "
                              "other made a 2-thread pass hundreds of times slower here"}

    def __init__(self, **options):
        super().__init__(**options)
        if self.options["threads"] < 0:
            raise InputError("depth_net.threads", f"must be >= 0, got {self.options['threads']}")
        self._net = load_net(self.options["weights"] or None, field="depth_net.weights")

    def predict(self, rgb: np.ndarray) -> np.ndarray:
        """``[H, W] float32`` depth [m] of an ``[H, W, 3] uint8`` image."""
        check_image(rgb, "depth_net.rgb")
        threads = self.options["threads"]
        before = torch.get_num_threads()
        if threads:
            torch.set_num_threads(threads)
        try:
            return predict_depth(self._net, rgb)
        finally:
            torch.set_num_threads(before)


@hookimpl
def mmfusion_depth_nets():
    return [RoomDepth]

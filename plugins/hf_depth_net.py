"""Depth net ``hf-depth``: a Hugging Face ``transformers`` depth-estimation model from a folder.

Any ``AutoModelForDepthEstimation`` checkpoint saved with ``save_pretrained`` (DPT, Depth
Anything V1/V2, GLPN, ZoeDepth, Depth Pro, ...) in ``depth_net.path``; it is read with
``local_files_only=True`` and the hub set offline, so nothing is ever downloaded.
``transformers`` is the optional extra ``mmfusion[hf]``.

What the model returns (``output``) follows its config unless the option ``kind`` says
otherwise: GLPN, ZoeDepth and Depth Pro, and Depth Anything with
``depth_estimation_type = "metric"``, predict metric depth [m]; DPT (MiDaS) and relative
Depth Anything predict affine-invariant inverse depth (``relative-disparity``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mmfusion.errors import InputError
from mmfusion.fusion_types import NET_KINDS
from mmfusion.hookspecs import hookimpl
from mmfusion.plugin_api import DepthNet
from mmfusion.vision.roomdepth import check_image

METRIC_MODEL_TYPES = ("glpn", "zoedepth", "depth_pro")
"""``config.model_type`` values whose models predict metric depth [m]."""


def output_of(config) -> str:
    """The :data:`NET_KINDS` entry of a transformers depth model's config."""
    mtype = getattr(config, "model_type", "")
    if mtype in METRIC_MODEL_TYPES:
        return "metric"
    if mtype == "depth_anything" and getattr(config, "depth_estimation_type", "relative") == "metric":
        return "metric"
    return "relative-disparity"


class HFDepth(DepthNet):
    """A transformers depth-estimation model read from a local folder."""

    name = "hf-depth"
    description = "Hugging Face transformers depth model from a local folder (depth_net.path)"
    output = "relative-disparity"
    defaults = {"path": "", "kind": ""}
    option_help = {"path": "folder of a transformers depth-estimation model saved with save_pretrained",
                   "kind": "what the model returns (\"\" = from its config)"}
    option_choices = {"kind": ("", *NET_KINDS)}

    def __init__(self, **options):
        super().__init__(**options)
        path = Path(self.options["path"]).expanduser()
        if not self.options["path"]:
            raise InputError("depth_net.path", "hf-depth needs the folder of a saved model "
                                               "(depth_net.path=DIR)")
        if not (path / "config.json").is_file():
            raise InputError("depth_net.path", f"{path}: not a saved transformers model (no config.json)")
        kind = self.options["kind"]
        os.environ["HF_HUB_OFFLINE"] = "1"  # never reach the network
        try:
            import transformers
        except ImportError:
            raise InputError("depth_net.name", "hf-depth needs transformers: pip install '.[hf]' "
                                               "from an mmfusion checkout") from None
        try:
            self._model = transformers.AutoModelForDepthEstimation.from_pretrained(
                str(path), local_files_only=True)
            self._processor = transformers.AutoImageProcessor.from_pretrained(
                str(path), local_files_only=True)
        except (OSError, ValueError, KeyError, RuntimeError, _safetensors_error()) as exc:
            why = " ".join(str(exc).split())[:200]
            raise InputError("depth_net.path", f"{path}: cannot load the model ({why})") from None
        self._model.eval()
        self.output = kind or output_of(self._model.config)

    def predict(self, rgb: np.ndarray) -> np.ndarray:
        """``[H, W] float32`` model output resized (bilinear) to the image size."""
        import torch
        import torch.nn.functional as F

        check_image(rgb, "depth_net.rgb")
        inputs = self._processor(images=rgb, return_tensors="pt")
        with torch.no_grad():
            pred = self._model(**inputs).predicted_depth
        pred = pred.reshape(1, 1, *pred.shape[-2:]).float()
        pred = F.interpolate(pred, size=rgb.shape[:2], mode="bilinear", align_corners=False)
        return pred[0, 0].numpy().astype(np.float32)


@hookimpl
def mmfusion_depth_nets():
    return [HFDepth]


def _safetensors_error() -> type:
    """safetensors' own error (a corrupt weights file), which is not an OSError."""
    try:
        from safetensors import SafetensorError
    except ImportError:  # pragma: no cover - safetensors comes with torch's stack here
        return OSError
    return SafetensorError

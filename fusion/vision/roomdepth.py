"""``roomdepth``: the built-in monocular depth network (a compact U-Net, metric log-depth).

Architecture (docs/depth-nets.md): a MobileNetV2-style encoder of inverted-residual
blocks with depthwise-separable 3x3 convolutions (strides 2, 4, 8, 16, 32), a global
context branch (image-wide average pooled features broadcast back, so the absolute scale
of the room is seen by every pixel), and a decoder that upsamples bilinearly to each skip
connection's size and mixes with depthwise-separable convolutions. The head predicts
**log-depth** ``ln(z / 1 m)`` per pixel, with z the camera-frame depth of the first
opaque surface; :meth:`RoomDepthNet.forward` returns it, :func:`predict_depth` returns
``exp`` of it in metres.

The net runs at its fixed internal resolution :data:`NET_WIDTH` x :data:`NET_HEIGHT`
(the image is resized with area averaging; the intrinsics are those of the same field of
view, so the metric scale is kept), and the depth is resized back with bilinear
interpolation to the input size.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from mmfusion.errors import InputError

NAME = "roomdepth"
NET_WIDTH = 160
NET_HEIGHT = 90
"""Internal resolution [px] the net is trained and run at (16:9, the default camera)."""
MIN_DEPTH_M = 0.05
MAX_DEPTH_M = 60.0
"""Range the output depth is clamped to [m]."""
WIDTHS = (24, 32, 48, 96, 160)
"""Channels at strides 2, 4, 8, 16, 32 (width multiplier 1)."""
DECODER = (96, 64, 48, 32)
"""Decoder channels at strides 16, 8, 4, 2 (width multiplier 1)."""
MAX_PARAMETERS = 5_000_000
"""Largest net allowed (docs/depth-nets.md); width 2 has 3.52 M parameters."""
WIDTH_STEP = 0.25
WIDTH_RANGE = (0.25, 4.0)
"""Width multipliers are multiples of :data:`WIDTH_STEP` in :data:`WIDTH_RANGE`."""


def channels(base: int, width: float) -> int:
    """``base`` channels times the width multiplier, rounded to a multiple of 8 (at least 8)."""
    return max(8, int(round(base * float(width) / 8.0)) * 8)


def _ds_conv(cin: int, cout: int) -> nn.Sequential:
    """Depthwise 3x3 + pointwise 1x1 convolution, batch norm, ReLU6."""
    return nn.Sequential(
        nn.Conv2d(cin, cin, 3, padding=1, groups=cin, bias=False),
        nn.BatchNorm2d(cin),
        nn.ReLU6(inplace=True),
        nn.Conv2d(cin, cout, 1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU6(inplace=True),
    )


class InvertedResidual(nn.Module):
    """MobileNetV2 block: 1x1 expand, depthwise 3x3 (stride s), 1x1 project, residual."""

    def __init__(self, cin: int, cout: int, stride: int, expand: int = 4):
        super().__init__()
        hid = cin * expand
        self.use_res = stride == 1 and cin == cout
        self.body = nn.Sequential(
            nn.Conv2d(cin, hid, 1, bias=False),
            nn.BatchNorm2d(hid),
            nn.ReLU6(inplace=True),
            nn.Conv2d(hid, hid, 3, stride=stride, padding=1, groups=hid, bias=False),
            nn.BatchNorm2d(hid),
            nn.ReLU6(inplace=True),
            nn.Conv2d(hid, cout, 1, bias=False),
            nn.BatchNorm2d(cout),
        )

    def forward(self, x):
        y = self.body(x)
        return x + y if self.use_res else y


class RoomDepthNet(nn.Module):
    """The roomdepth U-Net. Input ``[B, 3, H, W]`` float in [0, 1]; output ``[B, 1, H, W]``
    log-depth ``ln(z / 1 m)``. Any H, W >= 32 works (decoder resizes to the skips).

    ``width`` multiplies every layer's channels (:func:`channels`; 1 = the shipped net,
    0.91 M parameters; 2 = 3.52 M at about 2.5 times the inference time)."""

    def __init__(self, width: float = 1.0):
        super().__init__()
        self.width = float(width)
        w = tuple(channels(c, width) for c in WIDTHS)
        self.stem = nn.Sequential(
            nn.Conv2d(3, w[0], 3, stride=2, padding=1, bias=False), nn.BatchNorm2d(w[0]), nn.ReLU6(True)
        )
        self.enc = nn.ModuleList()
        for i in range(1, len(w)):
            self.enc.append(nn.Sequential(
                InvertedResidual(w[i - 1], w[i], 2), InvertedResidual(w[i], w[i], 1),
                InvertedResidual(w[i], w[i], 1),
            ))
        self.context = nn.Sequential(nn.Conv2d(w[-1], w[-1], 1), nn.ReLU(True))
        self.dec = nn.ModuleList()
        cin = 2 * w[-1]
        for cout, skip in zip((channels(c, width) for c in DECODER), reversed(w[:-1]), strict=True):
            self.dec.append(nn.Sequential(_ds_conv(cin + skip, cout), _ds_conv(cout, cout)))
            cin = cout
        self.head = nn.Conv2d(cin, 1, 3, padding=1)
        self.register_buffer("mean", torch.tensor([0.5, 0.5, 0.5]).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor([0.25, 0.25, 0.25]).view(1, 3, 1, 1))
        nn.init.zeros_(self.head.weight)
        nn.init.constant_(self.head.bias, float(np.log(3.0)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        size = x.shape[-2:]
        x = (x - self.mean) / self.std
        feats = [self.stem(x)]
        for block in self.enc:
            feats.append(block(feats[-1]))
        top = feats[-1]
        ctx = self.context(top.mean(dim=(2, 3), keepdim=True)).expand_as(top)
        y = torch.cat([top, ctx], 1)
        for block, skip in zip(self.dec, reversed(feats[:-1]), strict=True):
            y = F.interpolate(y, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            y = block(torch.cat([y, skip], 1))
        y = self.head(y)
        return F.interpolate(y, size=size, mode="bilinear", align_corners=False)


def n_parameters(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())


def image_to_tensor(rgb: np.ndarray, field: str = "rgb") -> torch.Tensor:
    """``[H, W, 3] uint8`` -> ``[1, 3, NET_HEIGHT, NET_WIDTH]`` float in [0, 1] (area resize)."""
    check_image(rgb, field)
    t = torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1)[None].float() / 255.0
    if t.shape[-2:] != (NET_HEIGHT, NET_WIDTH):
        t = F.interpolate(t, size=(NET_HEIGHT, NET_WIDTH), mode="area")
    return t


def check_image(rgb, field: str = "rgb") -> None:
    """Refuse anything but an ``[H, W, 3] uint8`` image with H, W >= 16."""
    if not isinstance(rgb, np.ndarray):
        raise InputError(field, f"must be an [H, W, 3] uint8 numpy array, got {type(rgb).__name__}")
    if rgb.dtype != np.uint8:
        raise InputError(field, f"must have dtype uint8, got {rgb.dtype}")
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] < 16 or rgb.shape[1] < 16:
        raise InputError(field, f"must have shape [H>=16, W>=16, 3], got {list(rgb.shape)}")


@torch.no_grad()
def predict_depth(net: RoomDepthNet, rgb: np.ndarray) -> np.ndarray:
    """``[H, W] float32`` metric depth [m] of an ``[H, W, 3] uint8`` image.

    The log-depth is averaged over the image and its mirror image (flip test-time
    augmentation, as in BTS / AdaBins evaluation; one batched forward pass of 2)."""
    h, w = rgb.shape[:2]
    x = image_to_tensor(rgb)
    both = net(torch.cat([x, x.flip(-1)]))
    logd = 0.5 * (both[:1] + both[1:].flip(-1))
    if (h, w) != tuple(logd.shape[-2:]):
        logd = F.interpolate(logd, size=(h, w), mode="bilinear", align_corners=False)
    depth = torch.exp(logd[0, 0]).clamp(MIN_DEPTH_M, MAX_DEPTH_M)
    return depth.numpy().astype(np.float32)


# --- weights --------------------------------------------------------------------------
def shipped_weights() -> Path:
    """Path of the shipped ``roomdepth.safetensors``."""
    from importlib import resources

    return Path(str(resources.files("mmfusion.datasets").joinpath("weights", f"{NAME}.safetensors")))


def expected_sha256(path: Path, field: str = "depth_net.weights") -> str | None:
    """The sha256 recorded beside the weights (``<stem>.json``, key ``sha256``), or None
    when there is no such file; a record that is not a JSON object with a string
    ``sha256`` is refused (``field``)."""
    meta = Path(path).with_suffix(".json")
    if not meta.is_file():
        return None
    try:
        doc = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(field, f"{meta.name}: not a readable JSON record ({_short(exc)})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("sha256"), str):
        raise InputError(field, f"{meta.name}: must be a JSON object with a string sha256")
    return doc["sha256"]


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def load_state(path: Path | str, field: str = "depth_net.weights", check_hash: bool = True) -> dict:
    """Read a state dict from ``.safetensors`` or ``.pt`` (``torch.load(weights_only=True)``).

    A ``.pt`` whose unpickling would build anything but tensors and plain containers is
    refused by torch's restricted unpickler *before* any of its code runs; that becomes an
    :class:`InputError` naming ``field``. When a ``<stem>.json`` with a ``sha256`` lies
    beside the file, the file's hash must match it.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(field, f"no such file: {path}")
    if check_hash:
        want = expected_sha256(path, field)
        if want is not None and sha256_of(path) != want:
            raise InputError(field, f"{path.name}: sha256 does not match {path.with_suffix('.json').name}")
    suffix = path.suffix.lower()
    if suffix == ".safetensors":
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        try:
            return _checked(load_file(str(path)), path, field)
        except (SafetensorError, OSError, ValueError) as exc:
            raise InputError(field, f"{path.name}: not a readable safetensors file ({_short(exc)})") from None
    if suffix in (".pt", ".pth"):
        import pickle

        try:
            obj = torch.load(str(path), map_location="cpu", weights_only=True)
        except pickle.UnpicklingError as exc:
            raise InputError(field, f"{path.name}: refused, unpickling would run code or build "
                                    f"non-tensor objects ({_short(exc)})") from None
        except (RuntimeError, OSError, EOFError, ValueError) as exc:
            raise InputError(field, f"{path.name}: not a readable torch checkpoint ({_short(exc)})") from None
        if isinstance(obj, dict) and isinstance(obj.get("model"), dict):
            obj = obj["model"]
        if not isinstance(obj, dict) or not all(isinstance(v, torch.Tensor) for v in obj.values()):
            raise InputError(field, f"{path.name}: must hold a state dict of tensors")
        return _checked(obj, path, field)
    raise InputError(field, f"{path.name}: must be a .safetensors or .pt file")


def _checked(state: dict, path: Path, field: str) -> dict:
    """Refuse a state dict whose keys are not all strings or whose tensors are not finite
    (NaN weights would give a NaN depth map, silently)."""
    if not all(isinstance(k, str) for k in state):
        raise InputError(field, f"{path.name}: every tensor name must be a string")
    for k, v in state.items():
        if v.is_floating_point() and not bool(torch.isfinite(v).all()):
            raise InputError(field, f"{path.name}: tensor {k!r} holds NaN or inf")
    return state


def _short(exc: Exception) -> str:
    return " ".join(str(exc).split())[:160]


def width_of(state: dict) -> float:
    """The width multiplier of a roomdepth state dict: the allowed one whose net has the
    same tensor shapes (1 when none has: :func:`load_net` then names the first tensor that
    differs). Channels are rounded to multiples of 8, so the stem alone does not tell."""
    shapes = {k: tuple(v.shape) for k, v in state.items() if isinstance(v, torch.Tensor)}
    stem, ctx = shapes.get("stem.0.weight", (0,)), shapes.get("context.0.weight", (0,))
    n = int(round((WIDTH_RANGE[1] - WIDTH_RANGE[0]) / WIDTH_STEP)) + 1
    for w in (WIDTH_RANGE[0] + i * WIDTH_STEP for i in range(n)):
        if stem[0] != channels(WIDTHS[0], w) or ctx[0] != channels(WIDTHS[-1], w):
            continue
        if all(shapes.get(k) == tuple(t.shape) for k, t in RoomDepthNet(w).state_dict().items()):
            return w
    return 1.0


def load_net(path: Path | str | None = None, field: str = "depth_net.weights") -> RoomDepthNet:
    """A :class:`RoomDepthNet` in eval mode with the weights of ``path`` (default shipped);
    its width multiplier is read from the weights (:func:`width_of`).

    The shipped file's sha256 must match :func:`expected_sha256`; wrong keys or shapes are
    refused naming the first offending tensor.
    """
    path = shipped_weights() if path is None or str(path) == "" else Path(path)
    if path == shipped_weights() and expected_sha256(path) is None and path.is_file():
        raise InputError(field, f"{path.name}: shipped weights without their sha256 record")
    state = load_state(path, field)
    net = RoomDepthNet(width_of(state))
    own = net.state_dict()
    for key, val in own.items():
        if key not in state:
            raise InputError(field, f"{Path(path).name}: missing tensor {key!r}")
        if tuple(state[key].shape) != tuple(val.shape):
            raise InputError(field, f"{Path(path).name}: tensor {key!r} has shape "
                                    f"{list(state[key].shape)}, the net needs {list(val.shape)}")
    extra = sorted(set(state) - set(own))
    if extra:
        raise InputError(field, f"{Path(path).name}: unexpected tensor {extra[0]!r}")
    net.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in state.items()})
    net.eval()
    return net

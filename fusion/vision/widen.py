"""Function-preserving widening of roomdepth weights (Net2Net-style, with zero blocks).

A net of width multiplier ``w_from`` becomes one of ``w_to >= w_from`` that computes the
same log-depth: every layer keeps its old channels first, the new channels keep the wide
net's random initialisation, and the weights that lead *from a new channel into an old
one* are zero. The old channels therefore see exactly the old inputs, the new ones learn
features of their own, and the head reads only old channels until training moves those
zero weights (their gradient is not zero, because the new channels carry signal).

The decoder's first convolutions read concatenations (``[top, context, skip]``, then
``[decoder, skip]``); there the old channels are not the first block of the input, and
:func:`_concat_index` gives their positions.
"""

from __future__ import annotations

import torch

from mmfusion.errors import InputError
from mmfusion.vision.roomdepth import DECODER, WIDTHS, RoomDepthNet, channels


def _concat_index(parts_old: list[int], parts_new: list[int]) -> torch.Tensor:
    """Positions of the old channels in a wide concatenation: part ``k`` has
    ``parts_old[k]`` old channels at the start of its ``parts_new[k]`` wide ones."""
    idx, base = [], 0
    for o, n in zip(parts_old, parts_new, strict=True):
        idx.append(torch.arange(o) + base)
        base += n
    return torch.cat(idx)


def _decoder_inputs(width: float) -> list[list[int]]:
    """Channel parts of each decoder stage's concatenated input at ``width``."""
    w = [channels(c, width) for c in WIDTHS]
    d = [channels(c, width) for c in DECODER]
    parts = [[w[-1], w[-1], w[-2]]]
    for i in range(1, len(d)):
        parts.append([d[i - 1], w[-2 - i]])
    return parts


def widen_state(state: dict, w_from: float, w_to: float, seed: int = 0, field: str = "--init") -> dict:
    """The state dict of a width-``w_to`` :class:`RoomDepthNet` computing what the
    width-``w_from`` ``state`` computes (float rounding aside). ``seed`` draws the new
    channels' initial weights. Refused naming ``field`` when ``w_to < w_from`` or a layer
    would lose channels."""
    if w_to < w_from:
        raise InputError(field, f"weights of width {w_from:g} cannot be narrowed to --width-mult {w_to:g}")
    with torch.random.fork_rng():  # the caller's random stream is left as it was
        torch.manual_seed(seed)
        wide = RoomDepthNet(w_to).state_dict()
    cat_old, cat_new = _decoder_inputs(w_from), _decoder_inputs(w_to)
    out = {}
    for key, new in wide.items():
        old = state[key]
        if old.ndim != new.ndim or any(a > b for a, b in zip(old.shape, new.shape, strict=True)):
            raise InputError(field, f"tensor {key!r} of shape {list(old.shape)} does not fit "
                                    f"{list(new.shape)} at width {w_to:g}")
        if old.shape == new.shape:
            out[key] = old.clone()
            continue
        idx = [torch.arange(n) for n in old.shape]
        parts = key.split(".")
        if parts[0] == "dec" and parts[2] == "0" and parts[3] in ("0", "1", "3"):
            # first _ds_conv of decoder stage i: depthwise (0) and its BN (1) are indexed by
            # the concatenation on dim 0; the pointwise (3) reads it on dim 1.
            cat = _concat_index(cat_old[int(parts[1])], cat_new[int(parts[1])])
            idx[1 if parts[3] == "3" else 0] = cat
        t = new.clone()
        if t.ndim >= 2 and parts[-1] == "weight" and old.shape[1] != new.shape[1]:
            t[idx[0]] = 0  # old outputs read nothing of the new inputs
        t[torch.meshgrid(*idx, indexing="ij")] = old.to(t.dtype)
        out[key] = t
    return out

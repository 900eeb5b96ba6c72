"""Built-in fuser ``fused``: RGB net shape with mmWave metric scale, mmWave where the
image is dark, noisy, transparent or inconsistent, panes from head-on specular returns
and the floor at the height mmWave's floor returns give (algorithm:
:mod:`mmfusion.fuse.fused`; docs/fusion.md)."""

from __future__ import annotations

from mmfusion.fuse.fused import FUSED_DEFAULTS, FUSED_HELP, ZERO_TURNS_OFF, fuse_depth
from mmfusion.fusion_types import FusedDepth, FusionInputs
from mmfusion.hookspecs import hookimpl
from mmfusion.plugin_api import Fuser, InputError


class FusedFuser(Fuser):
    """Robust global + edge-aware local alignment, RGB-reliability masks, pane and floor planes."""

    name = "fused"
    needs_rgb = True
    description = "RGB net aligned to mmWave (robust + local scale), mmWave/pane where RGB fails"
    defaults: dict = dict(FUSED_DEFAULTS)
    option_help = FUSED_HELP

    def __init__(self, **options):
        super().__init__(**options)
        for key, val in self.options.items():
            if isinstance(val, bool):
                continue
            if key in ZERO_TURNS_OFF and val < 0:
                raise InputError(f"fuser.{key}", f"must be >= 0 (0 turns it off), got {val!r}")
            if key not in ZERO_TURNS_OFF and val <= 0:
                raise InputError(f"fuser.{key}", f"must be > 0, got {val!r}")

    def fuse(self, inputs: FusionInputs) -> FusedDepth:
        return fuse_depth(inputs, self.options).fused


@hookimpl
def mmfusion_fusers():
    return [FusedFuser]

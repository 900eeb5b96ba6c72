"""The pipeline of DESIGN.md, one way through: scene -> paths -> Y -> ranges -> maps.

:func:`run_pipeline` is the public entry point the CLI wraps. Each stage is a pure
function call on immutable results; the run's seed feeds two independent child streams
(channel source, receiver noise), so changing the estimator never changes the noise.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mmfusion.beams import Beams
from mmfusion.config import RunConfig
from mmfusion.constants import SPEED_OF_LIGHT
from mmfusion.errors import call_plugin
from mmfusion.estimates import BeamRanges
from mmfusion.fusion_types import FusedDepth, FusionInputs
from mmfusion.measurements import Measurements
from mmfusion.paths import Paths
from mmfusion.plugin_api import SourceContext
from mmfusion.radio.array import UPA
from mmfusion.radio.preamble import sc_preamble
from mmfusion.radio.pulse import RaisedCosine
from mmfusion.registry import Registry
from mmfusion.resources import check_run_memory
from mmfusion.world.camera import Camera
from mmfusion.world.scene import Scene

STAGES = ("codebook", "channel", "measure", "estimate", "maps", "ground truth", "rgb", "fuse", "metrics")
"""Stage names reported to ``progress``; ``rgb`` (render the camera image, run the depth
net) only runs for fusers with ``needs_rgb``."""


@dataclass(frozen=True)
class Setup:
    """The hardware of a run, built from the config."""

    array: UPA
    camera: Camera
    array_offset_m: np.ndarray
    budget: object
    preamble: np.ndarray
    pulse: RaisedCosine


@dataclass(frozen=True)
class RunResult:
    """Everything a run produced. Maps are ``[H, W] float32`` metres, NaN = none."""

    scene: Scene
    config: RunConfig
    setup: Setup
    beams: Beams
    paths: Paths
    measurements: Measurements
    ranges: BeamRanges
    range_grid: np.ndarray
    depth_grid: np.ndarray
    range_px: np.ndarray
    depth_px: np.ndarray
    gt: object
    beam_gt_range: np.ndarray
    fused: FusedDepth
    metrics: dict
    rgb: np.ndarray | None = None
    net_depth: np.ndarray | None = None
    net_kind: str = ""
    plugin_options: dict = field(default_factory=dict)
    """Every option of each plugin the run used, defaults included (section -> options)."""
    provenance: dict = field(default_factory=dict)
    """Package versions and plugin providers (:mod:`mmfusion.io.provenance`)."""

    def __repr__(self) -> str:  # the arrays would flood a notebook
        m = self.metrics
        cfg = self.config
        h, w = self.depth_px.shape
        parts = [
            f"scene={self.scene.name!r}", f"source={cfg['source']['name']!r}",
            f"estimator={cfg['estimator']['name']!r}", f"fuser={cfg['fuser']['name']!r}",
            f"seed={cfg.seed}", f"beams={self.beams.m}", f"paths={len(self.paths)}",
            f"image={w}x{h}",
        ]
        for key in ("range_mae_m", "depth_mae_m", "abs_rel", "delta1", "coverage"):
            if isinstance(m.get(key), (int, float)):
                parts.append(f"{key}={m[key]:.4g}")
        return f"RunResult({', '.join(parts)})"

    def save(self, out, paths_file=None) -> list:
        """Write the run's files into the folder ``out`` as ``mmfusion run --out`` does
        (one atomic unit, :func:`mmfusion.io.outputs.write_run`); returns the files."""
        from pathlib import Path

        from mmfusion.io.outputs import write_run

        return write_run(self, Path(out), None if paths_file is None else Path(paths_file))


def build_setup(config: RunConfig) -> Setup:
    """Array, camera, link budget, preamble and pulse from a resolved config."""
    from mmfusion.radio.link_budget import LinkBudget

    r, a, c = config["radio"], config["array"], config["camera"]
    wavelength = SPEED_OF_LIGHT / r["carrier_hz"]
    array = UPA(a["n_h"], a["n_v"], a["spacing_wavelengths"] * wavelength, a["element_gain_dbi"],
                a["element_pattern"])
    camera = Camera.from_fov(
        c["fov_deg"], c["aspect"], c["width"], c["height"], c["model"], tuple(c["distortion"])
    )
    budget = LinkBudget(
        tx_power_dbm=r["tx_power_dbm"],
        noise_figure_db=r["noise_figure_db"],
        bandwidth_hz=r["bandwidth_hz"],
        temperature_k=r["temperature_k"],
    )
    return Setup(
        array=array,
        camera=camera,
        array_offset_m=np.asarray(a["offset_m"], dtype=float),
        budget=budget,
        preamble=sc_preamble(r["preamble_length"]),
        pulse=RaisedCosine(rolloff=r["pulse_rolloff"]),
    )


def auto_max_range(scene: Scene, offset: np.ndarray) -> float:
    """Farthest scene point from the array plus 1 m [m] (the measurement window)."""
    far = 0.0
    for prim in scene.geometry().primitives:
        verts = np.asarray(prim.mesh()[0])
        far = max(far, float(np.max(np.linalg.norm(verts - offset, axis=1))))
    return far + 1.0


def run_pipeline(
    scene: Scene,
    config: RunConfig,
    registry: Registry,
    progress: Callable | None = None,
) -> RunResult:
    """Run every stage of DESIGN.md's pipeline and score the maps against ground truth.

    ``progress``: ``None``, or a callable ``(stage)`` / ``(stage, fraction)`` told each
    stage of :data:`STAGES` as it starts and, inside ``measure``, how far it is
    (:mod:`mmfusion.progress`).
    """
    from mmfusion.fuse.align import samples_from_ranges
    from mmfusion.io.provenance import provenance
    from mmfusion.maps import beam_grid_maps, upscale
    from mmfusion.metrics import depth_metrics, region_metrics, score_run
    from mmfusion.progress import as_callback
    from mmfusion.radio.codebook_modifiers import apply_modifiers
    from mmfusion.radio.sensing import simulate_measurements
    from mmfusion.world.ground_truth import beam_ground_truth, render_ground_truth

    step = as_callback(progress)  # (stage, fraction of that stage)
    cb = config["codebook"]
    # Instantiate (and so validate) every plugin before any work is done.
    codebook = registry.create("codebook", cb["name"], config.plugin_options("codebook"))
    source = registry.create("source", config["source"]["name"], config.plugin_options("source"))
    estimator = registry.create(
        "estimator", config["estimator"]["name"], config.plugin_options("estimator")
    )
    fuser = registry.create("fuser", config["fuser"]["name"], config.plugin_options("fuser"))
    net = render_settings = None
    if getattr(fuser, "needs_rgb", False):
        from mmfusion.vision.render import RenderSettings

        net = registry.create("depth_net", config["depth_net"]["name"], config.plugin_options("depth_net"))
        render_settings = RenderSettings.from_config(config["render"], seed=config.seed)
    setup = build_setup(config)
    carrier = config["radio"]["carrier_hz"]
    scene = scene.with_carrier(carrier)
    geometry = scene.geometry()
    max_range = config["run"]["max_range_m"] or auto_max_range(scene, setup.array_offset_m)
    check_run_memory(config, max_range)  # before any large allocation (mmfusion.resources)
    seeds = np.random.SeedSequence(config.seed)
    src_seq, noise_seq = seeds.spawn(2)
    # every other plugin gets its own stream too (children 2.. keep the first two as before)
    for plugin, seq in zip((codebook, estimator, fuser, net), seeds.spawn(4), strict=True):
        if plugin is not None:
            plugin.rng = np.random.default_rng(seq)
    used = {"source": source, "codebook": codebook, "estimator": estimator, "fuser": fuser,
            "depth_net": net}
    plugin_options = {k: dict(v.options) for k, v in used.items() if v is not None}
    prov = provenance(registry, {k: v.name for k, v in used.items() if v is not None})

    step("codebook")
    beams = call_plugin("codebook", codebook, "beams", setup.array, setup.camera,
                        (cb["oversampling_h"], cb["oversampling_v"]), carrier)
    beams = apply_modifiers(
        beams, setup.array, cb["slr_delta_h"], cb["slr_delta_v"], cb["phase_bits"]
    )
    check_run_memory(config, max_range, beams.m)  # the codebook's actual beam count

    step("channel")
    ctx = SourceContext(
        scene=scene,
        array=setup.array,
        array_offset_m=setup.array_offset_m,
        carrier_hz=carrier,
        bandwidth_hz=config["radio"]["bandwidth_hz"],
        max_range_m=max_range,
        rng=np.random.default_rng(src_seq),
    )
    paths = call_plugin("source", source, "paths", ctx)

    step("measure")
    ts = setup.budget.sample_period_s
    max_delay = int(math.ceil(2.0 * max_range / SPEED_OF_LIGHT / ts)) + 2 * setup.pulse.half_span + 2
    meas = simulate_measurements(
        paths, beams, setup.array, setup.budget, setup.preamble, setup.pulse, max_delay,
        np.random.default_rng(noise_seq), progress=lambda f: step("measure", f),
    )

    step("estimate")
    ranges = call_plugin("estimator", estimator, "estimate", meas, beams)

    step("maps")
    interp = config["run"]["interpolation"]
    range_grid, depth_grid = beam_grid_maps(ranges.range_m, beams, setup.array_offset_m)
    range_px = upscale(range_grid, beams, setup.camera, interp)
    depth_px = upscale(depth_grid, beams, setup.camera, interp)

    step("ground truth")
    gt = render_ground_truth(geometry, setup.camera, setup.array_offset_m)
    beam_gt_range = beam_ground_truth(geometry, beams.directions, setup.array_offset_m)[0]

    rgb = net_depth = oracle_depth = None
    net_kind = ""
    if net is not None:
        step("rgb")
        rgb, net_depth, net_kind = camera_and_net(scene, setup, config, render_settings, net)
        if getattr(fuser, "needs_truth", False) and net_kind != "metric":
            oracle_depth = gt.depth_m  # oracle bound only (Fuser.needs_truth)

    step("fuse")
    conf = np.isfinite(depth_px).astype(np.float32)
    samples = samples_from_ranges(ranges, beams, setup.array_offset_m, setup.camera,
                                  setup.array, carrier)
    inputs = FusionInputs(mmwave_depth=depth_px, mmwave_confidence=conf, samples=samples,
                          camera=setup.camera, rgb=rgb, net_depth=net_depth,
                          net_kind=net_kind or "metric", oracle_depth=oracle_depth,
                          up=scene.device.up_camera)
    fused = call_plugin("fuser", fuser, "fuse", inputs)

    step("metrics")
    metrics = score_run(
        ranges.range_m, beam_gt_range, range_px, gt.range_m, fused.depth, gt.depth_m
    )
    labels = np.asarray(("",) + scene.labels, dtype=object)[gt.object_id + 1]
    metrics.update(depth_metrics(fused.depth, gt.depth_m))
    metrics["regions"] = region_metrics(fused.depth, gt.depth_m, labels)
    if net is not None:
        metrics["depth_net"] = config["depth_net"]["name"]
        metrics["net_kind"] = net_kind
        metrics["oracle_aligned"] = oracle_depth is not None
    metrics["n_paths"] = len(paths)
    metrics["n_beams"] = beams.m
    return RunResult(
        scene=scene,
        config=config,
        setup=setup,
        beams=beams,
        paths=paths,
        measurements=meas,
        ranges=ranges,
        range_grid=range_grid,
        depth_grid=depth_grid,
        range_px=range_px,
        depth_px=depth_px,
        gt=gt,
        beam_gt_range=beam_gt_range,
        fused=fused,
        metrics=metrics,
        rgb=rgb,
        net_depth=net_depth,
        net_kind=net_kind,
        plugin_options=plugin_options,
        provenance=prov,
    )


def render_cache_dir(config: RunConfig):
    """Where rendered camera images are cached: ``[render] cache_dir``, else
    ``$XDG_CACHE_HOME/mmfusion/renders`` (default ``~/.cache/mmfusion/renders``)."""
    import os
    from pathlib import Path

    if config["render"]["cache_dir"]:
        return Path(config["render"]["cache_dir"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "mmfusion" / "renders"


def camera_and_net(scene: Scene, setup: Setup, config: RunConfig, settings, net
                   ) -> tuple[np.ndarray, np.ndarray, str]:
    """The camera image (rendered, cached on disk by everything it depends on) and the
    depth net's output on it: ``(rgb [H, W, 3] uint8, net [H, W] float32, net kind)``."""
    from mmfusion.errors import InputError
    from mmfusion.fusion_types import NET_KINDS
    from mmfusion.vision.render import render_cached

    rgb = render_cached(scene, setup.camera, settings, render_cache_dir(config), setup.array_offset_m).rgb
    kind = getattr(net, "output", "metric")
    if kind not in NET_KINDS:
        raise InputError("depth_net.output",
                         f"{net.name!r} declares {kind!r}, not one of {', '.join(NET_KINDS)}")
    out = np.asarray(call_plugin("depth_net", net, "predict", rgb), dtype=np.float32)
    if out.shape != rgb.shape[:2]:
        raise InputError("depth_net.output", f"{net.name!r} returned shape {list(out.shape)}, "
                                             f"the image is {list(rgb.shape[:2])}")
    return rgb, out, kind

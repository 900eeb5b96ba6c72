"""Training and validation data for depth nets: rendered procedural rooms with their depth.

One sample = procedural room ``seed`` (:mod:`mmfusion.vision.procedural`) rendered with
the lights on by :func:`mmfusion.vision.render.render_scene` at ``width x height``, plus
two exact ray-cast depth maps (:func:`mmfusion.world.ground_truth.render_ground_truth`):

* ``depth``: camera z of the first *opaque* surface [m] (glass removed) — what an RGB-D
  sensor records and what nets are trained on;
* ``depth_nearest``: camera z of the nearest surface, glass included [m] — what an AR user
  must not walk into (scoring truth of the pipeline).

Samples are written in shards of :data:`SHARD` rooms (``<split>-<k>.npz``, atomically), so a
killed generation resumes at the first missing shard.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mmfusion.io.atomic import write_atomic
from mmfusion.vision.procedural import ROOMS_VERSION, opaque_scene, room_scene
from mmfusion.world.camera import Camera
from mmfusion.world.ground_truth import render_ground_truth

SHARD = 50
"""Rooms per shard file."""
ROOMS_PER_SEED = 10_000
"""Room seeds of one ``--seed``: ``seed * ROOMS_PER_SEED + i``, so each ``--seed`` renders
fewer than this many rooms of a split (``train-depthnet --images``)."""
VAL_SEED_OFFSET = 1_000_000
"""Validation rooms use seeds ``VAL_SEED_OFFSET + seed * ROOMS_PER_SEED + i``, disjoint
from the training seeds ``seed * ROOMS_PER_SEED + i`` for fewer than ROOMS_PER_SEED rooms."""
MAX_SEED = 99
"""Largest ``--seed``: the training rooms of seed S are ``S * ROOMS_PER_SEED + i``, so from
seed ``VAL_SEED_OFFSET / ROOMS_PER_SEED`` = 100 on they would be validation rooms."""


@dataclass(frozen=True)
class DataSpec:
    """What to render: size [px], samples per pixel, longest light path, field of view
    [deg], and the procedural generator's version (:data:`ROOMS_VERSION`)."""

    width: int = 160
    height: int = 90
    spp: int = 8
    max_depth: int = 4
    fov_deg: float = 100.0
    rooms_version: int = ROOMS_VERSION

    def camera(self) -> Camera:
        """Pinhole camera of this size; aspect = width / height (square pixels)."""
        return Camera.from_fov(self.fov_deg, self.width / self.height, self.width, self.height)


def room_seed(split: str, seed: int, i: int) -> int:
    """The procedural-room seed of sample ``i`` of ``split`` (``train`` or ``val``)."""
    base = int(seed) * ROOMS_PER_SEED + int(i)
    return base if split == "train" else VAL_SEED_OFFSET + base


def render_sample(room: int, spec: DataSpec, lights: str = "on") -> dict:
    """``{"rgb" [H,W,3] uint8, "depth" [H,W] f32, "depth_nearest" [H,W] f32}`` of room ``room``."""
    from mmfusion.vision.render import RenderSettings, render_scene

    scene = room_scene(room, spec.rooms_version)
    cam = spec.camera()
    r = render_scene(scene, cam, settings=RenderSettings(lights=lights, spp=spec.spp, seed=room,
                                                        max_depth=spec.max_depth))
    zero = np.zeros(3)
    far = render_ground_truth(opaque_scene(scene).geometry(), cam, zero).depth_m
    near = render_ground_truth(scene.geometry(), cam, zero).depth_m
    return {"rgb": np.asarray(r.rgb, dtype=np.uint8), "depth": far, "depth_nearest": near}


def _shard_path(folder: Path, split: str, k: int) -> Path:
    return Path(folder) / f"{split}-{k:04d}.npz"


def _read_shard(path: Path) -> dict | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError):
        return None


def build_split(folder: Path, split: str, n: int, seed: int, spec: DataSpec,
                progress: Callable[[int], None] | None = None, workers: int = 1,
                threads: int = 1) -> list[Path]:
    """Render the ``n`` samples of ``split`` into shards under ``folder`` (existing complete
    shards with the same rooms and size are kept). Returns the shard paths.

    ``workers`` > 1 renders the missing shards in that many processes at once (spawned;
    each with ``threads`` Dr.Jit threads), one shard per task: the shards are the same as
    with one process (each room depends on its seed only), and ``progress`` then advances
    by a shard's rooms when the shard is written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths, todo = [], []
    for k in range((n + SHARD - 1) // SHARD):
        seeds = np.array([room_seed(split, seed, i) for i in range(k * SHARD, min(n, (k + 1) * SHARD))],
                         dtype=np.int64)
        path = _shard_path(folder, split, k)
        paths.append(path)
        if _is_complete(path, seeds, spec):
            if progress:
                progress(len(seeds))
        else:
            todo.append((path, seeds))
    if workers <= 1 or len(todo) <= 1:
        _render_shards(todo, spec, progress)
        return paths
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")  # no fork of a process with LLVM threads
    tasks = [(path, seeds, spec, int(threads)) for path, seeds in todo]
    # leaving the block (done, an error, Ctrl-C or SIGTERM here) terminates the workers at
    # once; a shard being rendered is then lost, never half-written
    with ctx.Pool(processes=int(workers), initializer=_worker_init) as pool:
        for rooms in pool.imap_unordered(_shard_task, tasks):
            if progress:
                progress(rooms)
    return paths


def _worker_init() -> None:
    """A rendering worker leaves Ctrl-C to its parent, and dies quietly when the parent
    terminates it (pycolmap's glog, imported with the renderer, would print a C stack on
    SIGTERM)."""
    import signal

    import pycolmap  # noqa: F401  (installs glog's handler, replaced below)

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _is_complete(path: Path, seeds: np.ndarray, spec: DataSpec) -> bool:
    old = _read_shard(path) if path.is_file() else None
    return (old is not None and np.array_equal(old.get("seeds"), seeds)
            and old["rgb"].shape[1:3] == (spec.height, spec.width)
            and int(old.get("spp", -1)) == spec.spp and int(old.get("max_depth", -1)) == spec.max_depth
            and int(old.get("rooms_version", 1)) == spec.rooms_version)


def _shard_task(task: tuple) -> int:
    """One shard ``(path, seeds, spec, threads)`` in a worker process (``threads`` Dr.Jit
    threads); returns its number of rooms."""
    import drjit

    path, seeds, spec, threads = task
    drjit.set_thread_count(max(1, threads))
    _render_shards([(path, seeds)], spec, None)
    return len(seeds)


def _render_shards(todo: list, spec: DataSpec, progress: Callable[[int], None] | None) -> None:
    """Render and write each ``(path, seeds)`` shard atomically. One Mitsuba variant is held
    for all of them: setting it and restoring Sionna RT's around every render cost ~0.2 s a
    room (benchmarks/bench_room_data.py)."""
    from mmfusion.vision.mitsuba_scene import variant
    from mmfusion.vision.render import RenderSettings

    if not todo:
        return
    with variant(RenderSettings().variant):
        for path, seeds in todo:
            samples = []
            for s in seeds:
                samples.append(render_sample(int(s), spec))
                if progress:
                    progress(1)
            arrays = {key: np.stack([smp[key] for smp in samples]) for key in samples[0]}
            arrays["seeds"] = seeds
            arrays["spp"] = np.int64(spec.spp)
            arrays["max_depth"] = np.int64(spec.max_depth)
            arrays["rooms_version"] = np.int64(spec.rooms_version)
            buf = io.BytesIO()
            np.savez(buf, **arrays)
            write_atomic(path, lambda fh, b=buf: fh.write(b.getvalue()))


def load_split(paths: list[Path]) -> dict:
    """Concatenate shards: ``rgb [N,H,W,3] uint8``, ``depth``/``depth_nearest [N,H,W] f32``."""
    parts = [_read_shard(p) for p in paths]
    keys = ("rgb", "depth", "depth_nearest", "seeds")
    return {key: np.concatenate([p[key] for p in parts]) for key in keys}

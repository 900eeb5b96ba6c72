"""Procedural rooms and the training target (first opaque surface), and the training loop."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from mmfusion.datasets import list_scenes
from mmfusion.vision.depth_data import VAL_SEED_OFFSET, room_seed
from mmfusion.vision.procedural import opaque_scene, room_doc, room_scene
from mmfusion.vision.training import SILOG_LAMBDA, TrainSpec, depth_loss, train
from mmfusion.world.camera import Camera
from mmfusion.world.ground_truth import render_ground_truth

CAM = Camera.from_fov(100.0, 16 / 9, 48, 27)


def test_same_seed_same_room_and_seeds_differ():
    assert room_doc(7) == room_doc(7)
    assert room_doc(7) != room_doc(8)
    names = {n for n, _ in list_scenes()}
    assert not any(room_doc(s)["name"] in names for s in range(5))


def test_rooms_are_closed_and_device_is_inside_and_clear():
    for seed in range(15):
        doc = room_doc(seed)
        scene = room_scene(seed)
        walls = [o for o in doc["objects"] if o["label"] == "wall"]
        xs = [abs(o["center"][0]) for o in walls if o["rotation_deg"][2] == 90.0]
        w = 2 * max(xs)
        ys = [o["center"][1] for o in walls if o["rotation_deg"][2] == 0.0]
        x, y, z = doc["device"]["position"]
        assert abs(x) < w / 2 and min(ys) < y < max(ys) and 0 < z < 3.7
        gt = render_ground_truth(scene.geometry(), CAM, np.zeros(3))
        assert np.mean(np.isfinite(gt.depth_m)) > 0.999  # a closed room: every ray hits
        assert doc["lights"] and all(li["kind"] in ("panel", "window") for li in doc["lights"])
        # nothing (glass included) within the clearance of the device along the view
        assert np.nanmin(gt.depth_m) > 0.02


def test_target_is_the_first_opaque_surface_behind_glass():
    found = 0
    for seed in range(40):
        scene = room_scene(seed)
        if not any(o.material == "glass" for o in scene.objects):
            continue
        near = render_ground_truth(scene.geometry(), CAM, np.zeros(3))
        far = render_ground_truth(opaque_scene(scene).geometry(), CAM, np.zeros(3))
        labels = np.asarray(scene.labels)
        glass_px = near.object_id >= 0
        glass_px[glass_px] = labels[near.object_id[glass_px]] == "glass"
        if not glass_px.any():
            continue
        found += 1
        # behind glass the target lies farther; elsewhere the two agree exactly
        assert np.all(far.depth_m[glass_px] > near.depth_m[glass_px])
        np.testing.assert_allclose(far.depth_m[~glass_px], near.depth_m[~glass_px], rtol=1e-6)
        assert not any(o.material == "glass" for o in opaque_scene(scene).objects)
    assert found >= 3


def test_train_and_val_seeds_disjoint():
    train = {room_seed("train", 0, i) for i in range(9999)}
    val = {room_seed("val", 0, i) for i in range(200)}
    assert not train & val and min(val) >= VAL_SEED_OFFSET


def test_silog_loss_hand_values():
    depth = torch.full((1, 4, 4), 2.0)
    logd = torch.log(depth)[:, None]
    assert float(depth_loss(logd, depth)) == pytest.approx(0.0, abs=1e-3)
    # a constant log offset c: sqrt(c^2 - lambda c^2) (gradient term 0)
    c = 0.3
    want = math.sqrt((1 - SILOG_LAMBDA) * c * c)
    assert float(depth_loss(logd + c, depth)) == pytest.approx(want, rel=1e-4)
    # invalid targets (NaN, 0) do not count
    bad = depth.clone()
    bad[0, 0, :] = float("nan")
    bad[0, 1, :] = 0.0
    assert float(depth_loss(logd + c, bad)) == pytest.approx(want, rel=1e-4)
    # lambda 0: the plain RMS log error |c|; lambda 1: blind to the offset
    assert float(depth_loss(logd + c, depth, lam=0.0)) == pytest.approx(c, rel=1e-4)
    assert float(depth_loss(logd + c, depth, lam=1.0)) < 1e-3 * c


def test_resume_refuses_another_silog_lambda(tmp_path):
    """A checkpoint of a run with one loss lambda is not resumed by a run with another."""
    from mmfusion.errors import InputError

    rng = np.random.default_rng(2)
    data = {"rgb": rng.integers(0, 256, (4, 36, 48, 3), dtype=np.uint8),
            "depth": rng.uniform(1.0, 5.0, (4, 36, 48)).astype(np.float32)}
    train(data, tmp_path, TrainSpec(epochs=1, batch=4, silog_lambda=0.5))
    with pytest.raises(InputError, match="--silog-lambda"):
        train(data, tmp_path, TrainSpec(epochs=1, batch=4))


def test_resume_refuses_another_width(tmp_path):
    """A checkpoint of a width-1 run is not resumed as a width-2 net."""
    from mmfusion.errors import InputError

    rng = np.random.default_rng(2)
    data = {"rgb": rng.integers(0, 256, (4, 36, 48, 3), dtype=np.uint8),
            "depth": rng.uniform(1.0, 5.0, (4, 36, 48)).astype(np.float32)}
    train(data, tmp_path, TrainSpec(epochs=1, batch=4))
    with pytest.raises(InputError, match="--width-mult"):
        train(data, tmp_path, TrainSpec(epochs=1, batch=4, width=2.0))
    net, _ = train(data, tmp_path, TrainSpec(epochs=1, batch=4))  # the same width resumes
    assert net.width == 1.0


@pytest.mark.parametrize("change,name", [({"seed": 5}, "seed"), ({"lr": 0.1}, "lr"),
                                         ({"batch": 2}, "batch")])
def test_resume_refuses_other_settings(tmp_path, change, name):
    """A run stopped after its first epoch is resumed only by the same settings: another
    seed (other shuffles), peak learning rate (ignored by the saved schedule) or batch
    size (other steps per epoch) is refused naming the setting, before any step."""
    from mmfusion.errors import InputError

    rng = np.random.default_rng(2)
    data = {"rgb": rng.integers(0, 256, (8, 36, 48, 3), dtype=np.uint8),
            "depth": rng.uniform(1.0, 5.0, (8, 36, 48)).astype(np.float32)}
    spec = TrainSpec(epochs=2, batch=4, seed=3)
    with pytest.raises(_Stop):
        train(data, tmp_path, spec, on_epoch=_stop_after_first)
    before = (tmp_path / "checkpoint.pt").read_bytes()
    with pytest.raises(InputError, match=name):
        train(data, tmp_path, TrainSpec(**{**dict(epochs=2, batch=4, seed=3), **change}))
    assert (tmp_path / "checkpoint.pt").read_bytes() == before


def test_training_is_repeatable_and_resumes_exactly(tmp_path):
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    data = {"rgb": rng.integers(0, 256, (8, 36, 48, 3), dtype=np.uint8),
            "depth": rng.uniform(1.0, 5.0, (8, 36, 48)).astype(np.float32)}
    spec = TrainSpec(epochs=2, batch=4, seed=3)
    (tmp_path / "a").mkdir()
    straight, log = train(data, tmp_path / "a", spec)
    # the same run stopped after epoch 1 (its checkpoint) and resumed
    (tmp_path / "b").mkdir()
    with pytest.raises(_Stop):
        train(data, tmp_path / "b", spec, on_epoch=_stop_after_first)
    resumed, log_b = train(data, tmp_path / "b", spec)
    for (k, a), b in zip(straight.state_dict().items(), resumed.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, msg=k)
    assert len(log["epochs"]) == len(log_b["epochs"]) == 2


class _Stop(Exception):
    pass


def _stop_after_first(epoch, loss):
    if epoch == 0:
        raise _Stop


def test_fine_tune_starts_from_init_weights(tmp_path):
    """``TrainSpec.init``: with a vanishing learning rate the trained net stays the
    starting net (it does not start from a fresh random one); a file of other weights is
    refused naming ``--init``."""
    from mmfusion.errors import InputError
    from mmfusion.vision.roomdepth import RoomDepthNet
    from mmfusion.vision.training import save_weights

    rng = np.random.default_rng(1)
    data = {"rgb": rng.integers(0, 255, (8, 36, 48, 3), dtype=np.uint8),
            "depth": rng.uniform(1.0, 5.0, (8, 36, 48)).astype(np.float32)}
    torch.manual_seed(123)
    start = RoomDepthNet()
    init = tmp_path / "start.safetensors"
    save_weights(start, init, {"name": "roomdepth"})
    (tmp_path / "ft").mkdir()
    tuned, _ = train(data, tmp_path / "ft", TrainSpec(epochs=1, batch=4, lr=1e-12, seed=0, init=init))
    torch.manual_seed(0)  # train() seeds torch with spec.seed, then builds the net
    fresh = dict(RoomDepthNet().state_dict())  # what a from-scratch run would start from
    for k, v in start.state_dict().items():
        if v.dtype.is_floating_point and "running" not in k:
            torch.testing.assert_close(tuned.state_dict()[k], v, atol=1e-6, rtol=0, msg=k)
    assert any(not torch.equal(fresh[k], v) for k, v in start.state_dict().items())
    bad = tmp_path / "bad.pt"
    torch.save({"conv.weight": torch.zeros(3, 3)}, bad)
    (tmp_path / "ft2").mkdir()
    with pytest.raises(InputError, match="--init"):
        train(data, tmp_path / "ft2", TrainSpec(epochs=1, batch=4, init=bad))


def test_procedural_scene_names():
    """``procedural:SEED`` names the procedural room SEED anywhere a scene is named
    (run, bench specs); anything else after the prefix is one error naming ``scene``."""
    from mmfusion.api import load_scene
    from mmfusion.bench.spec import parse_spec, scene_stem
    from mmfusion.errors import InputError

    scene, _ = load_scene("procedural:900003")
    ref = room_scene(900003)
    assert scene.objects == ref.objects and scene.device == ref.device
    for bad in ("procedural:", "procedural:-1", "procedural:3.5", "procedural:x"):
        with pytest.raises(InputError, match="procedural:SEED") as exc:
            load_scene(bad)
        assert exc.value.field == "scene"
    spec = parse_spec({"fusers": ["mmwave"], "scenes": [{"name": "procedural:7"}]})
    assert [c.key for c in spec.cells()] == ["procedural-7__on__s0__mmwave"]
    assert scene_stem("procedural:7") == "procedural-7"


def test_build_split_matches_room_by_room_renders_and_restores_the_variant(tmp_path):
    """``build_split`` holds one Mitsuba variant over its rooms (for speed,
    benchmarks/bench_room_data.py): the samples are bit-identical to rendering each room
    alone, a second call keeps the complete shard, and the caller's variant is back."""
    import mitsuba as mi

    from mmfusion.vision.depth_data import DataSpec, build_split, load_split, render_sample

    spec = DataSpec(width=48, height=27, spp=2)
    alone = [render_sample(room_seed("val", 5, i), spec) for i in range(2)]
    before = mi.variant()
    paths = build_split(tmp_path, "val", 2, 5, spec)
    assert mi.variant() == before
    split = load_split(paths)
    for key in ("rgb", "depth", "depth_nearest"):
        np.testing.assert_array_equal(split[key], np.stack([a[key] for a in alone]), err_msg=key)
    stamp = paths[0].stat().st_mtime_ns
    assert build_split(tmp_path, "val", 2, 5, spec) == paths
    assert paths[0].stat().st_mtime_ns == stamp


def test_build_split_in_worker_processes_gives_the_same_shards(tmp_path, monkeypatch):
    """``workers=2`` renders the shards in two spawned processes: the same bytes of data
    as one process, every room counted once by ``progress``."""
    import mmfusion.vision.depth_data as dd

    monkeypatch.setattr(dd, "SHARD", 2)  # the main process cuts the shards; workers get seeds
    spec = dd.DataSpec(width=32, height=18, spp=1)
    counts = []
    par = dd.build_split(tmp_path / "par", "val", 4, 6, spec, counts.append, workers=2)
    one = dd.build_split(tmp_path / "one", "val", 4, 6, spec)
    assert [p.name for p in par] == [p.name for p in one] == ["val-0000.npz", "val-0001.npz"]
    assert sum(counts) == 4
    a, b = dd.load_split(par), dd.load_split(one)
    for key in ("rgb", "depth", "depth_nearest", "seeds"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def _proc(pid: int, name: str) -> str:
    """``/proc/PID/NAME`` as text, "" once the process is gone."""
    try:
        return Path(f"/proc/{pid}/{name}").read_text()
    except OSError:
        return ""


def _state(pid: int) -> str:
    """The process state letter (R, S, Z, ...), "" once it is gone."""
    stat = _proc(pid, "stat")
    return stat.rsplit(")", 1)[1].split()[0] if stat else ""


def _spawned_children(pid: int) -> list[int]:
    """PIDs of the multiprocessing workers spawned by ``pid`` (from /proc)."""
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        child = int(stat.parent.name)
        fields = _proc(child, "stat").rsplit(")", 1)
        if len(fields) == 2 and int(fields[1].split()[1]) == pid and "spawn" in _proc(child, "cmdline"):
            kids.append(child)
    return kids


def test_sigterm_stops_the_rendering_workers_at_once_and_quietly(tmp_path):
    """``kill`` of ``train-depthnet --workers 2`` while its workers render: exit 143 with
    the one-line message, no C stack from a worker, no worker left running, and every
    shard on disk complete."""
    import signal
    import subprocess
    import sys
    import time

    from mmfusion.vision.depth_data import load_split

    out = tmp_path / "t"
    proc = subprocess.Popen([sys.executable, "-m", "mmfusion.cli", "train-depthnet", "--out", str(out),
                             "--images", "150", "--val-images", "0", "--epochs", "1", "--workers", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline, kids = time.monotonic() + 120, []
    while time.monotonic() < deadline and len(kids) < 2:  # the pool's two workers
        assert proc.poll() is None, proc.communicate()
        kids = _spawned_children(proc.pid)
        time.sleep(0.2)
    assert len(kids) >= 2
    time.sleep(3.0)  # the workers are importing or rendering
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "terminated (SIGTERM)" in err.strip().splitlines()[-1]
    assert "Aborted" not in err and "Traceback" not in err, err
    time.sleep(0.5)
    for k in kids:
        assert _state(k) in ("", "Z"), k  # gone (or a zombie awaiting its reaper)
    shards = sorted((out / "data").glob("*.npz"))
    if shards:
        assert len(load_split(shards)["seeds"]) == 50 * len(shards)


def _facing_share(version: int, rooms: int = 40) -> float:
    """Share of procedural rooms whose device looks toward the room's centre (the forward
    direction (-sin yaw, cos yaw) within 90 deg of the bearing of (0, depth / 2))."""
    import math

    from mmfusion.vision.procedural import room_doc

    facing = 0
    for seed in range(1_000_000, 1_000_000 + rooms):
        doc = room_doc(seed, version)
        x, y = doc["device"]["position"][:2]
        depth = float(doc["description"].split("(")[1].split(" x ")[1])
        yaw = math.radians(doc["device"]["yaw_deg"])
        facing += (-math.sin(yaw)) * (0.0 - x) + math.cos(yaw) * (depth / 2 - y) > 0
    return facing / rooms


def test_device_looks_into_the_room():
    """The generator turns the device toward the room's centre in 75 % of its candidate
    poses and keeps the farthest-seeing one in 80 % of the rooms, so nearly every view looks
    into the room (version 2); version 1, kept to reproduce the shipped weights' data, had
    the bearing 180 deg off and looked into the room in under half of them."""
    assert _facing_share(2) >= 0.85
    assert _facing_share(1) <= 0.6

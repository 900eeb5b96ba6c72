"""Depth-net plugins: checkpoint safety, bad input, hf-depth on a tiny random model, the
rgb fuser's oracle alignment, and the pipeline writing the camera image and net depth."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
import torch

from conftest import SMALL
from mmfusion.errors import InputError
from mmfusion.fusion_types import FusionInputs
from mmfusion.registry import Registry
from mmfusion.vision.roomdepth import RoomDepthNet, check_image, load_net, load_state


@pytest.fixture(scope="module")
def registry():
    return Registry()


@pytest.fixture(scope="module")
def random_weights(tmp_path_factory):
    """A randomly initialised roomdepth state dict (.safetensors and .pt)."""
    from safetensors.torch import save_file

    torch.manual_seed(0)
    state = {k: v.contiguous() for k, v in RoomDepthNet().state_dict().items()}
    folder = tmp_path_factory.mktemp("weights")
    save_file(state, str(folder / "rand.safetensors"))
    torch.save(state, folder / "rand.pt")
    return folder


class _Payload:
    """Unpickling this runs ``os.system`` (creates a marker file)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch '{self.marker}'",))


def _evil_checkpoint(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.pt"
    torch.save({"model": {"stem.0.weight": torch.zeros(1)}, "x": _Payload(marker)}, path)
    return path, marker


def test_payload_would_run_code_if_unpickled_freely(tmp_path):
    # the test below can fail: a plain unpickle of the same file does create the marker
    path, marker = _evil_checkpoint(tmp_path)
    torch.load(path, weights_only=False)
    assert marker.exists()


def test_malicious_checkpoint_refused_and_runs_nothing(tmp_path, cli):
    path, marker = _evil_checkpoint(tmp_path)
    with pytest.raises(InputError) as exc:
        load_state(path)
    assert exc.value.field == "depth_net.weights"
    assert not marker.exists()
    res = cli(["run", "one-wall", "--fuser", "rgb", "--set", f"depth_net.weights={path}",
               *SMALL, "--out", tmp_path / "out"])
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "depth_net.weights" in res.stderr
    assert "Traceback" not in res.stderr
    assert not marker.exists()
    assert not (tmp_path / "out").exists()


def test_pt_and_safetensors_give_the_same_net(random_weights):
    a = load_net(random_weights / "rand.safetensors")
    b = load_net(random_weights / "rand.pt")
    img = np.random.default_rng(0).integers(0, 256, (36, 64, 3), dtype=np.uint8)
    from mmfusion.vision.roomdepth import predict_depth

    da, db = predict_depth(a, img), predict_depth(b, img)
    assert da.shape == (36, 64) and da.dtype == np.float32
    np.testing.assert_array_equal(da, db)


def test_wrong_shape_missing_file_and_sha256(tmp_path, random_weights):
    from safetensors.torch import load_file, save_file

    state = load_file(str(random_weights / "rand.safetensors"))
    state["head.weight"] = torch.zeros(2, 3, 3, 3)
    save_file(state, str(tmp_path / "bad.safetensors"))
    with pytest.raises(InputError, match="head.weight") as exc:
        load_net(tmp_path / "bad.safetensors")
    assert exc.value.field == "depth_net.weights"
    with pytest.raises(InputError, match="no such file") as exc:
        load_net(tmp_path / "nothing.safetensors")
    assert exc.value.field == "depth_net.weights"
    # a recorded sha256 that does not match the file is refused
    good = tmp_path / "good.safetensors"
    good.write_bytes((random_weights / "rand.safetensors").read_bytes())
    good.with_suffix(".json").write_text(json.dumps({"sha256": "0" * 64}))
    with pytest.raises(InputError, match="sha256"):
        load_net(good)
    with pytest.raises(InputError, match="safetensors or .pt"):
        (tmp_path / "w.bin").write_bytes(b"x")
        load_net(tmp_path / "w.bin")
    # a broken record beside the weights, NaN weights and non-string tensor names: one line
    for record in ("{not json", "[1, 2]", '{"sha256": 5}'):
        good.with_suffix(".json").write_text(record)
        with pytest.raises(InputError, match="good.json") as exc:
            load_net(good)
        assert exc.value.field == "depth_net.weights"
    good.with_suffix(".json").unlink()
    nan = {k: v.clone() for k, v in load_file(str(good)).items()}
    nan["head.weight"][0, 0, 0, 0] = float("nan")
    torch.save(nan, tmp_path / "nan.pt")
    with pytest.raises(InputError, match="NaN or inf"):
        load_net(tmp_path / "nan.pt")
    torch.save({**load_file(str(good)), 1: torch.zeros(1)}, tmp_path / "keys.pt")
    with pytest.raises(InputError, match="string"):
        load_net(tmp_path / "keys.pt")


@pytest.mark.parametrize("img, what", [
    (np.zeros((36, 64, 3), np.float32), "dtype"),
    (np.zeros((36, 64), np.uint8), "shape"),
    (np.zeros((36, 64, 4), np.uint8), "shape"),
    ([[0, 0, 0]], "numpy"),
])
def test_bad_images_name_the_field(img, what, registry, random_weights):
    net = registry.create("depth_net", "roomdepth", {"weights": str(random_weights / "rand.pt")})
    with pytest.raises(InputError, match=what) as exc:
        net.predict(img)
    assert exc.value.field == "depth_net.rgb"
    with pytest.raises(InputError):
        check_image(img)


def test_unknown_option_refused(registry):
    with pytest.raises(InputError, match="depth_net.weight"):
        registry.create("depth_net", "roomdepth", {"weight": "x"})


# --- hf-depth ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny_dpt(tmp_path_factory):
    from transformers import DPTConfig, DPTForDepthEstimation, DPTImageProcessor

    folder = tmp_path_factory.mktemp("tiny-dpt")
    cfg = DPTConfig(hidden_size=16, num_hidden_layers=4, num_attention_heads=2, intermediate_size=32,
                    image_size=32, patch_size=8, neck_hidden_sizes=[8, 8, 8, 8], fusion_hidden_size=8,
                    backbone_out_indices=[0, 1, 2, 3], reassemble_factors=[4, 2, 1, 0.5])
    torch.manual_seed(0)
    DPTForDepthEstimation(cfg).save_pretrained(folder)
    DPTImageProcessor(size={"height": 32, "width": 32}, keep_aspect_ratio=False).save_pretrained(folder)
    return folder


def test_hf_depth_tiny_dpt(tiny_dpt, registry):
    net = registry.create("depth_net", "hf-depth", {"path": str(tiny_dpt)})
    assert net.output == "relative-disparity"  # DPT (MiDaS) predicts inverse depth
    img = np.random.default_rng(1).integers(0, 256, (36, 64, 3), dtype=np.uint8)
    out = net.predict(img)
    assert out.shape == (36, 64) and out.dtype == np.float32 and np.all(np.isfinite(out))
    again = registry.create("depth_net", "hf-depth", {"path": str(tiny_dpt)}).predict(img)
    np.testing.assert_array_equal(out, again)  # same files, same output
    metric = registry.create("depth_net", "hf-depth", {"path": str(tiny_dpt), "kind": "metric"})
    assert metric.output == "metric"


def test_hf_depth_kinds_from_config():
    from transformers import DepthAnythingConfig, GLPNConfig

    from mmfusion_plugins.hf_depth_net import output_of

    assert output_of(GLPNConfig()) == "metric"
    assert output_of(DepthAnythingConfig()) == "relative-disparity"
    assert output_of(DepthAnythingConfig(depth_estimation_type="metric")) == "metric"


def test_hf_depth_bad_folder(tmp_path, registry):
    with pytest.raises(InputError, match="config.json") as exc:
        registry.create("depth_net", "hf-depth", {"path": str(tmp_path)})
    assert exc.value.field == "depth_net.path"
    with pytest.raises(InputError) as exc:
        registry.create("depth_net", "hf-depth", {})
    assert exc.value.field == "depth_net.path"
    with pytest.raises(InputError) as exc:
        registry.create("depth_net", "hf-depth", {"path": str(tmp_path), "kind": "inverse"})
    assert exc.value.field == "depth_net.kind"


# --- rgb fuser -----------------------------------------------------------------------------
def _inputs(**kw):
    z = np.zeros((4, 5), np.float32)
    return FusionInputs(mmwave_depth=z * np.nan, mmwave_confidence=z, **kw)


def test_rgb_fuser_metric_passes_through(registry):
    fuser = registry.create("fuser", "rgb", {})
    net = np.linspace(1, 5, 20, dtype=np.float32).reshape(4, 5)
    net[0, 0] = np.nan
    out = fuser.fuse(_inputs(net_depth=net, net_kind="metric"))
    np.testing.assert_array_equal(out.depth, net)
    assert out.confidence[0, 0] == 0 and out.confidence[1, 1] == 1
    assert out.source[0, 0] == 0 and out.source[1, 1] == 1  # none / rgb


@pytest.mark.parametrize("kind", ["relative-disparity", "relative-depth"])
def test_rgb_fuser_oracle_alignment_recovers_affine_nets(kind, registry):
    fuser = registry.create("fuser", "rgb", {})
    gt = np.linspace(1.0, 6.0, 20).reshape(4, 5)
    dom = 1.0 / gt if kind == "relative-disparity" else gt
    net = ((dom - 0.1) / 0.37).astype(np.float32)  # net = (domain - t) / s: s = 0.37, t = 0.1
    out = fuser.fuse(_inputs(net_depth=net, net_kind=kind, oracle_depth=gt.astype(np.float32)))
    np.testing.assert_allclose(out.depth, gt, rtol=1e-5)
    with pytest.raises(InputError, match="oracle"):
        fuser.fuse(_inputs(net_depth=net, net_kind=kind))


def test_rgb_fuser_needs_the_net(registry):
    with pytest.raises(InputError):
        registry.create("fuser", "rgb", {}).fuse(_inputs())


# --- the pipeline --------------------------------------------------------------------------
def test_run_with_rgb_fuser_writes_image_net_depth_and_metrics(tmp_path, cli, random_weights):
    out = tmp_path / "out"
    res = cli(["run", "one-wall", "--fuser", "rgb", *SMALL,
               "--set", f"depth_net.weights={random_weights / 'rand.safetensors'}",
               "--set", "render.spp=2", "--set", f"render.cache_dir={tmp_path / 'cache'}",
               "--out", out])
    assert res.returncode == 0, res.stderr
    import cv2

    rgb = cv2.imread(str(out / "rgb.png"), cv2.IMREAD_UNCHANGED)
    assert rgb.shape == (108, 192, 3) and rgb.dtype == np.uint8
    net = np.load(out / "net_depth.npy")
    png = cv2.imread(str(out / "net_depth.png"), cv2.IMREAD_UNCHANGED)
    assert png.dtype == np.uint16
    np.testing.assert_allclose(png / 1000.0, net, atol=5e-4)
    np.testing.assert_array_equal(np.load(out / "depth.npy"), net)  # the rgb fuser is the net
    m = json.loads((out / "metrics.json").read_text())
    for key in ("abs_rel", "sq_rel", "rmse_m", "rmse_log", "delta1", "delta2", "delta3",
                "depth_mae_m", "depth_rmse_m"):
        assert key in m
    assert m["oracle_aligned"] is False and m["net_kind"] == "metric" and m["depth_net"] == "roomdepth"
    gt = np.load(out / "depth_gt.npy")
    assert m["abs_rel"] == pytest.approx(float(np.mean(np.abs(net - gt) / gt)), rel=1e-5)
    assert "delta1" in m["regions"]["wall"]
    assert any((tmp_path / "cache").glob("render-*.npz"))  # rendered once, cached



def test_train_depthnet_bad_arguments_one_line(tmp_path, cli, capsys):
    from mmfusion.cli import main

    res = cli(["train-depthnet", "--out", tmp_path / "t", "--images", "0"])
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "--images" in res.stderr
    for args, field in ((["--epochs", "-1"], "--epochs"), (["--lr", "0"], "--lr"),
                        (["--silog-lambda", "1.5"], "--silog-lambda"),
                        (["--silog-lambda", "nan"], "--silog-lambda"), (["--workers", "0"], "--workers"),
                        (["--width-mult", "0.1"], "--width-mult"), (["--width-mult", "nan"], "--width-mult"),
                        (["--width-mult", "1.1"], "--width-mult"),  # not a multiple of 0.25
                        (["--width-mult", "3"], "--width-mult"),  # 3: 7.8 M parameters, over 5 M
                        (["--seed", "100"], "--seed"), (["--images", "4", "--batch", "8"], "--batch"),
                        (["--init", str(tmp_path / "none.safetensors")], "--init"),
                        (["--rooms-version", "3"], "--rooms-version")):
        assert main(["train-depthnet", "--out", str(tmp_path / "t"), *args]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and field in err
    assert not (tmp_path / "t").exists()


def test_wider_net_doubles_every_layer_and_loads_with_its_width(tmp_path):
    """``RoomDepthNet(2)`` has twice the channels at every stride and about four times the
    parameters (each 1x1 and full 3x3 weight grows with the product of two channel counts);
    its weights load back as a width-2 net that gives the same output."""
    from safetensors.torch import save_file

    from mmfusion.vision.roomdepth import MAX_PARAMETERS, WIDTHS, n_parameters

    torch.manual_seed(1)
    base, wide = RoomDepthNet(), RoomDepthNet(2.0).eval()
    assert wide.stem[0].out_channels == 2 * WIDTHS[0] and wide.context[0].in_channels == 2 * WIDTHS[-1]
    assert wide.head.in_channels == 2 * base.head.in_channels
    assert 3.5 < n_parameters(wide) / n_parameters(base) < 4.0 and n_parameters(wide) <= MAX_PARAMETERS
    path = tmp_path / "wide.safetensors"
    save_file({k: v.contiguous() for k, v in wide.state_dict().items()}, str(path))
    back = load_net(path)
    assert back.width == 2.0
    x = torch.rand(1, 3, 90, 160)
    with torch.no_grad():
        assert torch.equal(back(x), wide(x))
    # 1.5: the stem's 36 channels round to 32, as 1.25's do; the deeper layers tell them apart
    for w in (1.25, 1.5):
        save_file({k: v.contiguous() for k, v in RoomDepthNet(w).state_dict().items()}, str(path))
        assert load_net(path).width == w


def _random_bn_net(width: float, seed: int) -> RoomDepthNet:
    """A random net whose batch norms have non-trivial running statistics and affine terms."""
    torch.manual_seed(seed)
    net = RoomDepthNet(width)
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.5, 0.5)
                m.running_var.uniform_(0.5, 2.0)
                m.weight.uniform_(0.5, 1.5)
                m.bias.uniform_(-0.2, 0.2)
        net.head.weight.normal_(0.0, 0.05)
    return net.eval()


@pytest.mark.parametrize("w_to", [1.25, 2.0])
def test_widened_weights_compute_the_same_depth(w_to):
    """Widening (zero blocks from new channels into old ones) keeps the net's function: the
    wide net's log-depth equals the narrow net's within float rounding (1e-4 in ln z, i.e.
    0.01 % of the depth), and the weights it starts at zero still receive gradient."""
    from mmfusion.vision.widen import widen_state

    narrow = _random_bn_net(1.0, 3)
    wide = RoomDepthNet(w_to)
    wide.load_state_dict(widen_state(narrow.state_dict(), 1.0, w_to))
    wide.eval()
    x = torch.rand(2, 3, 90, 160)
    with torch.no_grad():
        a, b = narrow(x), wide(x)
    assert a.abs().max() > 1e-3  # the head is not zero: a real comparison
    assert (a - b).abs().max() < 1e-4
    wide.train()
    wide(x).mean().backward()
    old = narrow.head.in_channels
    assert wide.head.weight[0, old:].abs().max() == 0
    assert wide.head.weight.grad[0, old:].abs().sum() > 0


def test_init_of_a_wider_net_is_refused_a_narrower_one_widened(tmp_path):
    from safetensors.torch import save_file

    from mmfusion.vision.training import TrainSpec, train

    rng = np.random.default_rng(0)
    data = {"rgb": rng.integers(0, 256, (4, 36, 48, 3), dtype=np.uint8),
            "depth": rng.uniform(1.0, 5.0, (4, 36, 48)).astype(np.float32)}
    path = tmp_path / "wide.safetensors"
    save_file({k: v.contiguous() for k, v in RoomDepthNet(2.0).state_dict().items()}, str(path))
    with pytest.raises(InputError, match="--init") as err:
        train(data, tmp_path / "run", TrainSpec(epochs=1, batch=4, width=1.0, init=path))
    assert "\n" not in str(err.value)
    assert not (tmp_path / "run" / "checkpoint.pt").exists()
    narrow = _random_bn_net(1.0, 4)
    save_file({k: v.contiguous() for k, v in narrow.state_dict().items()}, str(path))
    (tmp_path / "run2").mkdir()
    net, log = train(data, tmp_path / "run2", TrainSpec(epochs=1, batch=4, width=2.0, init=path, lr=1e-12))
    assert net.width == 2.0 and len(log["epochs"]) == 1
    # the widened start: the old channels' weights are the narrow net's
    assert torch.allclose(net.stem[0].weight[:narrow.stem[0].out_channels], narrow.stem[0].weight, atol=1e-9)


def test_hf_depth_corrupt_weights_one_line(tiny_dpt, registry, tmp_path):
    """A model folder whose weights file is truncated is refused naming depth_net.path."""
    import shutil

    bad = tmp_path / "bad-dpt"
    shutil.copytree(tiny_dpt, bad)
    w = bad / "model.safetensors"
    assert w.is_file()
    w.write_bytes(w.read_bytes()[:100])
    with pytest.raises(InputError) as exc:
        registry.create("depth_net", "hf-depth", {"path": str(bad)})
    assert exc.value.field == "depth_net.path"

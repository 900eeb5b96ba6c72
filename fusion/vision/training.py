"""Training the ``roomdepth`` net (:mod:`mmfusion.vision.roomdepth`) from scratch.

Loss: the scale-invariant log error of Eigen et al. 2014 with lambda = 0.85 (as in BTS /
AdaBins; lambda < 1 keeps a share of the absolute log-scale error, so the net stays
metric), g = ln z_pred - ln z_true over valid pixels,

    L_silog = sqrt(mean(g^2) - 0.85 mean(g)^2),

plus the L1 norm of the image gradients of g (sharp depth edges), both per image and
averaged over the batch. Optimiser AdamW, one-cycle learning-rate schedule over all
epochs. Augmentation: horizontal flip (depth flips with the image) and an exposure gain
exp(N(0, 0.2)) with a per-channel white-balance jitter exp(N(0, 0.05)), and on half the
images a Gaussian blur (sigma 0.4-1.2 px): the training renders have few samples per pixel
and are noisier than a pipeline image, which has many and is area-downsampled to the net's
size.

Everything random is drawn from generators seeded by (seed, epoch), so a run resumed from
the checkpoint of epoch e continues exactly as the uninterrupted run would.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from mmfusion.errors import InputError
from mmfusion.vision.roomdepth import MAX_DEPTH_M, MIN_DEPTH_M, RoomDepthNet

SILOG_LAMBDA = 0.85
"""Default lambda of the scale-invariant log loss (``train-depthnet --silog-lambda``)."""
GRAD_WEIGHT = 0.5


def _run_record(spec, n: int) -> dict:
    """The settings a checkpoint records beside ``n_images``/``epochs_total``/``silog_lambda``
    /``width``, each of which a resume must share: the batch size, peak learning rate,
    weight decay, seed and the starting weights' sha256 ("" = random)."""
    return {"batch": int(spec.batch), "lr": float(spec.lr), "weight_decay": float(spec.weight_decay),
            "seed": int(spec.seed), "init_sha256": spec.init_sha256() or ""}


def _as_plain(v):
    """A checkpoint value as a plain Python number or string (tensors from older saves)."""
    return v.item() if hasattr(v, "item") else v


@dataclass(frozen=True)
class TrainSpec:
    """Hyper-parameters: epochs, batch size, peak learning rate, weight decay, seed,
    optional starting weights ``init`` (a fine-tune; ``None`` = random initialisation) and
    the loss's ``silog_lambda`` and the net's ``width``."""

    epochs: int = 20
    batch: int = 8
    lr: float = 2e-3
    weight_decay: float = 1e-4
    seed: int = 0
    init: Path | None = None
    silog_lambda: float = SILOG_LAMBDA
    """lambda of the scale-invariant log loss: 1 ignores each image's overall scale error,
    0 weighs it fully (the plain RMS log error)."""
    width: float = 1.0
    """Width multiplier of the net (:class:`RoomDepthNet`); an ``init`` of a smaller width
    is widened without changing its output (:func:`mmfusion.vision.widen.widen_state`), a
    larger one is refused."""

    def init_sha256(self) -> str | None:
        """sha256 of the starting weights (recorded so a fine-tune can be reproduced)."""
        from mmfusion.vision.roomdepth import sha256_of

        return sha256_of(self.init) if self.init is not None else None


def depth_loss(logd: torch.Tensor, depth: torch.Tensor, lam: float = SILOG_LAMBDA) -> torch.Tensor:
    """Loss of predicted log-depth ``[B, 1, H, W]`` against depth ``[B, H, W]`` [m]
    (NaN / non-positive = no target), with the scale-invariant log loss's ``lam``."""
    valid = torch.isfinite(depth) & (depth > MIN_DEPTH_M) & (depth < MAX_DEPTH_M)
    target = torch.log(torch.where(valid, depth, torch.ones_like(depth)))
    g = torch.where(valid, logd[:, 0] - target, torch.zeros_like(target))
    n = valid.sum(dim=(1, 2)).clamp(min=1)
    m1 = g.sum(dim=(1, 2)) / n
    m2 = (g * g).sum(dim=(1, 2)) / n
    silog = torch.sqrt((m2 - lam * m1 * m1).clamp(min=1e-8))
    vx = valid[:, :, 1:] & valid[:, :, :-1]
    vy = valid[:, 1:, :] & valid[:, :-1, :]
    gx = (g[:, :, 1:] - g[:, :, :-1]).abs() * vx
    gy = (g[:, 1:, :] - g[:, :-1, :]).abs() * vy
    grad = (gx.sum(dim=(1, 2)) + gy.sum(dim=(1, 2))) / (vx.sum(dim=(1, 2)) + vy.sum(dim=(1, 2))).clamp(min=1)
    return (silog + GRAD_WEIGHT * grad).mean()


def _augment(rgb: np.ndarray, depth: np.ndarray, rng: np.random.Generator
             ) -> tuple[torch.Tensor, torch.Tensor]:
    """A batch ``[B, H, W, 3] uint8`` / ``[B, H, W]`` -> tensors, flipped and re-exposed."""
    x = torch.from_numpy(rgb).permute(0, 3, 1, 2).float() / 255.0
    y = torch.from_numpy(np.ascontiguousarray(depth))
    b = x.shape[0]
    flip = torch.from_numpy(rng.random(b) < 0.5)
    x[flip] = x[flip].flip(-1)
    y[flip] = y[flip].flip(-1)
    gain = np.exp(rng.normal(0.0, 0.2, size=(b, 1, 1, 1)) + rng.normal(0.0, 0.05, size=(b, 3, 1, 1)))
    x = (x * torch.from_numpy(gain).float()).clamp(0.0, 1.0)
    blur = torch.from_numpy(rng.random(b) < 0.5)
    if blur.any():
        from kornia.filters import gaussian_blur2d

        sigma = float(rng.uniform(0.4, 1.2))
        x[blur] = gaussian_blur2d(x[blur], (5, 5), (sigma, sigma))
    return x, y


def _state_path(out: Path) -> Path:
    return Path(out) / "checkpoint.pt"


def train(data: dict, out: Path, spec: TrainSpec,
          on_step: Callable[[int, int, float], None] | None = None,
          on_epoch: Callable[[int, float], None] | None = None) -> tuple[RoomDepthNet, dict]:
    """Train on ``data`` (``rgb [N,H,W,3] uint8``, ``depth [N,H,W]``), checkpointing to
    ``out/checkpoint.pt`` after every epoch and resuming from it when present.

    ``on_step(epoch, step, loss)`` and ``on_epoch(epoch, mean_loss)`` report progress.
    Returns the net (eval mode) and a log ``{"epochs": [...], "train_s": float}``.
    """
    n = int(data["rgb"].shape[0])
    if n < spec.batch:
        raise InputError("--images", f"needs at least one batch ({spec.batch}) of images, got {n}")
    torch.manual_seed(spec.seed)
    net = RoomDepthNet(spec.width)
    if spec.init is not None:
        from mmfusion.vision.roomdepth import load_state, width_of
        from mmfusion.vision.widen import widen_state

        init = load_state(spec.init, field="--init")
        w_init = width_of(init)
        if w_init != spec.width and init.keys() == net.state_dict().keys():
            init = widen_state(init, w_init, spec.width, seed=spec.seed)  # narrower: widened
        try:
            net.load_state_dict(init)
        except RuntimeError as exc:
            first = str(exc).splitlines()[0]
            raise InputError("--init", f"{spec.init}: not roomdepth weights ({first})") from None
    opt = torch.optim.AdamW(net.parameters(), lr=spec.lr, weight_decay=spec.weight_decay)
    steps_per_epoch = n // spec.batch
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=spec.lr, total_steps=spec.epochs * steps_per_epoch, pct_start=0.15)
    log = {"epochs": [], "train_s": 0.0}
    start = 0
    ck = _state_path(out)
    if ck.is_file():
        state = torch.load(str(ck), map_location="cpu", weights_only=True)
        run = _run_record(spec, n)
        # checkpoints written before a setting was recorded take the current value for it
        differs = [k for k, v in run.items() if k in state and _as_plain(state[k]) != v]
        if (int(state["n_images"]) != n or int(state["epochs_total"]) != spec.epochs
                or float(state.get("silog_lambda", SILOG_LAMBDA)) != spec.silog_lambda
                or float(state.get("width", 1.0)) != spec.width or differs):
            raise InputError("--out", f"{ck} is from a run with other settings "
                             f"({', '.join(differs) or '--images/--epochs/--silog-lambda/--width-mult'}); "
                             "rerun it with the same command or use another --out")
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["optim"])
        sched.load_state_dict(state["sched"])
        start = int(state["epoch"])
        log = {"epochs": [float(v) for v in state["epoch_loss"].tolist()], "train_s": float(state["train_s"])}
    for epoch in range(start, spec.epochs):
        t0 = time.perf_counter()
        net.train()
        rng = np.random.default_rng(np.random.SeedSequence([spec.seed, epoch, 0x7EA1]))
        order = rng.permutation(n)
        losses = []
        for step in range(steps_per_epoch):
            idx = np.sort(order[step * spec.batch:(step + 1) * spec.batch])
            x, y = _augment(data["rgb"][idx], data["depth"][idx], rng)
            loss = depth_loss(net(x), y, spec.silog_lambda)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            losses.append(float(loss.detach()))
            if on_step:
                on_step(epoch, step, losses[-1])
        log["epochs"].append(float(np.mean(losses)))
        log["train_s"] += time.perf_counter() - t0
        from mmfusion.io.atomic import write_atomic

        state = {"model": net.state_dict(), "optim": opt.state_dict(), "sched": sched.state_dict(),
                 "epoch": epoch + 1, "n_images": n, "epochs_total": spec.epochs,
                 "silog_lambda": spec.silog_lambda, "width": spec.width,
                 "epoch_loss": torch.tensor(log["epochs"]), "train_s": log["train_s"],
                 **_run_record(spec, n)}
        write_atomic(ck, lambda fh, s=state: torch.save(s, fh))
        if on_epoch:
            on_epoch(epoch, log["epochs"][-1])
    net.eval()
    return net, log


def weights_meta(net: RoomDepthNet) -> dict:
    """What every roomdepth weights record says about the net itself."""
    from mmfusion.vision.roomdepth import NET_HEIGHT, NET_WIDTH, n_parameters

    return {"name": "roomdepth", "output": "log-depth ln(z / 1 m) of the first opaque surface",
            "net_size": [NET_WIDTH, NET_HEIGHT], "parameters": n_parameters(net), "width": net.width}


def save_weights(net: RoomDepthNet, path: Path, meta: dict) -> str:
    """Write the net's weights as safetensors and ``<stem>.json`` (sha256 + ``meta``).
    Returns the sha256."""
    import json

    from safetensors.torch import save

    from mmfusion.io.atomic import write_bytes, write_text
    from mmfusion.vision.roomdepth import sha256_of

    state = {k: v.detach().contiguous() for k, v in net.state_dict().items()}
    path = Path(path)
    write_bytes(path, save(state, metadata={"name": "roomdepth", "output": "log-depth"}))
    digest = sha256_of(path)
    doc = {"sha256": digest, **meta}
    write_text(path.with_suffix(".json"), json.dumps(doc, indent=2, sort_keys=True) + "\n")
    return digest


@torch.no_grad()
def evaluate(net: RoomDepthNet, rgb: np.ndarray, depth: np.ndarray) -> dict:
    """AbsRel, delta1 and the other standard metrics of the net on ``rgb [N,H,W,3]``
    against ``depth [N,H,W]`` [m], pooled over all valid pixels of all images."""
    from mmfusion.metrics import depth_metrics
    from mmfusion.vision.roomdepth import predict_depth

    preds = np.stack([predict_depth(net, im) for im in rgb])
    return depth_metrics(preds, depth)

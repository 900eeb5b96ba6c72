"""``mmfusion train-depthnet``: regenerate the procedural training data and train ``roomdepth``.

Three stages, each resumable: (1) render ``--images`` training rooms and ``--val-images``
held-out rooms into ``OUT/data`` (shards; complete shards are kept), (2) train, writing
``OUT/checkpoint.pt`` after every epoch and resuming from it, (3) write
``OUT/roomdepth.safetensors`` with ``OUT/roomdepth.json`` (sha256, the command's settings,
training time, validation metrics). Copy both into ``datasets/weights/`` to ship them.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from mmfusion.errors import InputError

HELP = "render procedural rooms and train the built-in roomdepth net (resumable)"


def add_arguments(p) -> None:
    from mmfusion.vision.procedural import ROOMS_VERSION

    p.add_argument("--out", required=True, help="working folder (data shards, checkpoint, weights)")
    p.add_argument("--images", type=int, default=2400, help="training rooms (default 2400)")
    p.add_argument("--val-images", type=int, default=200, help="held-out validation rooms (default 200)")
    p.add_argument("--epochs", type=int, default=24, help="epochs (default 24)")
    p.add_argument("--seed", type=int, default=0, help="seed of rooms, renders and training (default 0)")
    p.add_argument("--batch", type=int, default=8, help="batch size (default 8)")
    p.add_argument("--lr", type=float, default=2e-3, help="peak learning rate (default 2e-3)")
    p.add_argument("--spp", type=int, default=8, help="render samples per pixel (default 8)")
    p.add_argument("--rooms-version", type=int, default=ROOMS_VERSION, metavar="V",
                   help="procedural generator version (default 2; 1 = the shipped weights' rooms)")
    p.add_argument("--threads", type=int, default=1, help="torch and Dr.Jit CPU threads (default 1)")
    p.add_argument("--workers", type=int, default=1,
                   help="processes rendering the rooms at once, one 50-room shard each, each with "
                        "--threads Dr.Jit threads (default 1; the rooms are the same either way)")
    p.add_argument("--silog-lambda", type=float, default=None, metavar="L",
                   help="lambda of the scale-invariant log loss in [0, 1]: lower weighs each "
                        "image's overall scale error more (default 0.85)")
    p.add_argument("--width-mult", type=float, default=1.0, metavar="W",
                   help="width multiplier of the net's channels, a multiple of 0.25 (default 1, the "
                        "shipped net; 2 has 3.5 M parameters); --init weights of a smaller width are "
                        "widened without changing their output, of a larger one refused")
    p.add_argument("--init", default=None, metavar="WEIGHTS",
                   help="start from these roomdepth weights (.safetensors/.pt) instead of random "
                        "ones, e.g. to fine-tune the shipped net (default: from scratch)")


def _check(args) -> None:
    from mmfusion.vision.procedural import check_version

    check_version(args.rooms_version)
    for name, lo in (("images", 1), ("val_images", 0), ("epochs", 1), ("seed", 0), ("batch", 1),
                     ("spp", 1), ("threads", 1), ("workers", 1)):
        val = getattr(args, name)
        if val < lo:
            raise InputError(f"--{name.replace('_', '-')}", f"must be an integer >= {lo}, got {val}")
    from mmfusion.vision.depth_data import MAX_SEED, ROOMS_PER_SEED

    if args.seed > MAX_SEED:
        raise InputError("--seed", f"must be <= {MAX_SEED} (higher seeds' training rooms are the "
                                   "validation rooms of seed 0 and up)")
    if args.batch > args.images:
        raise InputError("--batch", f"must be <= --images ({args.images}), got {args.batch}")
    if args.init is not None and not Path(args.init).is_file():
        raise InputError("--init", f"no such file: {args.init}")
    if args.images >= ROOMS_PER_SEED:
        raise InputError("--images", f"must be < {ROOMS_PER_SEED} "
                                     "(training and validation seeds stay disjoint)")
    if not args.lr > 0:
        raise InputError("--lr", f"must be > 0, got {args.lr}")
    if args.silog_lambda is not None and not 0.0 <= args.silog_lambda <= 1.0:
        raise InputError("--silog-lambda", f"must be in [0, 1], got {args.silog_lambda}")
    from mmfusion.vision.roomdepth import MAX_PARAMETERS, WIDTH_RANGE, WIDTH_STEP, RoomDepthNet, n_parameters

    lo, hi = WIDTH_RANGE
    if not (lo <= args.width_mult <= hi and (args.width_mult / WIDTH_STEP).is_integer()):
        raise InputError("--width-mult", f"must be a multiple of {WIDTH_STEP:g} in [{lo:g}, {hi:g}], "
                                         f"got {args.width_mult}")
    if n_parameters(RoomDepthNet(args.width_mult)) > MAX_PARAMETERS:
        raise InputError("--width-mult", f"{args.width_mult} gives a net over {MAX_PARAMETERS:,} parameters")


def main(args) -> int:
    import torch
    from tqdm import tqdm

    from mmfusion.vision.depth_data import DataSpec, build_split, load_split
    from mmfusion.vision.procedural import ROOMS_VERSION
    from mmfusion.vision.roomdepth import NET_HEIGHT, NET_WIDTH
    from mmfusion.vision.training import SILOG_LAMBDA, TrainSpec, evaluate, save_weights, train, weights_meta

    _check(args)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("--out", f"cannot create {out} ({exc.strerror or exc})") from None
    torch.set_num_threads(args.threads)
    import drjit

    drjit.set_thread_count(args.threads)  # Mitsuba's LLVM backend (DRJIT_NUM_THREADS is not read)
    tty = sys.stderr.isatty()
    spec = DataSpec(width=NET_WIDTH, height=NET_HEIGHT, spp=args.spp, rooms_version=args.rooms_version)

    t0 = time.perf_counter()
    total = args.images + args.val_images
    with tqdm(total=total, desc="render", unit="room", disable=not tty, file=sys.stderr) as bar:
        par = {"workers": args.workers, "threads": args.threads}
        train_paths = build_split(out / "data", "train", args.images, args.seed, spec, bar.update, **par)
        val_paths = build_split(out / "data", "val", args.val_images, args.seed, spec, bar.update, **par) \
            if args.val_images else []
    render_s = time.perf_counter() - t0
    print(f"data: {args.images} training + {args.val_images} validation rooms at "
          f"{spec.width}x{spec.height}, {spec.spp} spp ({render_s:.0f} s)", flush=True)

    data = load_split(train_paths)
    lam = SILOG_LAMBDA if args.silog_lambda is None else float(args.silog_lambda)
    tspec = TrainSpec(epochs=args.epochs, batch=args.batch, lr=args.lr, seed=args.seed,
                      init=Path(args.init) if args.init else None, silog_lambda=lam,
                      width=float(args.width_mult))
    steps = args.epochs * (args.images // args.batch)
    bar = tqdm(total=steps, desc="train", unit="step", disable=not tty, file=sys.stderr)

    def on_step(epoch, step, loss):
        if bar.n == 0 and (epoch or step):  # resumed
            bar.update(epoch * (args.images // args.batch))
        bar.update(1)
        bar.set_postfix_str(f"epoch {epoch + 1} loss {loss:.3f}")

    def on_epoch(epoch, loss):
        if not tty:
            print(f"epoch {epoch + 1}/{args.epochs}: loss {loss:.4f}", flush=True)

    net, log = train(data, out, tspec, on_step, on_epoch)
    bar.close()
    meta = {
        **weights_meta(net),
        "command": (f"mmfusion train-depthnet --out {args.out} --images {args.images} "
                    f"--val-images {args.val_images} --epochs {args.epochs} --seed {args.seed} "
                    f"--batch {args.batch} --lr {args.lr} --spp {args.spp} --threads {args.threads}"
                    + (f" --silog-lambda {lam}" if args.silog_lambda is not None else "")
                    + (f" --width-mult {args.width_mult:g}" if args.width_mult != 1.0 else "")
                    + (f" --init {args.init}" if args.init else "")
                    + (f" --rooms-version {args.rooms_version}"
                       if args.rooms_version != ROOMS_VERSION else "")),
        "rooms_version": args.rooms_version,
        "silog_lambda": lam,
        "images": args.images, "epochs": args.epochs, "seed": args.seed,
        "init_sha256": tspec.init_sha256(),
        "render_s": round(render_s, 1), "train_s": round(log["train_s"], 1),
        "epoch_loss": [round(v, 5) for v in log["epochs"]],
    }
    if val_paths:
        val = load_split(val_paths)
        meta["val"] = {k: round(float(v), 4) for k, v in evaluate(net, val["rgb"], val["depth"]).items()}
        print("validation ({} rooms): AbsRel {abs_rel:.3f}, delta1 {delta1:.3f}, RMSE {rmse_m:.3f} m"
              .format(args.val_images, **meta["val"]), flush=True)
    digest = save_weights(net, out / "roomdepth.safetensors", meta)
    print(f"weights: {out / 'roomdepth.safetensors'} (sha256 {digest})")
    return 0

"""Train roomdepth on shards already rendered by several ``train-depthnet`` runs.

``mmfusion train-depthnet`` renders the rooms of one ``--seed``; this trains on the
``train-*.npz`` shards of several of its ``OUT/data`` folders together (their rooms'
seeds are recorded in the shards and in the output's JSON), with the same trainer,
checkpointing and resuming (rerun the same command), and writes ``OUT/roomdepth.safetensors``
with its ``.json`` like the CLI. ``--val DIR`` scores the weights of every epoch on the
``val-*.npz`` shards of DIR (AbsRel / delta1 printed), without touching training.

Run: ``python scripts/train_on_shards.py --out DIR --data D1 [D2 ...] [--val DIR]
[--epochs E] [--lr LR] [--seed S] [--width-mult W] [--init WEIGHTS] [--threads T]``.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    import torch

    from mmfusion.vision.depth_data import load_split
    from mmfusion.vision.roomdepth import RoomDepthNet
    from mmfusion.vision.training import TrainSpec, evaluate, save_weights, train, weights_meta

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--data", nargs="+", required=True, help="folders holding train-*.npz shards")
    p.add_argument("--val", default=None, help="folder holding val-*.npz shards, scored every epoch")
    p.add_argument("--epochs", type=int, default=6)
    p.add_argument("--lr", type=float, default=5e-4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--width-mult", type=float, default=1.0)
    p.add_argument("--init", default=None)
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    paths = [f for d in args.data for f in sorted(Path(d).glob("train-*.npz"))]
    if not paths:
        print("--data: no train-*.npz shards in " + " ".join(args.data), file=sys.stderr)
        return 2
    data = load_split(paths)
    val = load_split(sorted(Path(args.val).glob("val-*.npz"))) if args.val else None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    spec = TrainSpec(epochs=args.epochs, lr=args.lr, seed=args.seed, width=args.width_mult,
                     init=Path(args.init) if args.init else None)
    t0 = time.perf_counter()
    scores = []

    def on_epoch(epoch, loss):
        line = f"epoch {epoch + 1}/{args.epochs}: loss {loss:.4f} ({time.perf_counter() - t0:.0f} s)"
        if val is not None:
            net = RoomDepthNet(args.width_mult)
            net.load_state_dict(torch.load(str(out / "checkpoint.pt"), weights_only=True)["model"])
            m = evaluate(net.eval(), val["rgb"], val["depth"])
            scores.append({"epoch": epoch + 1, "abs_rel": round(m["abs_rel"], 4),
                           "delta1": round(m["delta1"], 4)})
            line += f", validation AbsRel {m['abs_rel']:.4f} delta1 {m['delta1']:.4f}"
        print(line, flush=True)

    net, log = train(data, out, spec, on_epoch=on_epoch)
    seeds = np.sort(np.asarray(data["seeds"]).astype(np.int64))
    cuts = np.flatnonzero(np.diff(seeds) != 1) + 1
    runs = [[int(r[0]), int(r[-1])] for r in np.split(seeds, cuts)]
    meta = {
        **weights_meta(net),
        "command": "python scripts/train_on_shards.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "images": int(seeds.size), "room_seeds_sha256": hashlib.sha256(seeds.tobytes()).hexdigest(),
        "room_seed_ranges": runs, "epochs": args.epochs, "seed": args.seed,
        "init_sha256": spec.init_sha256(), "train_s": round(log["train_s"], 1),
        "epoch_loss": [round(v, 5) for v in log["epochs"]], "val_per_epoch": scores,
    }
    digest = save_weights(net, out / "roomdepth.safetensors", meta)
    print(f"weights: {out / 'roomdepth.safetensors'} (sha256 {digest})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark: the ``fused`` and ``global-ls`` fusers per 640x360 frame, excluding the net.

Inputs are made once from a real pipeline run of ``conference-room`` at 640x360 (the
mmWave depth samples of its 64 x 64 beams, the camera, the device's up, so that the
floor plane and the edge-on panes run as in the bench), with a synthetic image (object
colours plus noise) and a synthetic net depth (ground truth with a wrong scale, shift and
a smooth drift) of the same size, so that the figure does not depend on a depth net. Only
``fuser.fuse`` is timed (sample alignment and the net are not), ``--repeat`` times after
one warm-up, for ``global-ls``, ``fused``, ``fused`` without its edge-on panes (their
cost, in the same run) and ``fused`` on the frame with its image darkened 50-fold (the
lights off: the dark panes, floor and ceiling run instead of the net's); the median is
printed with the ratio to the 100 ms target (below 1 meets it) and the machine's load
average (the CPUs are shared: read the figure with it).

Run: ``OMP_NUM_THREADS=1 python benchmarks/bench_fuser.py [--repeat N] [--threads T]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

TARGET_S = 0.100


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (kornia)")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    from mmfusion import api
    from mmfusion.fuse.align import samples_from_ranges
    from mmfusion.fusion_types import FusionInputs
    from mmfusion.registry import Registry

    r = api.run("conference-room", sets=["camera.width=640", "camera.height=360"])
    smp = samples_from_ranges(r.ranges, r.beams, r.setup.array_offset_m, r.setup.camera,
                              r.setup.array, r.config["radio"]["carrier_hz"])
    h, w = r.gt.depth_m.shape
    yy, xx = np.mgrid[0:h, 0:w] / np.array([h, w])[:, None, None]
    gt = np.nan_to_num(r.gt.depth_m, nan=10.0)
    net = (0.6 * gt * (1 + 0.15 * np.sin(2.5 * xx + 1) * np.cos(1.7 * yy)) + 0.4).astype(np.float32)
    rng = np.random.default_rng(0)
    rgb = np.clip(255 * (0.3 + 0.5 * (r.gt.object_id[..., None] % 7) / 7
                         + rng.normal(0, 0.02, (h, w, 3))), 0, 255).astype(np.uint8)
    inputs = FusionInputs(r.depth_px, np.isfinite(r.depth_px).astype(np.float32), rgb, net,
                          "metric", smp, r.setup.camera, up=r.scene.device.up_camera)
    reg = Registry()
    import os

    print(f"frame {w}x{h}, {smp.k} mmWave samples, torch threads {args.threads}, "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    dark = dataclasses.replace(inputs, rgb=(inputs.rgb // 50).astype(np.uint8))
    for label, name, opts, frame in (
            ("global-ls", "global-ls", {}, inputs), ("fused", "fused", {}, inputs),
            ("fused, no edge-on panes", "fused", {"edge_on_panes": False}, inputs),
            ("fused, lights off", "fused", {}, dark)):
        fuser = reg.create("fuser", name, opts)
        fuser.fuse(frame)  # warm-up
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            fuser.fuse(frame)
            times.append(time.perf_counter() - t0)
        med = float(np.median(times))
        print(f"{label:24s} median {1e3 * med:7.1f} ms  (min {1e3 * min(times):.1f} ms)  "
              f"ratio to {1e3 * TARGET_S:.0f} ms target: {med / TARGET_S:.2f}")


if __name__ == "__main__":
    main()

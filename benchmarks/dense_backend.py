"""Training step time of the ResUNet on ocnn's sparse convolutions against the dense backend.

The dense backend (``mech2ep.nn.dense``) computes the same function with the same parameters
(conv3d on the batch's bounding-box grid, read back at the non-empty voxels), so the two are
two ways of training one model. A step is voxelisation (+ the dense layout for dense) +
forward + per-point MSE + backward + AdamW (lr 1e-3, wd 0.01), on batches of ``--batch-size``
synthetic hearts (``benchmarks/train.py``'s ``heart_cloud``) of ``--points`` points, scaled so
that their lattice spacing is the voxel size (``--voxel-size`` mm, one voxel a point, like the
dp-3 mm datasets voxelised at dp: at 9,000 points the heart is 1.19 × the 90 × 64 × 70 mm
one). The two backends train identical copies of one initial model and their steps alternate
(which goes first alternates too), so load on a shared CPU falls on both alike.
Prints a table, writes JSON.

    python benchmarks/dense_backend.py [--sizes tiny,small] [--batch-size 8] [--points 9000]
        [--voxel-size 3] [--steps 5] [--warmup 2] [--threads 2] [--device cpu|cuda]
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from mech2ep.nn.dense import dense_forward, dense_layout
from mech2ep.nn.network import ResUNet, network_config
from mech2ep.nn.voxel import voxelise
from train import heart_spacing, make_batch, sync, timing_malloc

BACKENDS = ("sparse", "dense")


def measure_size(
    args: argparse.Namespace, size: str, device: torch.device, batches: list[dict]
) -> dict:
    """Median step times of both backends for one network size."""
    torch.manual_seed(0)
    base = ResUNet(network_config(size).model_copy(update={"in_channels": 15})).to(device)
    nets = {name: copy.deepcopy(base).train() for name in BACKENDS}
    opts = {
        name: torch.optim.AdamW(net.parameters(), lr=1e-3, weight_decay=0.01)
        for name, net in nets.items()
    }
    times: dict[str, dict[str, list[float]]] = {
        name: {"step": [], "voxelise": [], "layout": []} for name in BACKENDS
    }
    first = voxelise(batches[0]["points"], batches[0]["features"], batches[0]["batch"],
                     args.batch_size, args.voxel_size)  # fmt: skip
    layout = dense_layout(first.octree, first.depth)
    with torch.no_grad():
        base.eval()
        diff = float(
            (base(first.features, first.octree, first.depth) - dense_forward(base, first))
            .abs()
            .max()
        )

    def step(name: str, batch: dict[str, torch.Tensor]) -> tuple[float, float, float]:
        net, opt = nets[name], opts[name]
        sync(device)
        t0 = time.perf_counter()
        v = voxelise(batch["points"], batch["features"], batch["batch"], args.batch_size,
                     args.voxel_size)  # fmt: skip
        sync(device)
        t1 = time.perf_counter()
        if name == "dense":
            lay = dense_layout(v.octree, v.depth)
            sync(device)
            t2 = time.perf_counter()
            y = dense_forward(net, v, lay)
        else:
            t2 = t1
            y = net(v.features, v.octree, v.depth)
        loss = torch.nn.functional.mse_loss(v.to_points(y), batch["target"])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sync(device)
        return time.perf_counter() - t0, t1 - t0, t2 - t1

    for k in range(args.warmup + args.steps):
        order = BACKENDS if k % 2 == 0 else BACKENDS[::-1]
        for name in order:
            total, vox, lay = step(name, batches[k % len(batches)])
            if k >= args.warmup:
                times[name]["step"].append(total)
                times[name]["voxelise"].append(vox)
                times[name]["layout"].append(lay)
        print(f"  {size} step {k + 1}/{args.warmup + args.steps}", flush=True)
    row: dict = {
        "size": size,
        "parameters": sum(p.numel() for p in base.parameters()),
        "voxels": first.count,
        "voxels_per_sample": first.count / args.batch_size,
        "depth": first.depth,
        "dense_grid": [args.batch_size, *layout.shapes[first.depth]],
        "dense_cells": layout.cells,
        "occupancy": first.count / layout.cells,
        "eval_output_max_abs_diff": diff,
    }
    for name in BACKENDS:
        t = times[name]
        med = statistics.median(t["step"])
        row[name] = {
            "step_s_median": med,
            "step_s_min": min(t["step"]),
            "step_s_all": t["step"],
            "voxelise_s_median": statistics.median(t["voxelise"]),
            "layout_s_median": statistics.median(t["layout"]),
            "samples_per_s": args.batch_size / med,
        }
    row["dense_over_sparse_time"] = row["dense"]["step_s_median"] / row["sparse"]["step_s_median"]
    row["sparse_over_dense_speedup"] = 1.0 / row["dense_over_sparse_time"]
    return row


def report(rows: list[dict], args: argparse.Namespace) -> None:
    print(
        f"\ntraining step (voxelise + forward + backward + AdamW), batch {args.batch_size} × "
        f"{args.points} points at {args.voxel_size:g} mm, {args.threads} threads, median of "
        f"{args.steps} after {args.warmup}"
    )
    print(
        f"  {'size':6s} {'voxels/sample':>13s} {'grid':>16s} {'occup.':>7s} "
        f"{'sparse':>10s} {'dense':>10s} {'sparse':>9s} {'dense':>9s} {'dense/sparse':>12s}"
    )
    print(f"  {'':6s} {'':>13s} {'':>16s} {'':>7s} {'s/step':>10s} {'s/step':>10s} "
          f"{'samp/s':>9s} {'samp/s':>9s} {'time':>12s}")  # fmt: skip
    for r in rows:
        g = "×".join(str(s) for s in r["dense_grid"])
        s, d = r["sparse"], r["dense"]
        print(
            f"  {r['size']:6s} {r['voxels_per_sample']:13.0f} {g:>16s} "
            f"{100 * r['occupancy']:6.1f}% {s['step_s_median']:10.3f} {d['step_s_median']:10.3f} "
            f"{s['samples_per_s']:9.2f} {d['samples_per_s']:9.2f} "
            f"{r['dense_over_sparse_time']:11.2f}×"
        )
    for r in rows:
        print(
            f"  {r['size']}: voxelise {1e3 * r['sparse']['voxelise_s_median']:.0f} ms, dense "
            f"layout {1e3 * r['dense']['layout_s_median']:.0f} ms (in the dense step); eval "
            f"outputs differ by ≤ {r['eval_output_max_abs_diff']:.1e}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    parser.add_argument("--sizes", default="tiny,small")
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--points", type=int, default=9000)
    parser.add_argument("--voxel-size", type=float, default=3.0, help="mm")
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/dense_backend.json"))
    args = parser.parse_args()
    device = torch.device(args.device)
    torch.set_num_threads(args.threads)
    timing_malloc()
    rng = np.random.default_rng(0)
    batches = [make_batch(args.points, args.batch_size, rng, device) for _ in range(2)]
    scale = args.voxel_size / heart_spacing(args.points)
    for b in batches:
        b["points"] = b["points"] * scale
    load_before = os.getloadavg()
    print(
        f"{args.device} ({platform.processor() or 'cpu'}), torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads, load average {load_before[0]:.2f}",
        flush=True,
    )
    rows = [measure_size(args, size, device, batches) for size in args.sizes.split(",")]
    report(rows, args)
    machine = {
        "device": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu",
        "processor": platform.processor(),
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "cpu_count": os.cpu_count(),
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    result = {"machine": machine, "args": {k: str(v) for k, v in vars(args).items()}, "rows": rows}
    args.json.write_text(json.dumps(result, indent=2))
    print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()

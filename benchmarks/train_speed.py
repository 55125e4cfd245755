"""How fast training runs against what this CPU can do, and what each lever buys (issue 34).

Parts (``--part``, comma-separated):

peak
    The attainable GFLOP/s of this PyTorch build on this machine: a square GEMM (``--gemm-n``)
    and a 3×3×3 ``conv3d`` on a channels-last (8, C, 48, 32, 32) grid (the dense backend's
    shape at dp 3 mm), fp32 and bf16, on 1 and 2 threads; the best of ``--reps``.
step
    The floating-point work of one training step (forward + backward) of each of ``--sizes``
    on each of ``--backends``, counted by ``torch.utils.flop_counter`` from the shapes of the
    convolutions and matrix products as they execute (the dense backend's conv3d counts every
    grid cell, empty or not; ocnn's sparse one its 27 gathered neighbours a voxel), the step's
    time (median of ``--steps`` after ``--warmup``), and a ``torch.profiler`` table of the
    step's self time by layer kind with each kind's achieved GFLOP/s and its fraction of the
    ``peak`` part's figure. The batch is ``--batch-size`` real samples of ``--stores`` (the
    training augmentation, seed 0), else synthetic hearts (``benchmarks/train.py``).
inference
    One synthetic heart of ``--inference-points`` points at its lattice spacing, eval mode, no
    gradients, each of ``--inference-sizes`` on each of ``--inference-variants`` (backend ×
    precision; the first is the reference), taking turns; the time and the largest
    difference of the prediction from the reference's.
runs
    Real ``mech2ep train`` runs (dense backend), one subprocess per variant of ``--variants``
    (levers joined by ``+``: ``before``, the code of ``--before-src``, e.g. a git worktree of
    the commit before a change; ``default``, today's defaults; ``fp32``, ``bf16``,
    ``workers1``, ``voxel4.5``, ``seed1``), ``--epochs`` epochs of ``--samples`` samples each,
    for each of ``--sizes``; the variants take turns (``--rounds`` rounds, the order reversed
    every other round) so that a change of the machine's load falls on all of them alike.
    Reports samples/s of the last epoch (the first pays start-up) and the training loss of
    every epoch, as ratios against the first variant.

Prints tables, writes JSON (``--out``).

    python benchmarks/train_speed.py --part peak,step,inference --stores a.zarr b.zarr c.zarr d.zarr
    git worktree add /tmp/before <commit>
    python benchmarks/train_speed.py --part runs --stores a.zarr b.zarr c.zarr d.zarr \\
        --sizes tiny,small --variants before,fp32,default --before-src /tmp/before/src
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parent))

from mech2ep.nn.distributed import bf16_native

# --------------------------------------------------------------------------- the machine


def cpu_description() -> dict[str, Any]:
    """CPU model, the vector flags that decide PyTorch's kernels, cores and PyTorch's build."""
    flags: set[str] = set()
    model = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
            elif line.startswith("flags") and not flags:
                flags = set(line.split(":", 1)[1].split())
    except OSError:
        pass
    wanted = ("avx2", "fma", "avx512f", "avx512_bf16", "avx512_vnni", "avx_vnni", "amx_bf16")
    return {
        "cpu": model,
        "flags": [f for f in wanted if f in flags],
        "cores": os.cpu_count(),
        "torch": torch.__version__,
        "capability": torch.backends.cpu.get_cpu_capability(),
        "native_bf16": bf16_native(torch.device("cpu")),
    }


def _best(fn: Callable[[], object], reps: int) -> float:
    fn()
    fn()
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def peak(args: argparse.Namespace) -> list[dict[str, Any]]:
    """GEMM and conv3d GFLOP/s, fp32 and bf16, each thread count."""
    rows = []
    n = args.gemm_n
    grid = (8, 48, 32, 32)
    for threads in args.threads:
        torch.set_num_threads(threads)
        for dtype in (torch.float32, torch.bfloat16):
            a = torch.randn(n, n).to(dtype)
            b = torch.randn(n, n).to(dtype)
            t = _best(lambda a=a, b=b: a @ b, args.reps)
            rows.append(_peak_row("gemm", f"{n}x{n}", threads, dtype, 2.0 * n**3 / t))
            for c in args.conv_channels:
                x = torch.randn(grid[0], c, *grid[1:]).to(dtype)
                x = x.contiguous(memory_format=torch.channels_last_3d)
                w = torch.randn(c, c, 3, 3, 3).to(dtype)
                t = _best(lambda x=x, w=w: F.conv3d(x, w, padding=1), max(2, args.reps // 2))
                flops = 2.0 * 27 * c * c * float(np.prod(grid))
                rows.append(_peak_row("conv3d", f"{c}->{c}", threads, dtype, flops / t))
    return rows


def _peak_row(kind: str, shape: str, threads: int, dtype: torch.dtype, flops_per_s: float) -> dict:
    return {
        "kind": kind,
        "shape": shape,
        "threads": threads,
        "dtype": str(dtype).removeprefix("torch."),
        "gflops": flops_per_s / 1e9,
    }


def peak_of(rows: list[dict[str, Any]], kind: str, threads: int, dtype: str = "float32") -> float:
    """The best GFLOP/s of ``kind`` among the peak rows."""
    got = [
        r["gflops"]
        for r in rows
        if r["kind"] == kind and r["threads"] == threads and r["dtype"] == dtype
    ]
    return max(got) if got else float("nan")


# --------------------------------------------------------------------------- one step

#: profiler op name → layer kind (first match wins; "other" for the rest)
KINDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("conv3d", ("convolution", "conv3d", "mkldnn_conv", "conv_transpose")),
    ("gemm", ("aten::mm", "aten::addmm", "aten::bmm", "aten::matmul", "aten::linear")),
    ("gather/scatter", ("index", "scatter", "gather", "nonzero", "take", "put")),
    ("batch norm", ("batch_norm",)),
    ("optimiser", ("optimizer", "_foreach", "adam", "lerp", "addcdiv", "addcmul")),
    ("octree", ("octree", "ocnn", "morton", "xyz2key", "key2xyz", "search", "unique", "sort")),
    ("fill/copy", ("fill_", "zero_", "zeros", "copy_", "empty", "clone", "contiguous", "cat")),
    (
        "elementwise",
        (
            "relu",
            "threshold",
            "add",
            "mul",
            "sub",
            "div",
            "sigmoid",
            "mse",
            "pow",
            "sum",
            "mean",
            "neg",
            "exp",
            "sqrt",
            "where",
        ),
    ),
)
#: flop-counter op → kind
FLOP_KINDS = {
    "convolution": "conv3d",
    "convolution_backward": "conv3d",
    "mm": "gemm",
    "addmm": "gemm",
    "bmm": "gemm",
    "_scaled_mm": "gemm",
}


def kind_of(name: str) -> str:
    low = name.lower()
    for kind, keys in KINDS:
        if any(k in low for k in keys):
            return kind
    return "other"


def _batch(args: argparse.Namespace, seed: int = 0):
    """A fixed batch: real augmented samples of ``--stores`` or synthetic hearts."""
    from mech2ep.data.augment import TRAINING_DEFAULT, Augmentation
    from mech2ep.data.samples import SampleDataset, collate

    if args.stores:
        aug = Augmentation(**TRAINING_DEFAULT)
        data = SampleDataset(args.stores, augment=aug, seed=seed)
        picks = np.random.default_rng(seed).choice(len(data), args.batch_size, replace=False)
        b = collate([data[int(i)] for i in picks])
        from mech2ep.data.store import open_store

        dp = float(open_store(args.stores[0]).attrs.get("dp_mm", 3.0))
        return b.points, b.features, b.batch, b.target, dp
    from train import heart_spacing, make_batch

    n = args.points
    b = make_batch(n, args.batch_size, np.random.default_rng(seed), torch.device("cpu"))
    scale = args.voxel_size / heart_spacing(n)
    return b["points"] * scale, b["features"], b["batch"], b["target"], args.voxel_size


def _model(size: str, backend: str, voxel: float, feature_scale: float):
    from mech2ep.nn.model import Mech2epModel, ModelConfig
    from mech2ep.nn.network import network_config

    torch.manual_seed(0)
    config = ModelConfig(
        network=network_config(size), voxel_size=voxel, feature_scale=feature_scale
    )
    return Mech2epModel(config, backend=backend)


def step_part(args: argparse.Namespace, peaks: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """FLOPs, time and the profile of one training step, each size × backend."""
    from torch.profiler import ProfilerActivity, profile
    from torch.utils.flop_counter import FlopCounterMode

    from mech2ep.nn import dense

    if args.tile_sizes is not None:
        dense.TILE_SIZES = (
            () if args.tile_sizes == "none" else tuple(int(t) for t in args.tile_sizes.split(","))
        )
    threads = max(args.threads)
    torch.set_num_threads(threads)
    points, features, batch, target, voxel = _batch(args)
    scale = float(features.pow(2).mean().sqrt()) or 1.0
    rows = []
    for size in args.sizes:
        for backend in args.backends:
            model = _model(size, backend, args.voxel_size or voxel, scale)
            model.train()
            opt = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=0.01)
            bsz = int(batch.max()) + 1

            def step(model: torch.nn.Module = model, opt: Any = opt, bsz: int = bsz) -> None:
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=args.amp):
                    pred = model(points, features, batch, bsz).float()
                loss = F.mse_loss(pred, target)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()

            for _ in range(args.warmup):
                step()
            counter = FlopCounterMode(display=False)
            with counter:
                step()
            flops_by_kind: dict[str, float] = defaultdict(float)
            for op, count in counter.get_flop_counts().get("Global", {}).items():
                name = str(op).split(".")[1] if "." in str(op) else str(op)
                flops_by_kind[FLOP_KINDS.get(name, "other")] += float(count)
            times = []
            for _ in range(args.steps):
                t = time.perf_counter()
                step()
                times.append(time.perf_counter() - t)
            with profile(activities=[ProfilerActivity.CPU]) as prof:
                step()
            self_us: dict[str, float] = defaultdict(float)
            for event in prof.key_averages():
                self_us[kind_of(event.key)] += float(event.self_cpu_time_total)
            total_us = sum(self_us.values())
            median = statistics.median(times)
            flops = sum(flops_by_kind.values())
            kinds = []
            for kind, us in sorted(self_us.items(), key=lambda kv: -kv[1]):
                share = us / total_us if total_us else float("nan")
                kind_time = share * median
                row: dict[str, Any] = {"kind": kind, "share": share, "s": kind_time}
                if flops_by_kind.get(kind):
                    gflops = flops_by_kind[kind] / kind_time / 1e9
                    dtype = "bfloat16" if args.amp else "float32"
                    ref = peak_of(peaks, kind, threads, dtype) if peaks else float("nan")
                    row.update(gflop=flops_by_kind[kind] / 1e9, gflops=gflops, of_peak=gflops / ref)
                kinds.append(row)
            rows.append(
                {
                    "size": size,
                    "backend": backend,
                    "amp": bool(args.amp),
                    "tile_sizes": list(dense.TILE_SIZES),
                    "threads": threads,
                    "batch": bsz,
                    "points": len(points),
                    "parameters": sum(p.numel() for p in model.parameters()),
                    "gflop_per_step": flops / 1e9,
                    "step_s": median,
                    "samples_per_s": bsz / median,
                    "gflops": flops / median / 1e9,
                    "of_conv_peak": flops
                    / median
                    / 1e9
                    / peak_of(peaks, "conv3d", threads, "bfloat16" if args.amp else "float32")
                    if peaks
                    else float("nan"),
                    "kinds": kinds,
                }
            )
            print(_step_table(rows[-1]), flush=True)
    return rows


def _step_table(row: dict[str, Any]) -> str:
    head = (
        f"\n{row['size']} / {row['backend']}: {row['gflop_per_step']:.1f} GFLOP a step, "
        f"{row['step_s']:.3f} s ({row['samples_per_s']:.1f} samples/s), "
        f"{row['gflops']:.1f} GFLOP/s = {100 * row['of_conv_peak']:.0f} % of the "
        f"{'bf16' if row['amp'] else 'fp32'} conv3d peak; cubes {row['tile_sizes']}"
    )
    lines = [
        head,
        "| kind | share of the step | s | GFLOP | GFLOP/s | of peak |",
        "|---|---|---|---|---|---|",
    ]
    for k in row["kinds"]:
        extra = (
            f"{k['gflop']:.2f} | {k['gflops']:.1f} | {100 * k['of_peak']:.0f} %"
            if "gflop" in k
            else " | | "
        )
        lines.append(f"| {k['kind']} | {100 * k['share']:.1f} % | {k['s']:.3f} | {extra} |")
    return "\n".join(lines)


# --------------------------------------------------------------------------- inference

#: inference variant → (backend, bf16 autocast)
INFERENCE_VARIANTS = {
    "sparse-fp32": ("sparse", False),
    "dense-fp32": ("dense", False),
    "sparse-bf16": ("sparse", True),
    "dense-bf16": ("dense", True),
}


def inference_part(args: argparse.Namespace) -> list[dict[str, Any]]:
    """One synthetic heart of ``--inference-points`` points at its lattice spacing, eval mode,
    no gradients: voxelisation + network, each size × variant, taking turns; median of
    ``--steps`` after one warm-up call each."""
    from train import heart_spacing, make_batch

    torch.set_num_threads(max(args.threads))
    n = args.inference_points
    b = make_batch(n, 1, np.random.default_rng(0), torch.device("cpu"))
    voxel = heart_spacing(n)
    rows = []
    for size in args.inference_sizes:
        models = {}
        for name in args.inference_variants:
            backend, _ = INFERENCE_VARIANTS[name]
            models[name] = _model(size, backend, voxel, 1.0).eval()
        times: dict[str, list[float]] = defaultdict(list)
        outs: dict[str, torch.Tensor] = {}
        for r in range(args.steps + 1):
            order = args.inference_variants if r % 2 == 0 else args.inference_variants[::-1]
            for name in order:
                amp = INFERENCE_VARIANTS[name][1]
                t = time.perf_counter()
                with torch.no_grad(), torch.autocast("cpu", torch.bfloat16, enabled=amp):
                    out = models[name](b["points"], b["features"], b["batch"], 1).float()
                if r > 0:
                    times[name].append(time.perf_counter() - t)
                outs[name] = out
        ref_name = args.inference_variants[0]
        ref = statistics.median(times[ref_name])
        for name in args.inference_variants:
            median = statistics.median(times[name])
            rows.append(
                {
                    "size": size,
                    "variant": name,
                    "points": n,
                    "s": median,
                    "ratio": median / ref,
                    "max_abs_diff": float((outs[name] - outs[ref_name]).abs().max()),
                }
            )
            print(
                f"inference {size:6s} {name:12s} {median:.3f} s  x{median / ref:.2f} "
                f"of {ref_name}  max |diff| {rows[-1]['max_abs_diff']:.1e}",
                flush=True,
            )
    return rows


# --------------------------------------------------------------------------- real runs

#: lever → ``mech2ep train`` arguments; "before" is the code of ``--before-src`` with none
LEVERS: dict[str, list[str]] = {
    "default": [],
    "fp32": ["--no-amp"],
    "bf16": ["--amp"],
    "seed1": ["--seed", "1"],
    "workers1": ["--workers", "1"],
    "voxel4.5": ["--voxel-size", "4.5"],
}


def variant_arguments(variant: str) -> list[str]:
    out: list[str] = []
    for lever in variant.split("+"):
        if lever == "before":
            continue
        if lever not in LEVERS:
            raise SystemExit(f"unknown lever {lever!r}: use before, {', '.join(LEVERS)} (+)")
        out += LEVERS[lever]
    return out


def one_run(args: argparse.Namespace, size: str, variant: str, run: Path) -> dict[str, Any]:
    """A ``mech2ep train`` run in a subprocess; its metrics' samples/s."""
    import csv

    stores = [a for store in args.stores for a in ("--data", store)]
    command = [
        sys.executable, "-m", "mech2ep", "train", *stores, "--size", size,
        "--backend", "dense", "--batch-size", str(args.batch_size), "--epochs", str(args.epochs),
        "--samples-per-epoch", str(args.samples), "--val-fraction", "0", "--out", str(run),
        *args.base_options, *variant_arguments(variant),
    ]  # fmt: skip
    env = dict(os.environ, OMP_NUM_THREADS=str(max(args.threads)))
    if variant.split("+")[0] == "before":
        if not args.before_src:
            raise SystemExit("the variant 'before' needs --before-src (the old code's src/)")
        env["PYTHONPATH"] = str(Path(args.before_src).resolve())
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env, check=False)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}")
    with (run / "metrics.csv").open() as f:
        history = list(csv.DictReader(f))
    return {
        "size": size,
        "variant": variant,
        "last_epoch_samples_per_s": float(history[-1]["samples_per_s"]),
        "samples_per_s_by_epoch": [float(h["samples_per_s"]) for h in history],
        "train_loss_by_epoch": [float(h["train_loss"]) for h in history],
        "precision": history[-1].get("precision", "float32") or "float32",
        "process_wall_s": wall,
        "samples": sum(int(h["samples"]) for h in history),
    }


def runs_part(args: argparse.Namespace) -> list[dict[str, Any]]:
    if not args.stores:
        raise SystemExit("--part runs needs --stores")
    rows = []
    with tempfile.TemporaryDirectory(prefix="train_speed_", dir=args.scratch) as scratch:
        for size in args.sizes:
            for r in range(args.rounds):
                order = args.variants if r % 2 == 0 else list(reversed(args.variants))
                for variant in order:
                    run = Path(scratch) / f"{size}-{variant}-{r}"
                    row = one_run(args, size, variant, run)
                    row["round"] = r
                    rows.append(row)
                    print(
                        f"{size:6s} {variant:24s} round {r}: "
                        f"{row['last_epoch_samples_per_s']:.2f} samples/s (last epoch), "
                        f"loss {row['train_loss_by_epoch'][-1]:.5f}",
                        flush=True,
                    )
    return rows


def runs_table(rows: list[dict[str, Any]], args_reference: str) -> str:
    lines = [
        f"| size | variant | samples/s (last epoch, median of rounds) | × {args_reference} | "
        "process wall s | train loss (last epoch) |",
        "|---|---|---|---|---|---|",
    ]
    by: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        by[row["size"], row["variant"]].append(row)
    for (size, variant), group in by.items():
        rate = statistics.median(g["last_epoch_samples_per_s"] for g in group)
        base = by.get((size, args_reference))
        ratio = (
            rate / statistics.median(g["last_epoch_samples_per_s"] for g in base)
            if base
            else float("nan")
        )
        wall = statistics.median(g["process_wall_s"] for g in group)
        loss = statistics.median(g["train_loss_by_epoch"][-1] for g in group)
        lines.append(f"| {size} | {variant} | {rate:.2f} | {ratio:.2f} | {wall:.0f} | {loss:.5f} |")
    return "\n".join(lines)


# --------------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--part", default="peak,step", help="peak, step, runs (comma-separated)")
    p.add_argument("--stores", nargs="*", default=[], help="simulation stores (real batches)")
    p.add_argument("--sizes", default="tiny,small", type=lambda s: s.split(","))
    p.add_argument("--backends", default="dense,sparse", type=lambda s: s.split(","))
    p.add_argument("--threads", default="1,2", type=lambda s: [int(t) for t in s.split(",")])
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--points", type=int, default=9000, help="synthetic hearts: points each")
    p.add_argument("--voxel-size", type=float, default=None, help="mm (default: the stores' dp)")
    p.add_argument("--amp", action="store_true", help="step: bf16 autocast on the CPU")
    p.add_argument(
        "--tile-sizes",
        default=None,
        help="step: the dense backend's cube edges per depth, e.g. 8,4 (none: whole "
        "grids; default mech2ep.nn.dense.TILE_SIZES)",
    )
    p.add_argument("--steps", type=int, default=5)
    p.add_argument("--warmup", type=int, default=2)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--gemm-n", type=int, default=2048)
    p.add_argument(
        "--conv-channels", default="16,32,64", type=lambda s: [int(c) for c in s.split(",")]
    )
    p.add_argument(
        "--variants",
        default="before,fp32,default",
        type=lambda s: s.split(","),
        help="runs: the first is the reference",
    )
    p.add_argument(
        "--before-src",
        default=None,
        help="runs: src/ of the code before the change (a git worktree)",
    )
    p.add_argument("--inference-points", type=int, default=80_000)
    p.add_argument("--inference-sizes", default="tiny,paper", type=lambda s: s.split(","))
    p.add_argument(
        "--inference-variants",
        default="sparse-fp32,dense-fp32,dense-bf16",
        type=lambda s: s.split(","),
        help="the first is the reference",
    )
    p.add_argument("--epochs", type=int, default=2)
    p.add_argument("--samples", type=int, default=160, help="runs: samples per epoch")
    p.add_argument("--rounds", type=int, default=1)
    p.add_argument(
        "--base-options",
        nargs="*",
        default=[],
        help="runs: more `mech2ep train` options for every variant",
    )
    p.add_argument("--scratch", default=None, help="runs: folder for the run directories")
    p.add_argument("--peak-json", default=None, help="take the peak rows from this JSON")
    p.add_argument("--out", default="train_speed.json")
    args = p.parse_args(argv)
    if args.voxel_size is None and not args.stores:
        args.voxel_size = 3.0
    parts = set(args.part.split(","))
    result: dict[str, Any] = {"machine": cpu_description(), "args": vars(args)}
    print(json.dumps(result["machine"]))
    peaks: list[dict[str, Any]] = []
    if args.peak_json:
        peaks = json.loads(Path(args.peak_json).read_text()).get("peak", [])
    if "peak" in parts:
        peaks = peak(args)
        result["peak"] = peaks
        print("| kind | shape | threads | dtype | GFLOP/s |\n|---|---|---|---|---|")
        for r in peaks:
            print(
                f"| {r['kind']} | {r['shape']} | {r['threads']} | {r['dtype']} | "
                f"{r['gflops']:.1f} |"
            )
    if "step" in parts:
        result["step"] = step_part(args, peaks)
    if "inference" in parts:
        result["inference"] = inference_part(args)
    if "runs" in parts:
        result["runs"] = runs_part(args)
        print(runs_table(result["runs"], args.variants[0]))
    Path(args.out).write_text(json.dumps(result, indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

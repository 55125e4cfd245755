"""Training throughput, inference latency and sparse-vs-dense cost of the ResUNet.

Point clouds are synthetic bi-ventricular shells (``heart_cloud``): an LV ellipsoidal shell
(outer semi-axes 30 × 30 × 45 mm, 10 mm wall) and an RV shell wrapped round it (outer 40 × 32
× 40 mm, 7–8 mm wall, centre 18 mm to the side), cut by a base plane: ≈ 90 × 64 × 70 mm. The
points sit on a jittered cubic lattice of the spacing that gives the asked point count (≈ 2 mm
at 20k, like ``make_heart`` at dp 2), each sample rotated by a few degrees, and are voxelised
at that spacing (the paper quantised at one particle spacing). Features are 15 normal draws a
point, targets uniform in (0, 1); the loss is the MSE of the per-point sigmoid output.

a. Training: voxelise + forward + backward + AdamW step (lr 1e-3, wd 0.01) on batches of
   ``--batch-size`` samples, after ``--warmup`` steps; samples/s and peak memory.
b. Inference: one sample, eval mode, ``torch.no_grad``; voxelisation and network timed apart,
   at 20k and 80k points.
c. Sparse vs dense: the same network with ``torch.nn.Conv3d`` on the dense grid of the batch
   (bounding box of the occupied voxels, widened to multiples of 8 on the octree's 8-voxel
   lattice), features scattered in; forward + backward time and peak memory of both. The dense
   memory is estimated first on the meta device (saved activations + parameters + transients);
   above 60 % of the available memory the dense run is skipped.

Peak memory of one step (after warm-up), above the memory held before it. CUDA:
``max_memory_allocated``, in the same process. CPU: peak RSS (a sampling thread, every 2 ms) in a
second process (``--memory-pass``, one warm-up step) started with glibc's mmap threshold fixed at
64 KiB, so that every freed buffer leaves the RSS at once; that setting costs ≈ 1.5× in step time
(page faults), so the timing process keeps buffers up to 32 MiB on the heap instead. Prints a
table, writes JSON.

    python benchmarks/train.py [--device cpu|cuda] [--size tiny|small|paper] [--points 20000]
        [--batch-size 4] [--steps 5] [--warmup 2] [--amp off|bf16|fp16]
        [--method default|explicit_gemm|block_gemm] [--inference-sizes tiny,paper] [--skip compare]
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path

import numpy as np
import torch
from ocnn.nn import OctreeConv

from mech2ep.nn.network import NetworkConfig, ResUNet, network_config
from mech2ep.nn.voxel import Voxels, voxelise

PAPER_SAMPLES_PER_S = 40_000 * 64 / (60 * 3600)  # 40k samples × 64 epochs in ~60 h, RTX A6000
GOAL_FACTOR = 3.0
FEATURES = 15

# --------------------------------------------------------------------------- synthetic hearts

_LV_OUT = np.array([30.0, 30.0, 45.0])
_LV_IN = np.array([20.0, 20.0, 36.0])
_RV_CENTRE = np.array([18.0, 0.0, -2.0])
_RV_OUT = np.array([40.0, 32.0, 40.0])
_RV_IN = np.array([33.0, 24.0, 33.0])
_BASE_Z = 25.0


def _inside(p: np.ndarray) -> np.ndarray:
    def ell(q: np.ndarray, axes: np.ndarray) -> np.ndarray:
        return ((q / axes) ** 2).sum(axis=1) <= 1.0

    lv_outer = ell(p, _LV_OUT)
    lv = lv_outer & ~ell(p, _LV_IN)
    q = p - _RV_CENTRE
    rv = ell(q, _RV_OUT) & ~ell(q, _RV_IN) & ~lv_outer
    return (lv | rv) & (p[:, 2] <= _BASE_Z)


_LO = np.array([-_LV_OUT[0], -_RV_OUT[1], -_LV_OUT[2]])
_HI = np.array([_RV_CENTRE[0] + _RV_OUT[0], _RV_OUT[1], _BASE_Z])


def _shell_volume() -> float:
    rng = np.random.default_rng(12345)
    p = _LO + (_HI - _LO) * rng.random((400_000, 3))
    return float(_inside(p).mean() * np.prod(_HI - _LO))


_VOLUME = _shell_volume()


def heart_spacing(n: int) -> float:
    """Lattice spacing (mm) that puts about ``n`` points in the synthetic heart wall."""
    return (_VOLUME / n) ** (1.0 / 3.0)


def heart_cloud(n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) float32 mm: a jittered lattice in the synthetic heart wall, slightly rotated."""
    dp = heart_spacing(n) * 0.995
    while True:
        axes = [np.arange(lo, hi + dp, dp) for lo, hi in zip(_LO, _HI, strict=True)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        grid = grid + rng.uniform(0.0, dp, 3) + rng.normal(0.0, 0.1 * dp, grid.shape)
        p = grid[_inside(grid)]
        if len(p) >= n:
            break
        dp *= 0.99
    p = p[rng.choice(len(p), n, replace=False)]
    a, b = np.radians(rng.uniform(-10.0, 10.0, 2))
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]])
    return (p @ (rz @ rx).T).astype(np.float32)


def make_batch(
    n: int, batch_size: int, rng: np.random.Generator, device: torch.device
) -> dict[str, torch.Tensor]:
    """Points, features, sample index and per-point target of ``batch_size`` hearts."""
    pts = torch.from_numpy(np.concatenate([heart_cloud(n, rng) for _ in range(batch_size)]))
    total = len(pts)
    gen = torch.Generator().manual_seed(int(rng.integers(1 << 31)))
    return {
        "points": pts.to(device),
        "features": torch.randn(total, FEATURES, generator=gen).to(device),
        "batch": torch.arange(batch_size).repeat_interleave(n).to(device),
        "target": torch.rand(total, generator=gen).to(device),
    }


def vox(batch: dict[str, torch.Tensor], batch_size: int, voxel_size: float) -> Voxels:
    return voxelise(batch["points"], batch["features"], batch["batch"], batch_size, voxel_size)


# --------------------------------------------------------------------------- dense reference


class _DConv(torch.nn.Module):
    def __init__(
        self, cin: int, cout: int, k: int, s: int, m: float, relu: bool = True, t: bool = False
    ) -> None:
        super().__init__()
        if t:
            self.conv: torch.nn.Module = torch.nn.ConvTranspose3d(cin, cout, k, s, bias=False)
        else:
            self.conv = torch.nn.Conv3d(cin, cout, k, s, padding=k // 2 if s == 1 else 0,
                                        bias=False)  # fmt: skip
        self.norm = torch.nn.BatchNorm3d(cout, momentum=m)
        self.relu = relu

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.norm(self.conv(x))
        return torch.relu(y) if self.relu else y


class _DBlock(torch.nn.Module):
    def __init__(self, cin: int, cout: int, m: float) -> None:
        super().__init__()
        self.conv1 = _DConv(cin, cout, 3, 1, m)
        self.conv2 = _DConv(cout, cout, 3, 1, m, relu=False)
        self.project = torch.nn.Conv3d(cin, cout, 1, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.conv2(self.conv1(x)) + self.project(x))


class _DStage(torch.nn.Sequential):
    def __init__(self, cin: int, cout: int, blocks: int, m: float) -> None:
        super().__init__(*(_DBlock(cin if i == 0 else cout, cout, m) for i in range(blocks)))


class DenseResUNet(torch.nn.Module):
    """``ResUNet`` with ``torch.nn.Conv3d`` on a dense (B, F, X, Y, Z) grid (X, Y, Z ≡ 0 mod 8)."""

    def __init__(self, config: NetworkConfig) -> None:
        super().__init__()
        m, n = config.batch_norm_momentum, config.blocks
        self.encoder = torch.nn.ModuleList()
        self.down = torch.nn.ModuleList()
        cin = config.in_channels
        for w in config.encoder:
            self.encoder.append(_DStage(cin, w, n, m))
            self.down.append(_DConv(w, w, 2, 2, m))
            cin = w
        self.latent = _DStage(cin, config.latent, n, m)
        self.up = torch.nn.ModuleList()
        self.decoder = torch.nn.ModuleList()
        cin = config.latent
        for w in reversed(config.encoder):
            self.up.append(_DConv(cin, cin, 2, 2, m, t=True))
            self.decoder.append(_DStage(cin + w, w, n, m))
            cin = w
        self.head = torch.nn.Conv3d(cin, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        for block, down in zip(self.encoder, self.down, strict=True):
            x = block(x)
            skips.append(x)
            x = down(x)
        x = self.latent(x)
        for up, block, skip in zip(self.up, self.decoder, reversed(skips), strict=True):
            x = block(torch.cat([up(x), skip], dim=1))
        return torch.sigmoid(self.head(x)).squeeze(1)


def dense_grid(v: Voxels, batch_size: int) -> tuple[tuple[int, int, int], torch.Tensor]:
    """Dense grid shape and the (V, 4) (b, x, y, z) grid index of each occupied voxel."""
    x, y, z, b = v.octree.xyzb(v.depth, nempty=True)
    xyz = torch.stack([x, y, z], dim=1).long()
    lo = (xyz.min(0).values // 8) * 8
    hi = (xyz.max(0).values // 8 + 1) * 8
    shape = tuple(int(s) for s in hi - lo)
    return (shape[0], shape[1], shape[2]), torch.cat([b.long()[:, None], xyz - lo], dim=1)


def scatter_dense(
    features: torch.Tensor, index: torch.Tensor, shape: tuple[int, int, int], batch_size: int
) -> torch.Tensor:
    grid = features.new_zeros(batch_size, *shape, features.shape[1])
    grid[index[:, 0], index[:, 1], index[:, 2], index[:, 3]] = features
    return grid.permute(0, 4, 1, 2, 3).contiguous()


def estimate_dense_bytes(
    model: torch.nn.Module, batch_size: int, shape: tuple[int, int, int], dtype_bytes: int
) -> int:
    """Forward + backward peak estimate from a meta-device pass: the tensors autograd saves,
    parameters and gradients, the input, and two of the largest activation as backward
    transients."""
    meta = DenseResUNet(model.config).to("meta")  # type: ignore[attr-defined]
    saved: dict[int, int] = {}
    largest = [0]

    def pack(t: torch.Tensor) -> torch.Tensor:
        nbytes = t.numel() * dtype_bytes
        saved[id(t)] = nbytes
        largest[0] = max(largest[0], nbytes)
        return t

    x = torch.empty(batch_size, FEATURES, *shape, device="meta")
    with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
        meta(x)
    params = sum(p.numel() for p in model.parameters()) * 4
    return sum(saved.values()) + 2 * params + x.numel() * 4 + 2 * largest[0]


# --------------------------------------------------------------------------- measurement


def _mallopt(mmap_threshold: int, trim_threshold: int, trim: bool = False) -> None:
    """Fix glibc's mmap and trim thresholds (and give free heap memory back with ``trim``)."""
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, mmap_threshold)  # M_MMAP_THRESHOLD
        libc.mallopt(-1, trim_threshold)  # M_TRIM_THRESHOLD
        if trim:
            libc.malloc_trim(0)
    except (OSError, AttributeError):
        pass


def timing_malloc() -> None:
    """Buffers up to 32 MiB from the heap, kept (glibc's dynamic threshold after warm-up)."""
    _mallopt(32 * 2**20, 64 * 2**20)


def memory_malloc() -> None:
    """Buffers over 64 KiB mmapped, so a freed one leaves the RSS at once."""
    _mallopt(64 * 2**10, 128 * 2**10, trim=True)


def _rss() -> int:
    try:
        import psutil

        return int(psutil.Process().memory_info().rss)
    except ImportError:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def available_bytes(device: torch.device) -> int:
    if device.type == "cuda":
        return int(torch.cuda.mem_get_info(device)[0])
    try:
        import psutil

        return int(psutil.virtual_memory().available)
    except ImportError:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


# CPU memory is measured in a second process (``--memory-pass``) with the mmap threshold fixed
# low from its start; the timing process does not sample (``peak`` is NaN there).
_MEMORY_PASS = False


class PeakMemory:
    """Peak memory above the start of the ``with`` block, bytes (``.peak``)."""

    def __init__(self, device: torch.device) -> None:
        self.device = device
        self.peak = math.nan
        self.sample = device.type == "cuda" or _MEMORY_PASS

    def __enter__(self) -> PeakMemory:
        if not self.sample:
            return self
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
            torch.cuda.empty_cache()
            torch.cuda.reset_peak_memory_stats(self.device)
            self._base = torch.cuda.memory_allocated(self.device)
            return self
        memory_malloc()
        self._base = _rss()
        self._top = self._base
        self._stop = threading.Event()

        def poll() -> None:
            while not self._stop.wait(0.002):
                self._top = max(self._top, _rss())

        self._thread = threading.Thread(target=poll, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if not self.sample:
            return
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
            self.peak = torch.cuda.max_memory_allocated(self.device) - self._base
            return
        self._stop.set()
        self._thread.join()
        self.peak = max(self._top, _rss()) - self._base


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def autocast(device: torch.device, amp: str) -> AbstractContextManager[object]:
    if amp == "off":
        return nullcontext()
    dtype = torch.bfloat16 if amp == "bf16" else torch.float16
    return torch.autocast(device.type, dtype=dtype)


def set_method(model: torch.nn.Module, method: str) -> list[str]:
    """Force ocnn's convolution method (``default`` keeps ocnn's choice); the methods in use."""
    used = set()
    for module in model.modules():
        if isinstance(module, OctreeConv):
            if method != "default":
                module.method = method
            used.add(module.method)
    return sorted(used)


def mib(nbytes: float) -> float:
    return nbytes / 2**20


# --------------------------------------------------------------------------- phases


def train_phase(args: argparse.Namespace, device: torch.device, rng: np.random.Generator) -> dict:
    voxel = heart_spacing(args.points)
    batches = [make_batch(args.points, args.batch_size, rng, device) for _ in range(2)]
    torch.manual_seed(0)
    model = ResUNet(network_config(args.size)).to(device)
    methods = set_method(model, args.method)
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=0.01)
    scaler = torch.amp.GradScaler(device.type, enabled=args.amp == "fp16")
    vox_s: list[float] = []
    step_s: list[float] = []
    voxels: list[int] = []

    def step(batch: dict[str, torch.Tensor]) -> tuple[float, float]:
        sync(device)
        t0 = time.perf_counter()
        v = vox(batch, args.batch_size, voxel)
        sync(device)
        t1 = time.perf_counter()
        with autocast(device, args.amp):
            out = v.to_points(model(v.features, v.octree, v.depth))
        loss = torch.nn.functional.mse_loss(out.float(), batch["target"])
        opt.zero_grad(set_to_none=True)
        scaler.scale(loss).backward()
        scaler.step(opt)
        scaler.update()
        sync(device)
        voxels.append(v.count)
        return t1 - t0, time.perf_counter() - t0

    for k in range(args.warmup):
        step(batches[k % 2])
    for k in range(args.steps):
        a, b = step(batches[k % 2])
        vox_s.append(a)
        step_s.append(b)
    with PeakMemory(device) as mem:  # one more step, apart: the sampler slows the CPU path
        step(batches[0])
    total = sum(step_s)
    state = 4 * sum(p.numel() for p in model.parameters()) * 4  # weights, grads, Adam moments
    return {
        "size": args.size,
        "parameters": sum(p.numel() for p in model.parameters()),
        "ocnn_methods": methods,
        "points": args.points,
        "batch_size": args.batch_size,
        "voxel_size_mm": voxel,
        "voxels_per_sample": statistics.mean(voxels) / args.batch_size,
        "steps": args.steps,
        "warmup": args.warmup,
        "amp": args.amp,
        "step_s_median": statistics.median(step_s),
        "step_s_min": min(step_s),
        "voxelise_s_median": statistics.median(vox_s),
        "samples_per_s": args.batch_size * args.steps / total,
        "peak_memory_mib": mib(mem.peak),
        "model_optimizer_state_mib": mib(state),
    }


def inference_phase(
    args: argparse.Namespace, device: torch.device, rng: np.random.Generator, size: str, n: int
) -> dict:
    voxel = heart_spacing(n)
    batch = make_batch(n, 1, rng, device)
    torch.manual_seed(0)
    model = ResUNet(network_config(size)).to(device)
    set_method(model, args.method)
    model.eval()
    vox_s, net_s = [], []
    with torch.no_grad():
        for k in range(1 + args.repeats):
            sync(device)
            t0 = time.perf_counter()
            v = vox(batch, 1, voxel)
            sync(device)
            t1 = time.perf_counter()
            with autocast(device, args.amp):
                out = v.to_points(model(v.features, v.octree, v.depth))
            sync(device)
            t2 = time.perf_counter()
            assert out.shape == (n,)
            if k:
                vox_s.append(t1 - t0)
                net_s.append(t2 - t1)
        with PeakMemory(device) as mem, autocast(device, args.amp):
            w = vox(batch, 1, voxel)
            w.to_points(model(w.features, w.octree, w.depth))
    vs, ns = statistics.median(vox_s), statistics.median(net_s)
    return {
        "size": size,
        "points": n,
        "voxels": v.count,
        "depth": v.depth,
        "voxel_size_mm": voxel,
        "voxelise_ms": 1e3 * vs,
        "network_ms": 1e3 * ns,
        "total_ms": 1e3 * (vs + ns),
        "peak_memory_mib": mib(mem.peak),
    }


def _fwd_bwd(fn: Callable[[], torch.Tensor], device: torch.device, warmup: int, steps: int):
    times = []
    for k in range(warmup + steps):
        sync(device)
        t0 = time.perf_counter()
        fn().backward()
        sync(device)
        if k >= warmup:
            times.append(time.perf_counter() - t0)
    with PeakMemory(device) as mem:
        fn().backward()
    return statistics.median(times), mem.peak


def compare_phase(args: argparse.Namespace, device: torch.device, rng: np.random.Generator) -> dict:
    voxel = heart_spacing(args.points)
    batch = make_batch(args.points, args.batch_size, rng, device)
    v = vox(batch, args.batch_size, voxel)
    target = torch.rand(v.count, generator=torch.Generator().manual_seed(1)).to(device)
    config = network_config(args.size)
    torch.manual_seed(0)
    sparse = ResUNet(config).to(device).train()
    set_method(sparse, args.method)
    torch.manual_seed(0)
    dense = DenseResUNet(config).to(device).train()
    dense.config = config  # type: ignore[assignment]
    shape, index = dense_grid(v, args.batch_size)
    cells = args.batch_size * math.prod(shape)
    dtype_bytes = 4 if args.amp == "off" else 2
    estimate = estimate_dense_bytes(dense, args.batch_size, shape, dtype_bytes)
    available = available_bytes(device)
    out: dict = {
        "size": args.size,
        "batch_size": args.batch_size,
        "points": args.points,
        "occupied_voxels": v.count,
        "dense_grid": list(shape),
        "dense_cells": cells,
        "occupancy": v.count / cells,
        "sparse_parameters": sum(p.numel() for p in sparse.parameters()),
        "dense_parameters": sum(p.numel() for p in dense.parameters()),
        "dense_estimate_mib": mib(estimate),
        "available_mib": mib(available),
    }

    def sparse_loss() -> torch.Tensor:
        sparse.zero_grad(set_to_none=True)
        with autocast(device, args.amp):
            y = sparse(v.features, v.octree, v.depth)
        return torch.nn.functional.mse_loss(y.float(), target)

    t, peak = _fwd_bwd(sparse_loss, device, args.warmup, args.steps)
    out["sparse_ms"], out["sparse_peak_mib"] = 1e3 * t, mib(peak)
    if estimate > 0.6 * available:
        out["dense_skipped"] = (
            f"estimated {mib(estimate):.0f} MiB > 60 % of {mib(available):.0f} MiB available"
        )
        return out
    grid = scatter_dense(v.features, index, shape, args.batch_size)
    b, i, j, k = index.unbind(1)

    def dense_loss() -> torch.Tensor:
        dense.zero_grad(set_to_none=True)
        with autocast(device, args.amp):
            y = dense(grid)[b, i, j, k]
        return torch.nn.functional.mse_loss(y.float(), target)

    t, peak = _fwd_bwd(dense_loss, device, args.warmup, args.steps)
    out["dense_ms"], out["dense_peak_mib"] = 1e3 * t, mib(peak)
    return out


# --------------------------------------------------------------------------- main


def measure(args: argparse.Namespace, device: torch.device) -> dict:
    skip = set(filter(None, args.skip.split(",")))
    rng = np.random.default_rng(0)
    result: dict = {}
    if "train" not in skip:
        result["train"] = train_phase(args, device, rng)
    if "inference" not in skip:
        sizes = (args.inference_sizes or ",".join(dict.fromkeys([args.size, "paper"]))).split(",")
        result["inference"] = [
            inference_phase(args, device, rng, size, int(n))
            for size in sizes
            for n in args.inference_points.split(",")
        ]
    if "compare" not in skip:
        result["compare"] = compare_phase(args, device, rng)
    return result


def merge_memory(result: dict, memory: dict) -> None:
    """Copy the peak memory of the memory pass into the timing results."""
    if "train" in result:
        result["train"]["peak_memory_mib"] = memory["train"]["peak_memory_mib"]
    for row, mem in zip(result.get("inference", []), memory.get("inference", []), strict=True):
        row["peak_memory_mib"] = mem["peak_memory_mib"]
    if "compare" in result:
        for key in ("sparse_peak_mib", "dense_peak_mib"):
            if key in memory["compare"]:
                result["compare"][key] = memory["compare"][key]


def report(result: dict, cuda: bool) -> None:
    if "train" in result:
        tr = result["train"]
        goal = GOAL_FACTOR * PAPER_SAMPLES_PER_S
        print(
            f"\n[a] training: {tr['size']} ({tr['parameters'] / 1e6:.2f} M params, ocnn "
            f"{'/'.join(tr['ocnn_methods'])}), batch {tr['batch_size']} × {tr['points']} points"
            f" (voxel {tr['voxel_size_mm']:.2f} mm, {tr['voxels_per_sample']:.0f} voxels a "
            f"sample), amp {tr['amp']}, {tr['steps']} steps after {tr['warmup']}"
        )
        print(f"    {'step (median)':28s} {1e3 * tr['step_s_median']:10.1f} ms")
        print(f"    {'step (min)':28s} {1e3 * tr['step_s_min']:10.1f} ms")
        print(f"    {'of which voxelisation':28s} {1e3 * tr['voxelise_s_median']:10.1f} ms")
        print(f"    {'throughput':28s} {tr['samples_per_s']:10.2f} samples/s")
        print(
            f"    {'peak memory of a step':28s} {tr['peak_memory_mib']:10.0f} MiB (above "
            f"{tr['model_optimizer_state_mib']:.0f} MiB of weights, grads, Adam state)"
        )
        verdict = "met" if tr["samples_per_s"] >= goal else "NOT met"
        print(
            f"    paper: {PAPER_SAMPLES_PER_S:.1f} samples/s (RTX A6000); goal ≥ {goal:.0f} "
            f"samples/s per GPU" + (f": {verdict}" if cuda else " (GPU only; CPU just reported)")
        )
    if "inference" in result:
        print("\n[b] inference, one sample, eval, no_grad (median):")
        print(
            f"    {'size':6s} {'points':>7s} {'voxels':>7s} {'depth':>5s} {'voxelise':>10s} "
            f"{'network':>10s} {'total':>10s} {'peak':>9s}"
        )
        for r in result["inference"]:
            print(
                f"    {r['size']:6s} {r['points']:7d} {r['voxels']:7d} {r['depth']:5d} "
                f"{r['voxelise_ms']:7.1f} ms {r['network_ms']:7.1f} ms {r['total_ms']:7.1f} ms "
                f"{r['peak_memory_mib']:5.0f} MiB"
            )
    if "compare" in result:
        c = result["compare"]
        g = "×".join(str(s) for s in c["dense_grid"])
        print(
            f"\n[c] sparse vs dense, forward + backward, {c['size']}, batch {c['batch_size']} × "
            f"{c['points']} points: {c['occupied_voxels']} occupied voxels, dense grid "
            f"{c['batch_size']}×{g} = {c['dense_cells']} cells (occupancy "
            f"{100 * c['occupancy']:.1f} %); parameters {c['sparse_parameters']} sparse, "
            f"{c['dense_parameters']} dense"
        )
        print(f"    {'':12s} {'time':>11s} {'peak memory':>13s}")
        print(f"    {'sparse':12s} {c['sparse_ms']:8.1f} ms {c['sparse_peak_mib']:9.0f} MiB")
        if "dense_skipped" in c:
            print(f"    {'dense':12s} skipped: {c['dense_skipped']}")
        else:
            print(
                f"    {'dense':12s} {c['dense_ms']:8.1f} ms {c['dense_peak_mib']:9.0f} MiB "
                f"(estimated {c['dense_estimate_mib']:.0f} MiB)"
            )
            print(
                f"    {'dense/sparse':12s} {c['dense_over_sparse_time']:8.2f} ×  "
                f"{c['dense_over_sparse_memory']:9.2f} ×"
            )


def main() -> None:
    global _MEMORY_PASS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    parser.add_argument("--size", choices=["tiny", "small", "paper"], default=None,
                        help="network size (tiny on cpu, paper on cuda)")  # fmt: skip
    parser.add_argument("--points", type=int, default=20_000)
    parser.add_argument("--batch-size", type=int, default=None, help="4 on cpu, 32 on cuda")
    parser.add_argument("--steps", type=int, default=None, help="timed steps (5 cpu, 20 cuda)")
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3, help="timed inference repeats")
    parser.add_argument("--amp", choices=["off", "bf16", "fp16"], default="off")
    parser.add_argument("--method", choices=["default", "explicit_gemm", "block_gemm"],
                        default="default", help="ocnn convolution method")  # fmt: skip
    parser.add_argument("--inference-points", default="20000,80000")
    parser.add_argument("--inference-sizes", default=None,
                        help="comma list (default: --size and paper)")  # fmt: skip
    parser.add_argument("--skip", default="", help="comma list of phases to skip: train,"
                        "inference,compare")  # fmt: skip
    parser.add_argument("--memory-pass", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/train.json"))
    args = parser.parse_args()
    cuda = args.device == "cuda"
    if cuda and not torch.cuda.is_available():
        parser.error("--device cuda but torch.cuda.is_available() is False")
    args.size = args.size or ("paper" if cuda else "tiny")
    args.batch_size = args.batch_size or (32 if cuda else 4)
    args.steps = args.steps or (20 if cuda else 5)
    device = torch.device(args.device)
    if args.memory_pass:
        _MEMORY_PASS = True
        memory_malloc()
        args.warmup, args.steps, args.repeats = 1, 1, 1
        args.json.write_text(json.dumps(measure(args, device)))
        return
    timing_malloc()
    name = torch.cuda.get_device_name(device) if cuda else platform.processor() or "cpu"
    machine = {
        "device": name,
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "load_average_before": os.getloadavg(),
    }
    print(
        f"{args.device} ({name}), torch {torch.__version__}, {torch.get_num_threads()} threads,"
        f" load average {os.getloadavg()[0]:.2f}; synthetic hearts, heart wall volume "
        f"{_VOLUME / 1e3:.0f} cm³",
        flush=True,
    )
    result = measure(args, device)
    if not cuda:
        print("memory pass (second process) ...", flush=True)
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "memory.json"
            argv = [a for a in sys.argv[1:] if a != "--memory-pass"]
            subprocess.run(
                [sys.executable, __file__, *argv, "--memory-pass", "--json", str(out)],
                check=True,
            )
            merge_memory(result, json.loads(out.read_text()))
    if "compare" in result and "dense_ms" in result["compare"]:
        c = result["compare"]
        c["dense_over_sparse_time"] = c["dense_ms"] / c["sparse_ms"]
        c["dense_over_sparse_memory"] = c["dense_peak_mib"] / c["sparse_peak_mib"]
    machine["load_average_after"] = os.getloadavg()
    report(result, cuda)
    result = {"machine": machine, "args": {k: str(w) for k, w in vars(args).items()}, **result}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()

"""Time one EP step (react ½dt, Heun diffusion, react ½dt, scar reset) on one CPU core.

For each ionic model and N ≈ 5k, 20k, 80k particles of a cubic lattice block (dp = 1 mm,
h = 1.3 dp: ≈ 72 pairs per interior particle, fewer at the faces; fibres rotating through
120° across the block), the NumPy reference path (``EPSimulation``, float64) and the Warp
path (``WarpEPSimulation``, float32) on the CPU — and on CUDA when a device is present — are
timed over a short run (a plane stimulus on one face, frames only at the start and the end).

Also printed and written:

- the per-step memory-traffic floor: the bytes each step must move (float32 data, int32
  indices): two diffusion evaluations, each P pairs × (weight + index + gathered u) plus
  offsets, u and the result per particle; the two Heun combinations; two reaction half-steps
  reading and writing the state and reading stimulus and gate scale — and the time it implies
  at the copy bandwidth measured here with ``np.copyto`` (bytes read + written per second),
  both for a 256 MiB array (DRAM) and for an array of the step's own working-set size;
- one diffusion evaluation L u alone: the NumPy reference, SciPy CSR mat-vec (float64 and
  float32), ``WarpDiffusion`` on the CPU, and three variants tried here for the Warp CPU
  kernel: module options (-O3, no grid-stride loop), a ``while`` loop instead of ``range``,
  and rows padded to multiples of four pairs read as ``vec4`` (weights and indices);
- the reaction half-step alone (NumPy, Warp);
- the Warp CPU step with the packed-vec4 diffusion kernel in place of WarpDiffusion's
  ("packed4"; its final voltage is checked against the plain Warp run's).

    python benchmarks/ep_step.py [--sizes 5000 20000 80000] [--models AP FK MS BOCF]
                                 [--rounds 30] [--json benchmarks/results/ep_step.json]

The Warp variants are experiments of this script (a benchmark, outside the library); the
simulator uses ``WarpDiffusion``.
"""
# Warp kernels below need real (not postponed) annotations: no ``from __future__ import``.

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one core, before numpy loads its BLAS

import argparse  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from mech2ep import __version__  # noqa: E402
from mech2ep.sim._warp import available_devices, warp  # noqa: E402
from mech2ep.sim.diffusion import DiffusionOperator, WarpDiffusion  # noqa: E402
from mech2ep.sim.ep import EPConfig, EPSimulation  # noqa: E402
from mech2ep.sim.ep_warp import WarpEPSimulation  # noqa: E402
from mech2ep.sim.ionic import MODELS  # noqa: E402
from mech2ep.sim.protocols import Protocol, Site  # noqa: E402

wp = warp()
GOAL_N, GOAL_MS = 20_000, 3.0  # the issue: an EP step on 20k particles in < 3 ms, one core
MiB = 1024**2

# ---------------------------------------------------------------------------------------------
# Warp CPU variants of L u = Σ_j w_ij (u_j − u_i), tried against SciPy's CSR mat-vec
# ---------------------------------------------------------------------------------------------


@wp.kernel(module="unique", module_options={"optimization_level": 3}, grid_stride=False)
def csr_options(
    offsets: wp.array(dtype=wp.int32),
    index: wp.array(dtype=wp.int32),
    weights: wp.array(dtype=wp.float32),
    u: wp.array(dtype=wp.float32),
    out: wp.array(dtype=wp.float32),
):
    """WarpDiffusion's kernel as it is, compiled at -O3 without the grid-stride loop."""
    i = wp.tid()
    ui = u[i]
    total = wp.float32(0.0)
    for k in range(offsets[i], offsets[i + 1]):
        total += weights[k] * (u[index[k]] - ui)
    out[i] = total


@wp.kernel(module="unique")
def csr_while(
    offsets: wp.array(dtype=wp.int32),
    index: wp.array(dtype=wp.int32),
    weights: wp.array(dtype=wp.float32),
    u: wp.array(dtype=wp.float32),
    out: wp.array(dtype=wp.float32),
):
    """The same sum with a ``while`` loop (Warp's ``range`` iterator handles any step sign)."""
    i = wp.tid()
    ui = u[i]
    total = wp.float32(0.0)
    k = offsets[i]
    end = offsets[i + 1]
    while k < end:
        total += weights[k] * (u[index[k]] - ui)
        k += 1
    out[i] = total


@wp.kernel(module="unique")
def csr_packed4(
    offsets4: wp.array(dtype=wp.int32),
    index4: wp.array(dtype=wp.vec4i),
    weights4: wp.array(dtype=wp.vec4f),
    u: wp.array(dtype=wp.float32),
    out: wp.array(dtype=wp.float32),
):
    """Rows padded to multiples of four pairs (weight 0, j = i): one checked load per four
    weights and four indices (Warp checks each array index for Python-style negatives)."""
    i = wp.tid()
    ui = u[i]
    acc = wp.vec4f(0.0)
    k = offsets4[i]
    end = offsets4[i + 1]
    while k < end:
        j = index4[k]
        uj = wp.vec4f(u[j[0]], u[j[1]], u[j[2]], u[j[3]])
        acc += wp.cw_mul(weights4[k], uj - wp.vec4f(ui))
        k += 1
    out[i] = acc[0] + acc[1] + acc[2] + acc[3]


def pack4(op: DiffusionOperator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The CSR pairs padded per row to a multiple of four: (offsets4, index (B, 4), w (B, 4))."""
    nb = op.neighbours
    n = len(nb.offsets) - 1
    count = np.diff(nb.offsets)
    blocks = (count + 3) // 4
    offsets4 = np.zeros(n + 1, np.int64)
    np.cumsum(blocks, out=offsets4[1:])
    index = np.repeat(np.arange(n), 4 * blocks).astype(np.int32)  # padding: j = i, w = 0
    weights = np.zeros(4 * int(offsets4[-1]), np.float32)
    slot = np.repeat(4 * offsets4[:-1] - nb.offsets[:-1], count) + np.arange(len(nb.index))
    index[slot] = nb.index
    weights[slot] = op.weights
    return offsets4.astype(np.int32), index.reshape(-1, 4), weights.reshape(-1, 4)


class Packed4EPSimulation(WarpEPSimulation):
    """WarpEPSimulation with the packed-vec4 diffusion kernel in place of WarpDiffusion's
    (an experiment: the same step otherwise, launch for launch)."""

    def _record_step(self) -> list[Any]:
        launches = super()._record_step()
        off4, idx4, w4 = pack4(self.setup.operator)
        d = self.device
        self._packed = [
            wp.array(off4, dtype=wp.int32, device=d),
            wp.array(idx4, dtype=wp.vec4i, device=d),
            wp.array(w4, dtype=wp.vec4f, device=d),
        ]
        for slot, (u, out) in ((1, (self._u, self._rate)), (3, (self._first, self._rate))):
            launches[slot] = wp.launch(
                csr_packed4, dim=self.setup.n, inputs=[*self._packed, u], outputs=[out], device=d,
                record_cmd=True,
            )  # fmt: skip
        return launches


# ---------------------------------------------------------------------------------------------
# Set-up
# ---------------------------------------------------------------------------------------------

_OPERATORS: dict[str, DiffusionOperator] = {}
_build = DiffusionOperator.build


def _cached_build(
    cls: type, positions: Any, volume: Any, dp: float, tensors: Any, active: Any = None
) -> DiffusionOperator:
    """DiffusionOperator.build, memoised on its inputs: every model of one block shares the
    operator (it does not depend on the ionic model), so an 80k block is built once (≈ 30 s)
    instead of once per simulation object."""
    key = hashlib.sha1()
    for a in (positions, volume, np.float64(dp), tensors, active):
        key.update(np.ascontiguousarray(a if a is not None else np.zeros(0)).tobytes())
    digest = key.hexdigest()
    if digest not in _OPERATORS:
        _OPERATORS[digest] = _build(positions, volume, dp, tensors, active)
    return _OPERATORS[digest]


DiffusionOperator.build = classmethod(_cached_build)  # type: ignore[method-assign,assignment]


def lattice_block(n_target: int, dp: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Positions (mm) of a cube of ≈ n_target lattice particles, and fibres rotating by
    120° about z from one face to the other (a transmural-like helix)."""
    side = round(n_target ** (1 / 3))
    g = np.arange(side) * dp
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    angle = np.deg2rad(-60.0 + 120.0 * x[:, 2] / max(g[-1], dp))
    fibres = np.stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)], axis=1)
    return x, fibres


def best(fn: Callable[[], Any], repeats: int = 15, warmup: int = 1) -> float:
    """Smallest wall time of ``fn()`` over ``repeats`` calls after ``warmup`` calls, s.

    The minimum of many short calls: on a shared machine it is the one least disturbed.
    """
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def interleaved(fns: dict[str, Callable[[], Any]], rounds: int = 15) -> dict[str, float]:
    """Smallest wall time of each ``fn()`` over ``rounds`` rounds, each calling every fn once
    in turn (after a warm-up round), s. Interleaved, the candidates share the quiet moments of
    a shared machine alike, so their ratios are more trustworthy than their absolute values.
    """
    for fn in fns.values():
        fn()
    times = {name: float("inf") for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name] = min(times[name], time.perf_counter() - t0)
    return times


def copy_bandwidth(nbytes: int) -> float:
    """Bytes read + written per second by ``np.copyto`` of an array of ``nbytes``, B/s."""
    src = np.random.default_rng(0).random(max(nbytes // 8, 1024))
    dst = np.empty_like(src)
    reps = max(1, min(200, int(2e8 // max(src.nbytes, 1))))

    def run() -> None:
        for _ in range(reps):
            np.copyto(dst, src)

    return 2.0 * src.nbytes * reps / best(run)


def device_bandwidth(device: str, nbytes: int = 256 * MiB) -> float:
    """Bytes read + written per second by ``wp.copy`` on a Warp device, B/s."""
    src = wp.zeros(nbytes // 4, dtype=wp.float32, device=device)
    dst = wp.zeros_like(src)

    def run() -> None:
        for _ in range(10):
            wp.copy(dst, src)
        wp.synchronize_device(device)

    return 2.0 * nbytes * 10 / best(run)


def traffic_floor(n: int, pairs: int, n_states: int, real: int = 4, integer: int = 4) -> dict:
    """Bytes one step must move, by part (``real``/``integer``: bytes per value/index)."""
    diffusion = pairs * (real + integer + real) + n * (integer + 2 * real)  # + offsets, u_i, out
    heun = n * real * (3 + 4)  # predict: u, rate → first; correct: u, first, rate → u
    react = n * real * (2 * n_states + 2)  # state in and out, stimulus, gate scale
    return {
        "diffusion_bytes": 2 * diffusion,
        "heun_bytes": heun,
        "react_bytes": 2 * react,
        "total_bytes": 2 * diffusion + heun + 2 * react,
        # what stays the same between the two evaluations: pair weights and indices
        "working_set_bytes": pairs * (real + integer) + n * (integer + real * (2 * n_states + 6)),
    }


def runner(sim: Any) -> Callable[[], Any]:
    """A call of ``sim.run()`` (no observers) for timing: a whole short run per call.

    A run's own overhead (the initial state, two saved frames) is included: ≈ 1 % here.
    """
    return lambda: sim.run()


def last_frame(sim: Any) -> np.ndarray:
    """The voltage ``sim`` saves at the end of its run."""
    frames: list[np.ndarray] = []
    sim.run([lambda t, v: frames.append(v.copy())])
    return frames[-1]


def simulations(
    x: np.ndarray, fibres: np.ndarray, model: str, n_steps: int, devices: list[str]
) -> tuple[EPSimulation, dict[str, WarpEPSimulation]]:
    """NumPy and Warp simulations of ``n_steps`` steps, a plane stimulus on the x = 0 face."""
    n = len(x)
    args = (x, np.ones(n), fibres, 1.0)
    probe = EPSimulation(*args, EPConfig(model=model, duration=1.0, dt_save=1.0))
    span = n_steps * probe.dt  # frames at 0 and at the end only
    config = EPConfig(model=model, protocol="S1", duration=span, dt_save=span)
    plane = Protocol("S1", probe.setup.pulse_ms, [Site("S1", np.flatnonzero(x[:, 0] < 1.0), 0.0)])
    reference = EPSimulation(*args, config, plane)
    warp_sims: dict[str, WarpEPSimulation] = {
        d: WarpEPSimulation(*args, config, plane, device=d) for d in devices
    }
    warp_sims["cpu_packed4"] = Packed4EPSimulation(*args, config, plane, device="cpu")
    return reference, warp_sims


# ---------------------------------------------------------------------------------------------
# Measurements
# ---------------------------------------------------------------------------------------------


def diffusion_row(op: DiffusionOperator, devices: list[str], rounds: int) -> dict[str, Any]:
    """ms per evaluation of L u, each formulation (interleaved); its largest error against
    float64 relative to max |L u|."""
    nb = op.neighbours
    n = len(nb.offsets) - 1
    u64 = np.random.default_rng(1).random(n)
    u32 = u64.astype(np.float32)
    matrix = op.matrix()
    matrix32 = matrix.astype(np.float32)
    exact = matrix @ u32.astype(np.float64)
    reps = 5  # evaluations per timed call
    calls: dict[str, Callable[[], Any]] = {
        "numpy_reference": lambda: op.apply(u64),
        "scipy_csr_f64": lambda: matrix @ u64,
        "scipy_csr_f32": lambda: matrix32 @ u32,
    }
    outputs: dict[str, Any] = {}
    row: dict[str, Any] = {}
    for device in devices:
        tag = "cpu" if device == "cpu" else "cuda"
        u = wp.array(u32, dtype=wp.float32, device=device)
        wd = WarpDiffusion(op, device)
        commands: dict[str, Any] = {}
        out = outputs[f"warp_{tag}"] = wp.zeros(n, dtype=wp.float32, device=device)
        commands[f"warp_{tag}"] = lambda wd=wd, u=u, out=out: wd.apply(u, out)
        if device == "cpu":
            off4, idx4, w4 = pack4(op)
            row["packed4_padding"] = float(w4.size / len(nb.index))
            variants = [
                ("options", csr_options, [wd.offsets, wd.index, wd.weights, u]),
                ("while", csr_while, [wd.offsets, wd.index, wd.weights, u]),
                (
                    "packed4",
                    csr_packed4,
                    [
                        wp.array(off4, dtype=wp.int32, device=device),
                        wp.array(idx4, dtype=wp.vec4i, device=device),
                        wp.array(w4, dtype=wp.vec4f, device=device),
                        u,
                    ],
                ),
            ]
            for name, kernel, inputs in variants:
                out = outputs[f"warp_cpu_{name}"] = wp.zeros(n, dtype=wp.float32, device=device)
                cmd = wp.launch(kernel, dim=n, inputs=inputs, outputs=[out], device=device,
                                record_cmd=True)  # fmt: skip
                commands[f"warp_cpu_{name}"] = cmd.launch

        for name, launch in commands.items():

            def run(launch: Callable[[], Any] = launch, device: str = device) -> None:
                for _ in range(reps):
                    launch()
                wp.synchronize_device(device)

            calls[name] = run
    times = interleaved(calls, rounds)
    for name, t in times.items():
        row[f"{name}_ms"] = 1e3 * t / (reps if name.startswith("warp") else 1)
    scale = np.abs(exact).max()
    row["max_relative_error"] = {
        name: float(np.abs(out.numpy() - exact).max() / scale) for name, out in outputs.items()
    }
    return row


def react_ms(sim: EPSimulation, devices: list[str]) -> dict[str, float]:
    """ms per reaction half-step of ``sim``'s model on its N cells (NumPy, each Warp device)."""
    model, n, half = sim.setup.model, sim.setup.n, 0.5 * sim.dt
    state = model.initial_state(n)
    stim, gate = np.zeros(n), np.ones(n)
    out = {"numpy": 1e3 * best(lambda: model.react(state, half, stim, gate))}
    for device in devices:
        s = wp.array(state.astype(np.float32), dtype=wp.float32, device=device)
        st = wp.zeros(n, dtype=wp.float32, device=device)
        g = wp.array(gate.astype(np.float32), dtype=wp.float32, device=device)

        def run(s: Any = s, st: Any = st, g: Any = g, device: str = device) -> None:
            for _ in range(10):
                model.react_warp(s, half, st, g, device)
            wp.synchronize_device(device)

        out["cpu" if device == "cpu" else "cuda"] = 1e3 * best(run) / 10
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[5000, 20000, 80000])
    parser.add_argument("--models", nargs="+", default=list(MODELS))
    parser.add_argument("--rounds", type=int, default=30, help="timing rounds (min is kept)")
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/ep_step.json"))
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    devices = available_devices()
    cuda = [d for d in devices if d.startswith("cuda")][:1]
    warp_devices = ["cpu", *cuda]
    bw_dram = copy_bandwidth(256 * MiB)
    bw_cuda = device_bandwidth(cuda[0]) if cuda else None
    rows, diffusion = [], []
    for n_target in args.sizes:
        x, fibres = lattice_block(n_target)
        n = len(x)
        n_steps = max(5, round(1e5 / n))  # runs of 5–50 ms: short, so many fit between others
        for model in args.models:
            reference, warp_sims = simulations(x, fibres, model, n_steps, warp_devices)
            op = reference.operator
            pairs = op.neighbours.n_pairs
            if model == args.models[0]:
                drow = {
                    "n": n,
                    "pairs_per_particle": pairs / n,
                    **diffusion_row(op, warp_devices, args.rounds),
                }
                diffusion.append(drow)
            floor = traffic_floor(n, pairs, reference.model.n_states)
            floor64 = traffic_floor(n, pairs, reference.model.n_states, real=8, integer=8)
            if model == args.models[0]:
                bw_ws = copy_bandwidth(floor["working_set_bytes"])
            steps = reference.run().steps
            times = interleaved(
                {"numpy": runner(reference), **{k: runner(v) for k, v in warp_sims.items()}},
                args.rounds,
            )
            row: dict[str, Any] = {
                "n": n,
                "pairs_per_particle": pairs / n,
                "model": model,
                "dt_ms": reference.dt,
                "steps_timed": steps,
                "numpy_ms_per_step": 1e3 * times["numpy"] / steps,
                "floor_f32": floor,
                "floor_f64_total_bytes": floor64["total_bytes"],
                "copy_bandwidth_working_set_B_per_s": bw_ws,
                "floor_ms_dram": 1e3 * floor["total_bytes"] / bw_dram,
                "floor_ms_working_set": 1e3 * floor["total_bytes"] / bw_ws,
                "react_half_step_ms": react_ms(reference, warp_devices),
            }
            for device, sim in warp_sims.items():
                tag = "cuda" if device.startswith("cuda") else device
                row[f"warp_{tag}_ms_per_step"] = 1e3 * times[device] / steps
                row[f"warp_{tag}_traffic"] = {"uploads": sim.uploads, "downloads": sim.downloads}
            row["packed4_vs_warp_max_dv"] = float(
                np.abs(last_frame(warp_sims["cpu_packed4"]) - last_frame(warp_sims["cpu"])).max()
            )
            if bw_cuda:
                row["floor_ms_cuda"] = 1e3 * floor["total_bytes"] / bw_cuda
            for key in [k for k in row if k.endswith("_ms_per_step")]:
                row[key.replace("_ms_per_step", "_updates_per_s")] = n / (1e-3 * row[key])
            rows.append(row)
            print_row(row, cuda=bool(cuda), header=len(rows) == 1, bw_dram=bw_dram)
    print_diffusion(diffusion)
    print_findings(rows, diffusion)
    machine = {
        "cpu": cpu_name(),
        "l3_cache": _read("/sys/devices/system/cpu/cpu0/cache/index3/size"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "warp": wp.config.version,
        "cores_used": 1,
        "cuda_device": cuda[0] if cuda else None,
        "mech2ep": __version__,
        "copy_bandwidth_dram_B_per_s": bw_dram,
        "copy_bandwidth_cuda_B_per_s": bw_cuda,
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(
        json.dumps({"machine": machine, "rows": rows, "diffusion": diffusion}, indent=1)
    )
    print(f"wrote {args.json}")


# ---------------------------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------------------------


def print_row(row: dict[str, Any], *, cuda: bool, header: bool, bw_dram: float) -> None:
    """One line of the step table (the header first)."""
    if header:
        print(f"EP step, one CPU core; copy bandwidth (256 MiB np.copyto) {bw_dram / 1e9:.1f} GB/s")
        cols = ["N", "pairs/N", "model", "dt ms", "NumPy ms", "Warp CPU ms", "packed4 ms"]
        cols += ["CUDA ms"] if cuda else []
        cols += ["NumPy upd/s", "Warp CPU upd/s", "floor MB", "floor ms DRAM", "floor ms WS"]
        print(" | ".join(cols))
    cells = [
        f"{row['n']:,}",
        f"{row['pairs_per_particle']:.1f}",
        row["model"],
        f"{row['dt_ms']:.3f}",
        f"{row['numpy_ms_per_step']:.2f}",
        f"{row['warp_cpu_ms_per_step']:.2f}",
        f"{row['warp_cpu_packed4_ms_per_step']:.2f}",
    ]
    cells += [f"{row['warp_cuda_ms_per_step']:.3f}"] if cuda else []
    cells += [
        f"{row['numpy_updates_per_s']:.2e}",
        f"{row['warp_cpu_updates_per_s']:.2e}",
        f"{row['floor_f32']['total_bytes'] / 1e6:.1f}",
        f"{row['floor_ms_dram']:.2f}",
        f"{row['floor_ms_working_set']:.2f}",
    ]
    print(" | ".join(cells), flush=True)


def print_diffusion(diffusion: list[dict[str, Any]]) -> None:
    """The table of one evaluation of L u."""
    keys = [
        ("numpy_reference_ms", "NumPy ref"),
        ("scipy_csr_f64_ms", "SciPy f64"),
        ("scipy_csr_f32_ms", "SciPy f32"),
        ("warp_cpu_ms", "Warp CPU"),
        ("warp_cpu_options_ms", "-O3, no grid stride"),
        ("warp_cpu_while_ms", "while loop"),
        ("warp_cpu_packed4_ms", "packed vec4"),
        ("warp_cuda_ms", "Warp CUDA"),
    ]
    keys = [(k, label) for k, label in keys if k in diffusion[0]]
    print("\nOne evaluation of L u, ms")
    print(" | ".join(["N", "pairs/N"] + [label for _, label in keys]))
    for d in diffusion:
        cells = [f"{d['n']:,}", f"{d['pairs_per_particle']:.1f}"]
        print(" | ".join(cells + [f"{d[k]:.3f}" for k, _ in keys]))


def print_findings(rows: list[dict[str, Any]], diffusion: list[dict[str, Any]]) -> None:
    """The goal and the Warp-versus-SciPy comparison, in words."""
    print()
    for d in diffusion:
        ratio = d["warp_cpu_ms"] / d["scipy_csr_f32_ms"]
        tried = {k: d[f"warp_cpu_{k}_ms"] for k in ("options", "while", "packed4")}
        fastest = min(tried, key=lambda k: tried[k])
        print(
            f"N = {d['n']:,}: Warp CPU L u takes {d['warp_cpu_ms']:.2f} ms, {ratio:.2f}x SciPy's "
            f"float32 CSR mat-vec ({d['scipy_csr_f32_ms']:.2f} ms)"
            + (" — slower" if ratio > 1 else "")
            + f"; fastest variant tried: {fastest} {tried[fastest]:.2f} ms"
        )
    goal = [r for r in rows if abs(r["n"] - GOAL_N) < 0.2 * GOAL_N]
    for r in goal:
        met = "met" if r["warp_cpu_ms_per_step"] < GOAL_MS else "NOT met"
        met4 = "met" if r["warp_cpu_packed4_ms_per_step"] < GOAL_MS else "not met"
        print(
            f"goal (< {GOAL_MS} ms per step at {r['n']:,} particles, one core), {r['model']}: "
            f"{met} — Warp CPU {r['warp_cpu_ms_per_step']:.2f} ms (with the packed-vec4 "
            f"diffusion {r['warp_cpu_packed4_ms_per_step']:.2f} ms: {met4}), NumPy "
            f"{r['numpy_ms_per_step']:.2f} ms, traffic floor {r['floor_ms_dram']:.2f} ms (DRAM)"
            f" / {r['floor_ms_working_set']:.2f} ms (working set in cache)"
        )


def cpu_name() -> str:
    """The CPU's model name (Linux), else what ``platform`` knows."""
    for line in _read("/proc/cpuinfo").splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def _read(path: str) -> str:
    try:
        return Path(path).read_text().strip()
    except OSError:
        return ""


if __name__ == "__main__":
    main()

"""Cost of one mechanics sub-step of the SPH solid on a heart (Warp, one CPU core).

DESIGN.md's anchor: SPHinXsys costs 1.60 µs per particle per mechanics sub-step on its heart
case (14,333 particles, 39 neighbours; 1.32 µs built for the native instruction set); our
target is half of its best. Times the three recorded launches of a sub-step (stress,
velocity, move) and, side by side in the same run, the velocity kernel as it was before the
neighbours' P̃_j and v_j were packed into one array and the pair's ∇W and viscous weight into
one vec4 (five array reads per pair instead of three). The state is a small random displacement
(no inverted particle, so every particle evaluates the full stress) reset before
each round. Minimum over interleaved rounds. Prints a table, writes JSON.

    taskset -c 0 python benchmarks/solid_step.py [--dp 2] [--rounds 7] [--steps 50]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from mech2ep.geometry import make_heart
from mech2ep.sim._warp import warp
from mech2ep.sim.electromechanics import heart_solid
from mech2ep.sim.solid import SolidConfig

wp = warp()


@wp.kernel
def velocity_separate_arrays(
    offsets: wp.array(dtype=wp.int32),
    index: wp.array(dtype=wp.int32),
    gw: wp.array(dtype=wp.vec3),
    gw_sum: wp.array(dtype=wp.vec3),
    visc: wp.array(dtype=wp.float32),
    pt: wp.array(dtype=wp.mat33),
    u: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    volume: wp.array(dtype=wp.float32),
    inv_mass: wp.array(dtype=wp.float32),
    spring: wp.array(dtype=wp.float32),
    damping: wp.array(dtype=wp.float32),
    external: wp.array(dtype=wp.vec3),
    free: wp.array(dtype=wp.float32),
    eta: float,
    dt: float,
    v_new: wp.array(dtype=wp.vec3),
) -> None:
    """The velocity kernel with P̃, v, ∇W and the viscous weight in separate arrays (before)."""
    i = wp.tid()
    vi = v[i]
    elastic = pt[i] * gw_sum[i]
    viscous = wp.vec3(0.0)
    k = offsets[i]
    end = offsets[i + 1]
    while k < end:
        j = index[k]
        elastic += pt[j] * gw[k]
        viscous += visc[k] * (v[j] - vi)
        k += 1
    force = volume[i] * (elastic + eta * viscous - spring[i] * u[i] + external[i])
    relax = 1.0 + dt * damping[i] * volume[i] * inv_mass[i]
    v_new[i] = (free[i] / relax) * (vi + (dt * inv_mass[i]) * force)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dp", type=float, default=2.0)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/solid_step.json"))
    args = parser.parse_args()
    heart = make_heart(1, 116, args.dp)
    solid = heart_solid(heart, SolidConfig(), None, device="cpu")
    rng = np.random.default_rng(0)
    u0 = 1e-3 * rng.standard_normal((solid.n, 3))
    v0 = 1e-3 * rng.standard_normal((solid.n, 3))
    solid.set_state(u0, v0)
    solid.set_tension(5.0 * rng.random(solid.n))
    solid.substep(solid.dt)
    stress, velocity, move = solid._launches[solid.dt]
    nb, device = solid.neighbours, solid.device
    gw = wp.array(
        (solid.volume[nb.index][:, None] * solid.gradient).astype(np.float32),
        dtype=wp.vec3,
        device=device,
    )
    visc = wp.array(solid.visc_weight.astype(np.float32), dtype=wp.float32, device=device)
    pt = wp.zeros(solid.n, dtype=wp.mat33, device=device)
    v_new = wp.zeros(solid.n, dtype=wp.vec3, device=device)

    def reset() -> None:
        """Same state before every round; P̃ of it in both layouts."""
        solid.set_state(u0, v0)
        stress.launch()
        pt.assign(solid._state.numpy()[:, :3, :])

    reset()
    inputs = [
        solid._offsets,
        solid._index,
        gw,
        solid._gw_sum,
        visc,
        pt,
        solid._u,
        solid._v,
        solid._volume,
        solid._inv_mass,
        solid._spring,
        solid._damping,
        solid._external,
        solid._free,
        float(solid.config.viscosity),
        float(solid.dt),
        v_new,
    ]
    old = wp.launch(
        velocity_separate_arrays, dim=solid.n, inputs=inputs, record_cmd=True, device=device
    )
    velocity.launch()
    old.launch()
    agree = float(np.abs(v_new.numpy() - solid._v_new.numpy()).max())
    variants = {
        "sub-step (stress + velocity + move)": [stress, velocity, move],
        "stress kernel": [stress],
        "velocity kernel": [velocity],
        "velocity kernel, separate arrays (before)": [old],
    }
    best = {name: float("inf") for name in variants}
    for _ in range(args.rounds):
        for name, launches in variants.items():
            reset()
            started = time.perf_counter()
            for _ in range(args.steps):
                for command in launches:
                    command.launch()
            best[name] = min(best[name], (time.perf_counter() - started) / args.steps)
    pairs = solid.neighbours.n_pairs / solid.n
    print(f"dp {args.dp} mm, {solid.n} particles, {pairs:.1f} pairs per particle")
    rows = []
    for name, seconds in best.items():
        us = 1e6 * seconds / solid.n
        rows.append({"what": name, "ms": 1e3 * seconds, "us_per_particle": us})
        print(f"{name:40s} {1e3 * seconds:8.3f} ms  {us:.3f} µs/particle")
    ratio = best["velocity kernel, separate arrays (before)"] / best["velocity kernel"]
    print(f"velocity kernel: before/after = {ratio:.2f} (max |Δv_new| {agree:.1e} mm/ms)")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(
        json.dumps(
            {
                "dp_mm": args.dp,
                "particles": solid.n,
                "pairs_per_particle": pairs,
                "rows": rows,
                "velocity_before_over_after": ratio,
                "velocity_max_abs_difference": agree,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()

"""Cost of one mechanics sub-step of the SPH solid on a heart (Warp, one CPU core).

The anchor (docs/sph.md, "Cost anchor"): SPHinXsys costs 1.60 µs per particle per mechanics
sub-step on its heart case (14,333 particles, 39 neighbours; 1.32 µs built for the native
instruction set); our target is half of its best. Times the recorded launches of a
sub-step, side by side in the same run:

- before (the 5th session's kernels): the stress kernel forming u_j − u_i for every pair and
  calling exp/log where each term is formed (kept here as it was), the forces gathered by
  particle over all pairs, the move;
- by particle (the GPU's default): today's stress kernel (F = I + Σ u_j ⊗ g_k − u_i ⊗ Σ g_k,
  the library calls first and branch-free), the same gather;
- by pair (the CPU's default): today's stress kernel, the forces once per pair i < j with
  scatter to both, the update.

The state is a small random displacement (no inverted particle, so every particle evaluates
the full stress) reset before each round. Minimum over interleaved rounds. Prints a table,
writes JSON.

    taskset -c 0 python benchmarks/solid_step.py [--dp 2] [--rounds 25] [--steps 20]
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
from mech2ep.sim.kernels.solid import _store, mat34, mat43
from mech2ep.sim.solid import SolidConfig

wp = warp()


@wp.func
def _tension_only(e: float, a: float, b: float) -> float:
    """ψ = a e exp(b e²) for e > 0, else 0 (as the law was written before)."""
    if e > 0.0:
        return a * e * wp.exp(b * e * e)
    return 0.0


@wp.kernel
def stress_with_differences(
    offsets4: wp.array(dtype=wp.int32),
    index4: wp.array(dtype=wp.vec4i),
    g4: wp.array(dtype=mat43),
    u: wp.array(dtype=wp.vec3),
    fiber: wp.array(dtype=wp.vec3),
    sheet: wp.array(dtype=wp.vec3),
    bt: wp.array(dtype=wp.mat33),
    tension: wp.array(dtype=wp.float32),
    params: wp.array(dtype=wp.float32),
    v: wp.array(dtype=wp.vec3),
    state: wp.array(dtype=mat43),
    jac: wp.array(dtype=wp.float32),
    inv1: wp.array(dtype=wp.float32),
    bounds: wp.array(dtype=wp.float32),
) -> None:
    """The stress kernel before: F_i = I + Σ_k (u_j − u_i) ⊗ g_k, a difference per pair, and
    each library call (exp, log) where its term is formed, behind a branch for fibre/sheet."""
    i = wp.tid()
    ui = u[i]
    f = wp.identity(n=3, dtype=wp.float32)
    k = offsets4[i]
    end = offsets4[i + 1]
    while k < end:
        j = index4[k]
        d0 = u[j[0]] - ui
        d1 = u[j[1]] - ui
        d2 = u[j[2]] - ui
        d3 = u[j[3]] - ui
        differences = mat34(
            d0[0], d1[0], d2[0], d3[0], d0[1], d1[1], d2[1], d3[1], d0[2], d1[2], d2[2], d3[2]
        )  # fmt: skip
        f += differences * g4[k]
        k += 1
    det = wp.determinant(f)
    i1 = wp.ddot(f, f)
    jac[i] = det
    inv1[i] = i1
    wp.atomic_min(bounds, 0, det)
    wp.atomic_max(bounds, 1, i1)
    if not (det > 0.0):
        _store(state, i, wp.mat33(0.0), v[i])
        return
    f0 = fiber[i]
    s0 = sheet[i]
    ff = f * f0
    ss = f * s0
    i8 = wp.dot(ff, ss)
    psi_f = _tension_only(wp.dot(ff, ff) - 1.0, params[2], params[3])
    psi_s = _tension_only(wp.dot(ss, ss) - 1.0, params[4], params[5])
    psi_fs = params[6] * i8 * wp.exp(params[7] * i8 * i8)
    inv_t = wp.transpose(wp.inverse(f))
    p = params[0] * wp.exp(params[1] * (i1 - 3.0)) * f
    p += (params[8] * wp.log(det) - params[0]) * inv_t
    p += (2.0 * psi_f + tension[i]) * wp.outer(ff, f0)
    p += 2.0 * psi_s * wp.outer(ss, s0)
    p += psi_fs * (wp.outer(ff, s0) + wp.outer(ss, f0))
    _store(state, i, p * bt[i], v[i])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dp", type=float, default=2.0)
    parser.add_argument("--rounds", type=int, default=25)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/solid_step.json"))
    args = parser.parse_args()
    heart = make_heart(1, 116, args.dp)
    solids = {
        by_pair: heart_solid(heart, SolidConfig(), None, device="cpu", by_pair=by_pair)
        for by_pair in (True, False)
    }
    rng = np.random.default_rng(0)
    n = solids[True].n
    u0 = 1e-2 * rng.standard_normal((n, 3))
    v0 = 1e-3 * rng.standard_normal((n, 3))
    tension = 5.0 * rng.random(n)
    for solid in solids.values():
        solid.set_state(u0, v0)
        solid.set_tension(tension)
        solid.substep(solid.dt)
    stress, pair_forces, finish = solids[True]._launches[solids[True].dt]
    gather = solids[False]
    _, velocity, move = gather._launches[gather.dt]
    before_stress = wp.launch(
        stress_with_differences,
        dim=n,
        inputs=[
            gather._offsets4,
            gather._index4,
            gather._g4,
            gather._u,
            gather._fiber,
            gather._sheet,
            gather._bt,
            gather._tension,
            gather._params,
            gather._v,
            gather._state,
            gather._jac,
            gather._inv1,
            gather._bounds,
        ],
        record_cmd=True,
        device=gather.device,
    )
    stress_gather = gather._launches[gather.dt][0]

    def reset() -> None:
        for solid in solids.values():
            solid.set_state(u0, v0)

    reset()
    results = {}
    for name, launches, solid in [
        ("before", [before_stress, velocity, move], gather),
        ("by particle", [stress_gather, velocity, move], gather),
        ("by pair", [stress, pair_forces, finish], solids[True]),
    ]:
        reset()
        for command in launches:
            command.launch()
        results[name] = solid.velocity()
    reference = results["before"]
    agree = {
        name: float(np.abs(v - reference).max() / np.abs(reference).max())
        for name, v in results.items()
    }
    variants = {
        "sub-step before (differences, gather, move)": [before_stress, velocity, move],
        "sub-step by particle (GPU default)": [stress_gather, velocity, move],
        "sub-step by pair (CPU default)": [stress, pair_forces, finish],
        "stress kernel before": [before_stress],
        "stress kernel": [stress],
        "forces by particle + move": [velocity, move],
        "forces by pair + update": [pair_forces, finish],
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
    pairs = solids[True].neighbours.n_pairs / n
    print(f"dp {args.dp} mm, {n} particles, {pairs:.1f} pairs per particle")
    rows = []
    for name, seconds in best.items():
        us = 1e6 * seconds / n
        rows.append({"what": name, "ms": 1e3 * seconds, "us_per_particle": us})
        print(f"{name:45s} {1e3 * seconds:8.3f} ms  {us:.3f} µs/particle")
    before = best["sub-step before (differences, gather, move)"]
    ratios = {
        "by_particle": before / best["sub-step by particle (GPU default)"],
        "by_pair": before / best["sub-step by pair (CPU default)"],
        "stress": best["stress kernel before"] / best["stress kernel"],
        "forces": best["forces by particle + move"] / best["forces by pair + update"],
    }
    print(
        f"sub-step before/after: by particle {ratios['by_particle']:.2f}×, by pair "
        f"{ratios['by_pair']:.2f}×; stress kernel {ratios['stress']:.2f}×, forces by pair vs "
        f"by particle {ratios['forces']:.2f}× (max |Δv|/max |v| after one step vs before: "
        + ", ".join(f"{k} {v:.1e}" for k, v in agree.items() if k != "before")
        + ")"
    )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(
        json.dumps(
            {
                "dp_mm": args.dp,
                "particles": n,
                "pairs_per_particle": pairs,
                "rows": rows,
                "before_over_after": ratios,
                "velocity_rel_difference_to_before": agree,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()

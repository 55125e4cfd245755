"""Wall time of a full focal electromechanical simulation (issue 4's performance goal).

For each dp: build the heart (template 1, seed 116), run AP S1 with mechanics for the full
duration (2600 ms) through :func:`mech2ep.data.simulation.simulate_to_store` on one CPU core
(or the device given), and report particles, EP steps, mechanics sub-steps, the split of the
wall time between EP and mechanics, and µs per particle per mechanics sub-step. Prints a
table and writes JSON.

With ``--baseline`` each dp also runs, first, with the paper's bulk modulus (no
``max_bulk_modulus`` cap: the default before the cap) and the table gives the ratio.

    taskset -c 0 python benchmarks/simulate.py [--dp 3 2] [--duration 2600] [--device auto]
        [--baseline]
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

from mech2ep.data.simulation import build_heart, simulate_to_store
from mech2ep.data.store import open_store
from mech2ep.sim.config import SimulationConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dp", type=float, nargs="+", default=[3.0, 2.0])
    parser.add_argument("--duration", type=float, default=2600.0)
    parser.add_argument("--device", default="auto")
    parser.add_argument("--mass-scaling", type=float, default=None)
    parser.add_argument(
        "--baseline", action="store_true", help="also run without the bulk-modulus cap"
    )
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/simulate.json"))
    args = parser.parse_args()
    rows = []
    variants = (["uncapped"] if args.baseline else []) + ["default"]
    runs = [(dp, variant) for dp in args.dp for variant in variants]
    for dp, variant in runs:
        overrides = {
            "seed": 116,
            "geometry.dp": dp,
            "duration": args.duration,
            "device": args.device,
            "electrophysiology.interval": 1000.0,
        }
        if args.mass_scaling is not None:
            overrides["mechanics.mass_scaling"] = args.mass_scaling
        if variant == "uncapped":
            overrides["mechanics.max_bulk_modulus"] = None
        config = SimulationConfig.from_sources(None, overrides)
        started = time.perf_counter()
        heart = build_heart(config)
        heart_s = time.perf_counter() - started
        with tempfile.TemporaryDirectory() as tmp:
            path = simulate_to_store(heart, config, Path(tmp) / "bench.zarr")
            attrs = open_store(path).attrs
        total = attrs["simulation_wall_s"]
        mech = attrs["mechanics_wall_s"]
        row = {
            "dp_mm": dp,
            "variant": variant,
            "bulk_modulus_kpa": attrs["bulk_modulus_kpa"],
            "particles": heart.n_particles,
            "heart_s": round(heart_s, 1),
            "ep_steps": attrs["steps"],
            "ep_dt_ms": attrs["dt_ms"],
            "mechanics_substeps": attrs["mechanics_substeps"],
            "mechanics_dt_ms": attrs["mechanics_dt_ms"],
            "simulation_s": total,
            "mechanics_s": mech,
            "ep_and_io_s": round(total - mech, 1),
            "us_per_particle_substep": round(
                1e6 * mech / (heart.n_particles * attrs["mechanics_substeps"]), 3
            ),
            "backend": attrs["backend"],
        }
        rows.append(row)
        before = [r for r in rows if r["dp_mm"] == dp and r["variant"] == "uncapped"]
        if variant == "default" and before:
            row["speedup_over_uncapped"] = round(before[0]["simulation_s"] / total, 2)
        print(
            f"{variant:8s} K {row['bulk_modulus_kpa']:5.0f} kPa  "
            f"dp {dp:3g} mm  {row['particles']:6d} particles  EP {row['ep_steps']:6d} steps  "
            f"mech {row['mechanics_substeps']:7d} sub-steps (dt {row['mechanics_dt_ms']:.4f})  "
            f"total {total:7.1f} s = mech {mech:7.1f} + EP/IO {row['ep_and_io_s']:6.1f}  "
            f"{row['us_per_particle_substep']:.3f} µs/particle/sub-step"
            + (f"  ({row['speedup_over_uncapped']}x)" if "speedup_over_uncapped" in row else ""),
            flush=True,
        )
    out = {
        "machine": platform.processor() or platform.machine(),
        "duration_ms": args.duration,
        "rows": rows,
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()

"""Effect of mass scaling and a reduced bulk modulus on the motion of a coupled heart beat.

Issue 4, "speed honestly obtained": runs the same focal AP beat (same heart, same seed) with
the physical mass and ν = 0.4995, then with each variant (``key=value`` overrides of
SolidConfig, comma-separated), and reports for each the RMS over particles and frames of the
displacement difference to the first run, relative to the first run's RMS displacement,
with the mechanics step and wall time. Prints a table and writes JSON.

    python benchmarks/mass_scaling.py [--dp 3] [--duration 600] [--drag 0.3]
        [--material goktepe] [--young 10] [--k-t 100]
        [--variants mass_scaling=4 poisson=0.495 "poisson=0.495,mass_scaling=4"]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from mech2ep.geometry import make_heart
from mech2ep.sim.coupled import Frame
from mech2ep.sim.coupled import run as run_coupled
from mech2ep.sim.electromechanics import heart_solid
from mech2ep.sim.ep import EPConfig, EPSimulation
from mech2ep.sim.solid import SolidConfig

DEFAULTS = SolidConfig()


def run(heart, ep_config: EPConfig, solid_config: SolidConfig, device: str) -> dict:
    ep = EPSimulation(heart.positions, heart.volume, heart.fiber, heart.dp, ep_config)
    solid = heart_solid(heart, solid_config, ep.setup.het.scar, device=device)
    frames: list[np.ndarray] = []

    def record(frame: Frame) -> None:
        assert frame.positions is not None
        frames.append(frame.positions - solid.reference)

    started = time.perf_counter()
    result = run_coupled(ep, solid, [record])
    assert result.mechanics is not None
    return {
        "u": np.stack(frames),
        "wall_s": time.perf_counter() - started,
        "mech_wall_s": result.mechanics["mechanics_wall_s"],
        "dt_ms": solid.dt,
        "substeps": result.mechanics["mechanics_substeps"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dp", type=float, default=3.0)
    parser.add_argument("--duration", type=float, default=600.0)
    parser.add_argument(
        "--variants",
        nargs="+",
        default=["mass_scaling=2", "mass_scaling=4", "mass_scaling=8", "poisson=0.495"],
    )
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--drag", type=float, default=DEFAULTS.drag)
    parser.add_argument("--viscosity", type=float, default=DEFAULTS.viscosity)
    parser.add_argument("--base-stiffness", type=float, default=DEFAULTS.base_stiffness)
    parser.add_argument("--material", default=DEFAULTS.material)
    parser.add_argument("--young", type=float, default=DEFAULTS.young, help="E, kPa")
    parser.add_argument("--k-t", type=float, default=DEFAULTS.k_t)
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/mass_scaling.json"))
    args = parser.parse_args()
    heart = make_heart(1, 116, args.dp)
    ep_config = EPConfig(duration=args.duration, dt_save=10.0, interval=1000.0, seed=3, d_iso=0.2)
    rows = []
    reference = None
    base = {
        "mass_scaling": 1.0,
        "drag": args.drag,
        "viscosity": args.viscosity,
        "base_stiffness": args.base_stiffness,
        "material": args.material,
        "young": args.young,
        "k_t": args.k_t,
        "poisson": 0.4995,  # the paper's ν and its bulk modulus: the unscaled model
        "max_bulk_modulus": None,
    }
    for variant in ["reference", *args.variants]:
        overrides = (
            {}
            if variant == "reference"
            else dict((k, float(v)) for k, v in (item.split("=") for item in variant.split(",")))
        )
        config = SolidConfig(**{**base, **overrides})
        result = run(heart, ep_config, config, args.device)
        u = result.pop("u")
        if reference is None:
            reference = u
        rms_ref = float(np.sqrt(np.mean(np.sum(reference**2, axis=2))))
        diff = float(np.sqrt(np.mean(np.sum((u - reference) ** 2, axis=2))))
        rows.append(
            {
                "variant": variant,
                "dt_ms": result["dt_ms"],
                "substeps": result["substeps"],
                "mech_wall_s": round(result["mech_wall_s"], 2),
                "rms_displacement_mm": float(np.sqrt(np.mean(np.sum(u**2, axis=2)))),
                "peak_displacement_mm": float(np.linalg.norm(u, axis=2).max()),
                "rel_rms_difference": diff / rms_ref,
            }
        )
        r = rows[-1]
        print(
            f"{variant:32s}  dt {r['dt_ms']:.4f} ms  substeps {r['substeps']:7d}  "
            f"mech {r['mech_wall_s']:7.1f} s  rms {r['rms_displacement_mm']:.3f} mm  "
            f"peak {r['peak_displacement_mm']:.2f} mm  "
            f"rel diff {100 * r['rel_rms_difference']:.2f} %",
            flush=True,
        )
    out = {
        "dp_mm": args.dp,
        "drag": args.drag,
        "viscosity": args.viscosity,
        "base_stiffness": args.base_stiffness,
        "material": args.material,
        "young": args.young,
        "k_t": args.k_t,
        "particles": heart.n_particles,
        "duration_ms": args.duration,
        "rows": rows,
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()

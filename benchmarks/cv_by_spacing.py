"""Conduction velocity, APD and wavelength at the spacings datasets run (issue 14.2).

For each ionic model, diffusivity and dp, a plane wave crosses a 60 mm slab with fibres along
and across its path; the speed is fitted over 20-45 mm. The time step is the simulator's own
(``dt_max`` None, as in datasets) unless ``--dt-max`` caps it. Each speed stands beside the
converged reference of the continuum model, the 1-D finite-difference cable (dx 0.05 mm), and
the wavelength is speed × APD90 (single cell).

    python benchmarks/cv_by_spacing.py [--models AP FK MS BOCF] [--dp 1 2 3]
        [--d-iso 0.1 0.3] [--d-ratio 3] [--json docs/results/cv_by_spacing.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from mech2ep.sim.conduction import cable_speed, planar_wave_speed
from mech2ep.verify.ep import single_cell

LENGTH, WINDOW = 60.0, (20.0, 45.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", nargs="+", default=["AP", "FK", "MS", "BOCF"])
    parser.add_argument("--dp", nargs="+", type=float, default=[1.0, 2.0, 3.0])
    parser.add_argument("--d-iso", nargs="+", type=float, default=[0.1, 0.3])
    parser.add_argument("--d-ratio", type=float, default=3.0)
    parser.add_argument("--dt-max", type=float, default=None)
    parser.add_argument("--json", type=Path, default=Path("docs/results/cv_by_spacing.json"))
    args = parser.parse_args()

    rows = []
    print(f"{'model':5} {'D_iso':>5} {'dp':>4} {'along':>7} {'/cable':>7} {'across':>7} "
          f"{'/cable':>7} {'APD90':>6} {'λ along':>8} {'λ across':>8} {'s':>5}")  # fmt: skip
    for model in args.models:
        apd = single_cell(model).apd90_ms
        for d_iso in args.d_iso:
            cable = {
                "along": cable_speed(model, d_iso * args.d_ratio),
                "across": cable_speed(model, d_iso),
            }
            for dp in args.dp:
                started = time.perf_counter()
                speed = {
                    name: planar_wave_speed(
                        model, dp, d_iso, args.d_ratio, fibre, length=LENGTH, window=WINDOW,
                        dt_max=args.dt_max, dt_save=1.0, duration=1.3 * WINDOW[1] / 0.05,
                    )
                    for name, fibre in (("along", (1.0, 0.0, 0.0)), ("across", (0.0, 1.0, 0.0)))
                }  # fmt: skip
                wall = time.perf_counter() - started
                row = {
                    "model": model,
                    "d_iso": d_iso,
                    "d_ratio": args.d_ratio,
                    "dp_mm": dp,
                    "apd90_ms": apd,
                    "wall_s": round(wall, 2),
                }
                for name in ("along", "across"):
                    row[f"{name}_mm_per_ms"] = speed[name]
                    row[f"{name}_cable_mm_per_ms"] = cable[name]
                    row[f"{name}_ratio"] = speed[name] / cable[name]
                    row[f"wavelength_{name}_mm"] = speed[name] * apd
                rows.append(row)
                print(
                    f"{model:5} {d_iso:5.2f} {dp:4.1f} {speed['along']:7.3f} "
                    f"{row['along_ratio']:7.2f} {speed['across']:7.3f} {row['across_ratio']:7.2f} "
                    f"{apd:6.0f} {row['wavelength_along_mm']:8.0f} "
                    f"{row['wavelength_across_mm']:8.0f} {wall:5.1f}",
                    flush=True,
                )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    clean = [{k: (None if isinstance(v, float) and not np.isfinite(v) else v)
              for k, v in r.items()} for r in rows]  # fmt: skip
    args.json.write_text(json.dumps({"window_mm": WINDOW, "length_mm": LENGTH, "rows": clean},
                                    indent=1) + "\n")  # fmt: skip
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()

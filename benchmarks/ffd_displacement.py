"""How far free-form deformation moves the template surface, over many seeds.

For seeds 0 … n−1 (template = seed mod 10 + 1) this draws N_deform and σ_deform as
``make_heart`` does, deforms the template surface (redrawing folds) and records the vertex
displacement |x' − x| in mm. Prints a table and writes JSON.

    python benchmarks/ffd_displacement.py [--seeds 100] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from mech2ep.geometry import heart as heart_module
from mech2ep.geometry.templates import TEMPLATES, template_surface


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument(
        "--json", type=Path, default=Path("benchmarks/results/ffd_displacement.json")
    )
    args = parser.parse_args()
    rows = []
    started = time.perf_counter()
    for seed in range(args.seeds):
        template = seed % len(TEMPLATES) + 1
        rng = np.random.default_rng(seed)  # same draw order as make_heart
        n = int(rng.integers(heart_module.N_DEFORM_RANGE[0], heart_module.N_DEFORM_RANGE[1] + 1))
        sigma = float(rng.uniform(*heart_module.SIGMA_DEFORM_RANGE))
        heart_module._draw_angles(rng, None, None)
        base = template_surface(template)
        _, redraws, u = heart_module._deform(base, n, sigma, rng, 50, template)
        rows.append(
            {
                "seed": seed,
                "template": template,
                "n_deform": n,
                "sigma_deform": sigma,
                "redraws": redraws,
                "mean_mm": float(u.mean()),
                "p95_mm": float(np.percentile(u, 95)),
                "max_mm": float(u.max()),
            }
        )
    wall = time.perf_counter() - started
    table = {k: np.array([r[k] for r in rows]) for k in ("mean_mm", "p95_mm", "max_mm", "redraws")}
    print(f"FFD vertex displacement over {args.seeds} seeds (mm; percentiles over seeds)")
    print(f"{'per heart':>12} {'p5':>7} {'p25':>7} {'p50':>7} {'p75':>7} {'p95':>7} {'max':>7}")
    for key in ("mean_mm", "p95_mm", "max_mm", "redraws"):
        q = np.percentile(table[key], [5, 25, 50, 75, 95, 100])
        print(f"{key:>12} " + " ".join(f"{v:7.2f}" for v in q))
    sigmas = np.array([r["sigma_deform"] for r in rows])
    ns = np.array([r["n_deform"] for r in rows])
    slope = np.polyfit(sigmas, table["mean_mm"], 1)[0]
    print(
        f"mean displacement ≈ {slope:.1f} mm per unit σ_deform; total redraws "
        f"{int(table['redraws'].sum())}; wall {wall:.0f} s"
    )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(
        json.dumps(
            {
                "rows": rows,
                "wall_s": wall,
                "corr_n_deform_mean": float(np.corrcoef(ns, table["mean_mm"])[0, 1]),
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()

"""Time each step of building one heart at dp ∈ {4, 3, 2} mm on one CPU core.

Steps (as ``make_heart`` records them in ``info["timings_s"]``): template (marching cubes,
pyacvd remeshing, repair), deform_and_repair (FFD with fold checks, MeshFix), particles
(lattice fill, surface flags, regions), transmural (Laplace solves, gradients), fibres.
The template cache is cleared before each heart so every row pays for the whole pipeline.

    python benchmarks/geometry.py [--template 1] [--seed 0] [--dp 4 3 2] [--json FILE]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one core, before numpy loads its BLAS

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
from pathlib import Path  # noqa: E402

from mech2ep import __version__  # noqa: E402
from mech2ep.geometry import make_heart  # noqa: E402
from mech2ep.geometry.templates import template_surface  # noqa: E402

STEPS = ("template", "deform_and_repair", "particles", "transmural", "fibres")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--template", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--dp", type=float, nargs="+", default=[4.0, 3.0, 2.0])
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/geometry.json"))
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    rows = []
    for dp in args.dp:
        template_surface.cache_clear()
        heart = make_heart(args.template, args.seed, dp)
        t = heart.info["timings_s"]
        rows.append(
            {
                "dp_mm": dp,
                "n_particles": heart.n_particles,
                **{s: t[s] for s in STEPS},
                "total_s": heart.info["seconds"],
            }
        )
    header = (
        f"{'dp mm':>6} {'particles':>9} " + " ".join(f"{s:>17}" for s in STEPS) + f" {'total s':>8}"
    )
    print(f"make_heart(template={args.template}, seed={args.seed}), one core, seconds per step")
    print(header)
    for r in rows:
        print(
            f"{r['dp_mm']:6.1f} {r['n_particles']:9d} "
            + " ".join(f"{r[s]:17.2f}" for s in STEPS)
            + f" {r['total_s']:8.2f}"
        )
    machine = {
        "cpu": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "cores_used": 1,
        "mech2ep": __version__,
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"machine": machine, "rows": rows}, indent=1))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()

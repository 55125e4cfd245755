"""The FEM heart's mechanics alone, replayed under solver variants side by side (issue 32).

The EP of a FEM heart costs under 3 % of a run; the quasi-static Newton solves the rest. This
script runs the EP once (no mechanics) and records the nodal active tension at every saved
frame, then solves the same sequence of equilibria once per variant of the mechanics options,
in one process, one after another, each from a fresh solid: CPU seconds, Newton iterations,
factorisations and GMRES iterations per variant, and the largest position difference against
the first variant (the reference) over all frames.

    python benchmarks/fem_mechanics_replay.py [--resolution low] [--duration 300] \
        [--variants reference,loose] [--threads 1] [--json out.json]

Variants are named sets of :class:`mech2ep.fem.mechanics.MechanicsOptions` fields (``VARIANTS``
below); ``reference`` is the shipped default.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path
from typing import Any

VARIANTS: dict[str, dict[str, Any]] = {
    "reference": {},  # the shipped default: "auto" solver (PARDISO where MKL is installed)
    "superlu": {"linear_solver": "superlu"},
    "pardiso": {"linear_solver": "pardiso"},
    "superlu-k40": {"linear_solver": "superlu", "krylov_iterations": 40},
    "pardiso-k10": {"linear_solver": "pardiso", "krylov_iterations": 10},
    "tol1e-6": {"tol": 1e-6},
}


def main() -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from fem_heart import case_arguments, case_config, pin_threads

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    case_arguments(parser, duration=300.0)
    parser.add_argument("--variants", default=",".join(VARIANTS))
    args = parser.parse_args()
    pin_threads(args.threads)
    names = [v for v in args.variants.split(",") if v]
    unknown = [v for v in names if v not in VARIANTS]
    if unknown:
        sys.exit(f"--variants: unknown {', '.join(unknown)}; choose from {', '.join(VARIANTS)}")

    import dataclasses

    import numpy as np

    from mech2ep.fem.fibres import ldrb_fibres
    from mech2ep.fem.mechanics import QuasiStaticSolid
    from mech2ep.fem.mesh import biventricular_mesh, regions
    from mech2ep.fem.simulator import FEMBody

    fem, config = case_config(args)
    mesh = biventricular_mesh(config.geometry.element_size, config.seed)
    fibres = ldrb_fibres(mesh, config.geometry.alpha_endo, config.geometry.alpha_epi)
    body = FEMBody(mesh, fibres, regions(mesh))
    run = fem.prepare(body, config)
    solid = run.solid
    assert solid is not None, "the configuration has no mechanics"
    base_options = solid.options

    tensions: list[Any] = []

    class _Recorder:
        """Stands in for the solid during the EP pass: keeps the tension, solves nothing."""

        def __init__(self) -> None:
            self.stats: dict[str, Any] = {}

        def solve(self, tension: Any, interval: float | None = None) -> Any:
            tensions.append(np.array(tension, copy=True))
            return mesh.nodes

    run.solid = _Recorder()  # type: ignore[assignment]
    clock = time.process_time()
    run.run(lambda i, t, v, x: None)
    ep_cpu = time.process_time() - clock
    print(
        f"FEM heart, {args.resolution}: {mesh.n_nodes} nodes, {mesh.n_tets} tetrahedra; "
        f"{len(tensions)} frames of tension recorded (EP {ep_cpu:.1f} CPU s); "
        f"peak tension {max(float(t.max()) for t in tensions):.3g} kPa"
    )
    rows: list[dict[str, Any]] = []
    reference: list[Any] | None = None
    print(
        f"{'variant':14s} {'CPU s':>8s} {'per frame':>9s} {'Newton':>7s} {'factor.':>8s} "
        f"{'GMRES':>6s} {'max |dx| mm':>12s}"
    )
    for name in names:
        options = dataclasses.replace(base_options, **VARIANTS[name])
        solid = QuasiStaticSolid(
            mesh.nodes, mesh.tets, fibres.fiber, fibres.sheet, mesh.base_nodes(), options
        )
        positions = []
        clock = time.process_time()
        for i, tension in enumerate(tensions):
            positions.append(solid.solve(tension, label=f"frame {i}", interval=args.dt_save))
        cpu = time.process_time() - clock
        if reference is None:
            reference = positions
        diff = max(float(np.abs(a - b).max()) for a, b in zip(positions, reference, strict=True))
        stats = solid.stats
        row = {
            "variant": name,
            "options": VARIANTS[name],
            "cpu_s": round(cpu, 2),
            "cpu_per_frame_s": round(cpu / len(tensions), 3),
            "newton_iterations": int(stats["total_newton_iterations"]),
            "factorizations": int(stats["factorizations"]),
            "gmres_iterations": int(stats["gmres_iterations"]),
            "linear_solves": int(stats["linear_solves"]),
            "assembly_s": round(float(stats["assembly_s"]), 2),
            "solve_s": round(float(stats["solve_s"]), 2),
            "max_position_difference_mm": diff,
        }
        rows.append(row)
        print(
            f"{name:14s} {cpu:8.1f} {cpu / len(tensions):9.2f} {row['newton_iterations']:7d} "
            f"{row['factorizations']:8d} {row['gmres_iterations']:6d} {diff:12.2e}",
            flush=True,
        )
    if args.json is not None:
        result = {
            "resolution": args.resolution,
            "nodes": mesh.n_nodes,
            "tetrahedra": mesh.n_tets,
            "frames": len(tensions),
            "threads": args.threads,
            "boundary": args.boundary,
            "variants": rows,
            "machine": {"python": sys.version.split()[0], "cpu": platform.processor() or "?"},
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()

"""Cost and conduction checks of the finite-element monodomain (mech2ep.fem.ep).

    python benchmarks/fem_ep.py step [--cells 20 --h 3 --duration 1300 --dt 0.1 --mass ...]
    python benchmarks/fem_ep.py verify [--full]

``step``: a structured box of ``cells``³ cubes (≈ 9k nodes at 20) with fibres rotating
−60° → +60° through z, a focal S1 at a corner, run for ``duration`` ms: wall time and the
per-step split (reaction, diffusion solve), the fraction of nodes activated. ``verify``: the
planar conduction table of :func:`mech2ep.fem.ep.verify_conduction`. Prints JSON.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from mech2ep.fem.box import cube_mesh
from mech2ep.fem.ep import Monodomain, Stimulus, verify_conduction


def step_cost(cells: int, h: float, duration: float, dt: float, mass: str, solver: str) -> dict:
    nodes, tets = cube_mesh((cells, cells, cells), h)
    height = nodes[:, 2] / nodes[:, 2].max()
    angle = np.deg2rad(-60.0 + 120.0 * height)
    fibre = np.stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)], axis=1)
    model = Monodomain(
        nodes,
        tets,
        fibre,
        0.3,
        3.0,
        dt,
        Stimulus(centre=(0.0, 0.0, 0.0)),
        mass=mass,  # type: ignore[arg-type]
        solver=solver,  # type: ignore[arg-type]
    )
    activated = np.zeros(len(nodes), dtype=bool)
    started = time.perf_counter()
    frame = 10.0
    while model.t < duration - 1e-9:
        model.advance_to(min(duration, model.t + frame))
        model.check_capture()
        activated |= model.u > 0.5
    wall = time.perf_counter() - started
    stats = model.stats
    return {
        "nodes": len(nodes),
        "elements": len(tets),
        "h_mm": h,
        "dt_ms": dt,
        "mass": mass,
        "solver": solver,
        "duration_ms": duration,
        "wall_s": wall,
        "activated": float(activated.mean()),
        "u_max_end": float(model.u.max()),
        **stats,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("what", choices=["step", "verify"])
    parser.add_argument("--cells", type=int, default=20)
    parser.add_argument("--h", type=float, default=3.0)
    parser.add_argument("--duration", type=float, default=1300.0)
    parser.add_argument("--dt", type=float, default=0.1)
    parser.add_argument("--mass", default="consistent")
    parser.add_argument("--solver", default="cg")
    parser.add_argument("--full", action="store_true")
    args = parser.parse_args()
    if args.what == "step":
        out = step_cost(args.cells, args.h, args.duration, args.dt, args.mass, args.solver)
    else:
        out = verify_conduction(quick=not args.full)
    print(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()

"""One FEM heart case end to end, its wall time split by part (issue 32, Performance).

The target: the "low" resolution (3 mm elements) for 1,300 ms with frames every 20 ms within
10 minutes on one core. Each part is timed separately: meshing (gmsh), fibres (three Laplace
solves), the EP set-up (assembly and factorisation), the EP steps (reaction, diffusion solves),
the active tension, the quasi-static Newton solves (assembly, linear solves) and recording.
Threads are pinned to one (OMP/OpenBLAS/MKL) unless ``--threads`` says otherwise; the process's
CPU time is reported beside the wall time, so a run on a loaded machine still measures the cost
on one core.

    python benchmarks/fem_heart.py [--resolution low] [--duration 1300] [--dt-save 20] \
        [--site LV] [--boundary horizontal] [--threads 1] [--json docs/results/fem_heart.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any


def case_arguments(parser: argparse.ArgumentParser, duration: float) -> None:
    """The FEM case's flags (also benchmarks/fem_mechanics_replay.py's)."""
    parser.add_argument("--resolution", default="low")
    parser.add_argument("--duration", type=float, default=duration)
    parser.add_argument("--dt-save", type=float, default=20.0)
    parser.add_argument("--site", default="LV")
    parser.add_argument("--boundary", default="horizontal")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--json", type=Path, default=None)


def case_config(args: argparse.Namespace) -> tuple[Any, Any]:
    """The FEM simulator and the configuration of the case the flags name."""
    from mech2ep.data.simulator import get_simulator

    fem = get_simulator("fem")
    config = fem.from_sources(
        None,
        {
            "geometry.resolution": args.resolution,
            "duration": args.duration,
            "dt_save": args.dt_save,
            "seed": args.seed,
            "electrophysiology.site": args.site,
            "mechanics.boundary": args.boundary,
        },
    )
    return fem, config


def pin_threads(threads: int) -> None:
    """Thread counts of OpenMP, OpenBLAS and MKL, before NumPy loads."""
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[name] = str(threads)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    case_arguments(parser, duration=1300.0)
    args = parser.parse_args()
    pin_threads(args.threads)

    fem, config = case_config(args)
    started, cpu_started = time.perf_counter(), time.process_time()
    from mech2ep.fem.fibres import ldrb_fibres
    from mech2ep.fem.mesh import biventricular_mesh, regions
    from mech2ep.fem.simulator import FEMBody

    clock = time.perf_counter()
    mesh = biventricular_mesh(config.geometry.element_size, config.seed)
    t_mesh = time.perf_counter() - clock
    clock = time.perf_counter()
    fibres = ldrb_fibres(mesh, config.geometry.alpha_endo, config.geometry.alpha_epi)
    t_fibres = time.perf_counter() - clock
    body = FEMBody(mesh, fibres, regions(mesh))
    clock = time.perf_counter()
    run = fem.prepare(body, config)
    t_setup = time.perf_counter() - clock
    frames: list[float] = []
    cpu_run = time.process_time()
    summary = run.run(lambda i, t, v, x: frames.append(t))
    cpu_run = time.process_time() - cpu_run
    total = time.perf_counter() - started
    cpu_total = time.process_time() - cpu_started
    timings = summary["fem_timings"]
    rows: list[tuple[str, float]] = [
        ("mesh (gmsh)", t_mesh),
        ("fibres (LDRB)", t_fibres),
        ("set-up (assembly, factorisation)", t_setup),
        ("EP steps", timings["electrophysiology_s"]),
        ("active tension", timings["tension_s"]),
        ("mechanics (Newton)", timings["mechanics_s"]),
        ("recording", timings["recording_s"]),
    ]
    print(
        f"FEM heart, {args.resolution} ({config.geometry.element_size:g} mm): "
        f"{mesh.n_nodes} nodes, {mesh.n_tets} tetrahedra, {len(frames)} frames of "
        f"{args.duration:g} ms, {args.threads} thread(s)"
    )
    print(f"{'part':36s} {'s':>8s} {'share':>7s}")
    for name, seconds in rows:
        print(f"{name:36s} {seconds:8.1f} {seconds / total:7.1%}")
    print(f"{'total':36s} {total:8.1f}")
    print(
        f"CPU time (one thread, robust to other load): run {cpu_run:.1f} s, all {cpu_total:.1f} s"
    )
    result: dict[str, Any] = {
        "resolution": args.resolution,
        "element_size_mm": config.geometry.element_size,
        "nodes": mesh.n_nodes,
        "tetrahedra": mesh.n_tets,
        "duration_ms": args.duration,
        "dt_save_ms": args.dt_save,
        "frames": len(frames),
        "threads": args.threads,
        "boundary": args.boundary,
        "parts_s": {name: round(seconds, 2) for name, seconds in rows},
        "total_s": round(total, 2),
        "cpu_run_s": round(cpu_run, 2),
        "cpu_total_s": round(cpu_total, 2),
        "ep": run.ep.stats,
        "mechanics": summary.get("fem_mechanics"),
        "machine": {"python": sys.version.split()[0], "cpu": platform.processor() or "?"},
    }
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()

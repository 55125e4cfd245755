"""``mech2ep fem simulate``: the independent finite-element model, one store.

The store is the one ``mech2ep simulate`` writes (mesh nodes as its points), so ``predict``,
``evaluate`` and ``export`` read it unchanged. Shared defaults (diffusivity, material, k_T, E)
come from :mod:`mech2ep.registry`; the FEM's own (resolution, site, base condition) from
:mod:`mech2ep.fem.config`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from mech2ep.registry import D_ISO, DEFAULT_MATERIAL, DURATION_MS, MATERIALS, choices

fem_app = typer.Typer(
    help="The finite-element electromechanics model (independent of the SPH one).",
    no_args_is_help=True,
)


def _opt(help_text: str, *names: str) -> Any:
    return typer.Option(None, *names, help=help_text, show_default=False)


@fem_app.command("simulate")
def fem_simulate(
    config: Path | None = _opt("YAML file of FEM settings (flags override it).", "--config"),
    site: str | None = _opt(
        "Stimulus site: LV, RV, septum, or x,y,z in mm (nearest node) [LV].", "--site"
    ),
    resolution: str | None = _opt(
        "Element size: low (3 mm), very-low (6 mm) or a size in mm \\[low].", "--resolution"
    ),
    mesh: Path | None = _opt(
        "Your tetrahedral mesh (.vtu, .vtk or gmsh .msh; face labels optional).", "--mesh"
    ),
    surface: Path | None = _opt(
        "Your closed surface (.stl, .vtp, .ply, .obj), meshed by gmsh at --resolution.",
        "--surface",
    ),
    seed: int | None = _opt("Seed of the generated shape [0].", "--seed", "-s"),
    duration: float | None = _opt(f"Simulated time, ms [{DURATION_MS['S1']:g}].", "--duration"),
    dt_save: float | None = _opt("Interval between saved frames, ms [20].", "--dt-save"),
    dt: float | None = _opt("Electrophysiology time step, ms [0.1].", "--dt"),
    d_iso: float | None = _opt(f"Cross-fibre diffusivity, mm^2/ms [{D_ISO['S1']:g}].", "--d-iso"),
    d_ratio: float | None = _opt("Fibre/cross-fibre diffusivity ratio [3].", "--d-ratio"),
    stimulus_radius: float | None = _opt("Stimulus ball radius, mm [5].", "--stimulus-radius"),
    material: str | None = _opt(
        f"Passive law: {choices(MATERIALS)} \\[{DEFAULT_MATERIAL}].", "--material"
    ),
    k_a: float | None = _opt("Passive stiffness scale [1].", "--k-a"),
    k_t: float | None = _opt("Active tension parameter k_T, kPa [100].", "--k-t"),
    young: float | None = _opt("Young's modulus E for the bulk modulus, kPa [10].", "--young"),
    boundary: str | None = _opt(
        "Base: horizontal (fixed vertically, free to slide and turn; the paper's FEM) or "
        "elastic (held by an elastic medium, as the SPH model) [horizontal].",
        "--boundary",
    ),
    drag: float | None = _opt(
        "Drag of the surroundings on the moving heart, kPa.ms/mm^2 (the SPH solid's: 0.3) "
        "[0: quasi-static].",
        "--drag",
    ),
    viscosity: float | None = _opt(
        "Viscous damping eta of eta*laplace(v), kPa.ms (the SPH solid's: 10) [0].",
        "--viscosity",
    ),
    linear_solver: str | None = _opt(
        "Factorisation of the mechanics' tangent: auto (PARDISO where Intel MKL is "
        "installed, else SuperLU), superlu or pardiso [auto].",
        "--linear-solver",
    ),
    no_mechanics: bool = typer.Option(
        False, "--no-mechanics", help="Electrophysiology only (voltage frames, no motion)."
    ),
    max_wall: float | None = _opt("Stop (no store written) after this many seconds.", "--max-wall"),
    out: Path = typer.Option(
        Path("fem.zarr"), "--out", "-o", help="Output simulation store (a .zarr directory)."
    ),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace an existing store once the new one is complete."
    ),
) -> None:
    """Simulate a focal Aliev-Panfilov wave and the heart's beat with finite elements."""
    from mech2ep.cli.checks import check_output, refuse_empty_config
    from mech2ep.cli.simulate import simulation_settings
    from mech2ep.errors import Mech2epError, WallLimitReached

    given = {
        "electrophysiology.site": ("--site", site),
        "geometry.resolution": ("--resolution", _number_or_name(resolution)),
        "geometry.mesh": ("--mesh", mesh),
        "geometry.surface": ("--surface", surface),
        "seed": ("--seed", seed),
        "duration": ("--duration", duration),
        "dt_save": ("--dt-save", dt_save),
        "electrophysiology.dt": ("--dt", dt),
        "electrophysiology.d_iso": ("--d-iso", d_iso),
        "electrophysiology.d_ratio": ("--d-ratio", d_ratio),
        "electrophysiology.stimulus_radius": ("--stimulus-radius", stimulus_radius),
        "mechanics.material": ("--material", material),
        "mechanics.k_a": ("--k-a", k_a),
        "mechanics.k_t": ("--k-t", k_t),
        "mechanics.young": ("--young", young),
        "mechanics.boundary": ("--boundary", boundary),
        "mechanics.linear_solver": ("--linear-solver", linear_solver),
        "mechanics.drag": ("--drag", drag),
        "mechanics.viscosity": ("--viscosity", viscosity),
        "max_wall": ("--max-wall", max_wall),
    }
    if no_mechanics:
        given["mechanics.enabled"] = ("--no-mechanics", False)
    refuse_empty_config(config)
    for flag, path in (("--mesh", mesh), ("--surface", surface)):
        if path is not None and not path.is_file():
            raise Mech2epError(f"{flag} {path}: no such file")
    from mech2ep.data.simulator import get_simulator

    simulator = get_simulator("fem")
    settings, flags = simulation_settings(config, given, simulator)
    if out.suffix != ".zarr":
        raise Mech2epError(f"--out {out}: a simulation store is a .zarr directory")
    check_output(out, what="--out", overwrite=overwrite, folder=True)

    from mech2ep.cli.progress import time_bar
    from mech2ep.data.simulation import simulate_to_store

    with time_bar("meshing and fibres") as bar:
        body = simulator.body(settings)  # a mesh gmsh cannot make: one line, nothing written
        run = simulator.describe(settings)
        bar.start(f"FEM AP S1{' + mechanics' if run.mechanics else ''}", run.duration)
        try:
            written = simulate_to_store(
                body, settings, out, overwrite=overwrite, progress=bar.update, simulator=simulator
            )
        except WallLimitReached as exc:
            name = flags.get("max_wall", "max_wall")
            raise Mech2epError(
                f"{name} {exc.limit:g} s reached at t = {exc.t:.0f} of {exc.duration:g} ms; "
                "stopped, no store written"
            ) from None
    what = "voltage and positions" if run.mechanics else "voltage"
    typer.echo(
        f"wrote {written}: {body.mesh.n_nodes} nodes, {body.mesh.n_tets} tetrahedra, AP S1 "
        f"from {settings.electrophysiology.site}, {run.duration:g} ms, {what} every "
        f"{run.dt_save:g} ms"
    )


def _number_or_name(value: str | None) -> str | float | None:
    """``--resolution``: a number in mm, else the name as typed (the configuration checks)."""
    if value is None:
        return None
    try:
        return float(value)
    except ValueError:
        return value

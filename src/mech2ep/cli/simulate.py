"""``mech2ep simulate``: a heart, its electrophysiology and mechanics, one store.

The flags' choices and defaults, and their help, come from :mod:`mech2ep.registry`, as the
YAML configuration's and the dataset spec's do. ``--simulator`` picks the simulator
(:mod:`mech2ep.data.simulator`, ``sph`` by default), which reads the YAML file (its own
configuration) and the flags (by their dotted keys).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from mech2ep.registry import (
    CALIBRATION_BY_SPACING,
    D_ISO,
    DEFAULT_DP,
    DEFAULT_MATERIAL,
    DEFAULT_MODEL,
    DEFAULT_PROTOCOL,
    DEFAULT_SIMULATOR,
    DURATION_MS,
    MATERIALS,
    MODELS,
    PROTOCOLS,
    SIMULATORS,
    choices,
)

if TYPE_CHECKING:
    from mech2ep.data.simulator import Simulator


def _opt(help_text: str, *names: str) -> Any:
    return typer.Option(None, *names, help=help_text, show_default=False)


def _per_protocol(values: Mapping[Any, float]) -> str:
    """``"2600 for S1, 3900 for S1S2"``."""
    return ", ".join(f"{value:g} for {protocol}" for protocol, value in values.items())


def _calibration_help() -> str:
    """The default speed calibration by protocol, model and spacing, in words."""
    (coarse, row), (_, fine) = CALIBRATION_BY_SPACING
    models = ", ".join(f"{m} {f:g}" for m, f in row["S1S2"].items())
    extra = ", ".join(f"{m} {f:g}" for m, f in fine["S1S2"].items() if m not in row["S1S2"])
    return (
        f"S1S2 by model, as fractions of the continuum speed: {models} (and {extra} below dp "
        f"{coarse:g} mm); the others and S1 raw"
    )


def simulate(
    config: Path | None = _opt("YAML file with any parameter (flags override it).", "--config"),
    no_mechanics: bool = typer.Option(
        False, "--no-mechanics", help="Electrophysiology only (voltage frames, no motion)."
    ),
    heart: Path | None = _opt(
        "A heart .vtu from `mech2ep geometry` (default: generate one).", "--heart"
    ),
    template: int | None = _opt(
        "Template number when generating the heart [1].", "--template", "-t"
    ),
    seed: int | None = _opt(
        "Seed of the heart and of every random choice of the run [0].", "--seed", "-s"
    ),
    dp: float | None = _opt(f"Particle spacing, mm [{DEFAULT_DP:g}].", "--dp"),
    model: str | None = _opt(f"Ionic model: {choices(MODELS)} [{DEFAULT_MODEL}].", "--model"),
    protocol: str | None = _opt(
        f"{choices(PROTOCOLS)}: focal pacing or reentry [{DEFAULT_PROTOCOL}].", "--protocol"
    ),
    duration: float | None = _opt(
        f"Simulated time, ms [{_per_protocol(DURATION_MS)}].", "--duration"
    ),
    dt_save: float | None = _opt(
        "Interval between saved frames, ms (paper: 13-32) [20].", "--dt-save"
    ),
    scar_fraction: float | None = _opt(
        "Scar volume fraction, 0-1 (paper: 0-0.2) [0].", "--scar-fraction"
    ),
    heterogeneity: float | None = _opt(
        "Heterogeneity strength xi_h (paper: 0-0.3) [0].", "--heterogeneity"
    ),
    d_iso: float | None = _opt(
        f"Cross-fibre diffusivity, mm^2/ms [{_per_protocol(D_ISO)}].", "--d-iso"
    ),
    d_ratio: float | None = _opt(
        "Fibre/cross-fibre diffusivity ratio (paper: 2-4) [3].", "--d-ratio"
    ),
    calibrate_cv: bool | None = typer.Option(
        None,
        "--calibrate-cv/--no-calibrate-cv",
        help="Scale the diffusivities so that waves at this --dp run at (a fraction of) the "
        "model's continuum speed along and across the fibres (computed once per model, dp and "
        f"D, then cached) [{_calibration_help()}].",
        show_default=False,
    ),
    cv_fraction: float | None = _opt(
        "With --calibrate-cv: target speed as a fraction of the continuum's \\[the model's "
        "fraction above where calibrated by default, else 1].",
        "--cv-fraction",
    ),
    material: str | None = _opt(
        f"Passive law: {choices(MATERIALS)} \\[{DEFAULT_MATERIAL}].", "--material"
    ),
    k_a: float | None = _opt("Passive stiffness scale (paper: 0.8-1.2) [1].", "--k-a"),
    k_t: float | None = _opt("Active tension parameter k_T (paper: 80-120) [100].", "--k-t"),
    young: float | None = _opt(
        "Young's modulus E for the bulk modulus, kPa (5-15) [10].", "--young"
    ),
    mass_scaling: float | None = _opt("Mass scaling factor (1 = physical).", "--mass-scaling"),
    device: str | None = _opt(
        "auto (CUDA if present, else SciPy EP + Warp-CPU mechanics), numpy (float64 "
        "reference), cpu (Warp), cuda \\[auto].",
        "--device",
    ),
    max_wall: float | None = _opt("Stop (no store written) after this many seconds.", "--max-wall"),
    simulator: str = typer.Option(
        DEFAULT_SIMULATOR,
        "--simulator",
        help=f"The simulator: {choices(SIMULATORS)} (sph: these flags; fem: finite elements, "
        "whose own flags `mech2ep fem simulate` takes).",
    ),
    out: Path = typer.Option(
        Path("sim.zarr"), "--out", "-o", help="Output simulation store (a .zarr directory)."
    ),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace an existing store once the new one is complete."
    ),
) -> None:
    """Simulate a beating heart (electrophysiology + mechanics) and write frames to a store."""
    from mech2ep.cli.checks import check_output, refuse_empty_config
    from mech2ep.errors import Mech2epError, WallLimitReached

    given = {  # configuration key: (flag, value or None where not typed)
        "geometry.heart": ("--heart", heart),
        "geometry.template": ("--template", template),
        "seed": ("--seed", seed),
        "geometry.dp": ("--dp", dp),
        "electrophysiology.model": ("--model", model),
        "electrophysiology.protocol": ("--protocol", protocol),
        "duration": ("--duration", duration),
        "dt_save": ("--dt-save", dt_save),
        "electrophysiology.p_scar": ("--scar-fraction", scar_fraction),
        "electrophysiology.xi_h": ("--heterogeneity", heterogeneity),
        "electrophysiology.d_iso": ("--d-iso", d_iso),
        "electrophysiology.d_ratio": ("--d-ratio", d_ratio),
        "electrophysiology.calibrate_cv": ("--calibrate-cv", calibrate_cv),
        "electrophysiology.cv_fraction": ("--cv-fraction", cv_fraction),
        "mechanics.material": ("--material", material),
        "mechanics.k_a": ("--k-a", k_a),
        "mechanics.k_t": ("--k-t", k_t),
        "mechanics.young": ("--young", young),
        "mechanics.mass_scaling": ("--mass-scaling", mass_scaling),
        "device": ("--device", device),
        "max_wall": ("--max-wall", max_wall),
    }
    if no_mechanics:
        given["mechanics.enabled"] = ("--no-mechanics", False)
    refuse_empty_config(config)
    from mech2ep.data.simulator import get_simulator

    chosen = get_simulator(simulator, "--simulator")
    # an unavailable device, or a heart file that does not read, fails before any work
    settings, flags = simulation_settings(config, given, chosen)
    if out.suffix != ".zarr":
        raise Mech2epError(f"--out {out}: a simulation store is a .zarr directory")
    check_output(out, what="--out", overwrite=overwrite, folder=True)

    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from mech2ep.data.simulation import build_heart, simulate_to_store

    the_heart = build_heart(settings, chosen)  # a heart VTK cannot read: one line (load_heart)
    run = chosen.describe(settings)
    mechanics = run.mechanics
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed:.0f}/{task.total:.0f} ms"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, transient=True) as bar:
        label = f"{run.model} {run.protocol}{' + mechanics' if mechanics else ''}"
        task = bar.add_task(label, total=run.duration)
        try:
            written = simulate_to_store(
                the_heart,
                settings,
                out,
                overwrite=overwrite,
                progress=lambda t, total: bar.update(task, completed=t),
                simulator=chosen,
            )
        except WallLimitReached as exc:
            name = flags.get("max_wall", "max_wall")
            raise Mech2epError(
                f"{name} {exc.limit:g} s reached at t = {exc.t:.0f} of {exc.duration:g} ms; "
                "stopped, no store written"
            ) from None
    from mech2ep.data.schema import read_attrs
    from mech2ep.data.store import open_store

    what = "voltage and positions" if mechanics else "voltage"
    particles = read_attrs(open_store(written).attrs, str(written)).particles
    typer.echo(
        f"wrote {written}: {particles} particles, {run.model} {run.protocol}, "
        f"{run.duration:g} ms, {what} every {run.dt_save:g} ms"
    )


def simulation_settings(
    config: Path | None,
    given: Mapping[str, tuple[str, Any]],
    simulator: Simulator | None = None,
) -> tuple[Any, dict[str, str]]:
    """The run's configuration from a YAML file (or none) and the typed flags, and the flags
    by configuration key (for errors). ``given`` maps dotted keys to (flag, value), the value
    None where the flag was not typed: that key takes the file's value or the registry's
    default. ``simulator`` (None: the default) reads them; with a heart file, the spacing is
    the heart's, so the defaults that depend on it follow the heart."""
    from mech2ep.data.simulator import get_simulator

    typed = {key: pair for key, pair in given.items() if pair[1] is not None}
    overrides = {key: value for key, (_, value) in typed.items()}
    flags = {key: flag for key, (flag, _) in typed.items()}
    if overrides.get("electrophysiology.calibrate_cv") is False:
        flags["electrophysiology.calibrate_cv"] = "--no-calibrate-cv"
    return get_simulator(simulator).from_sources(config, overrides, flags), flags

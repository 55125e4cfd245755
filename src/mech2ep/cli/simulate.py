"""``mech2ep simulate``: a heart, its electrophysiology (mechanics: next stage), a store."""

from __future__ import annotations

from pathlib import Path

import typer

#: Paper defaults by protocol: durations (ms) and D_iso (mm²/ms; focal drawn from 0.2-0.4).
DEFAULT_DURATION = {"S1": 2600.0, "S1S2": 3900.0}
DEFAULT_D_ISO = {"S1": 0.3, "S1S2": 0.1}


def simulate(
    no_mechanics: bool = typer.Option(
        False, "--no-mechanics", help="Electrophysiology only (voltage frames, no motion)."
    ),
    heart: Path | None = typer.Option(
        None, "--heart", help="A heart .vtu from `mech2ep geometry` (default: generate one)."
    ),
    template: int = typer.Option(
        1, "--template", "-t", help="Template number when generating the heart."
    ),
    seed: int = typer.Option(
        0, "--seed", "-s", help="Seed of the heart and of every random choice of the run."
    ),
    dp: float = typer.Option(2.0, "--dp", help="Particle spacing, mm."),
    model: str = typer.Option("AP", "--model", help="Ionic model: AP, FK, MS or BOCF."),
    protocol: str = typer.Option("S1", "--protocol", help="S1 (focal pacing) or S1S2 (reentry)."),
    duration: float | None = typer.Option(
        None, "--duration", help="Simulated time, ms (default 2600 for S1, 3900 for S1S2)."
    ),
    dt_save: float = typer.Option(
        20.0, "--dt-save", help="Interval between saved frames, ms (paper: 13-32)."
    ),
    scar_fraction: float = typer.Option(
        0.0, "--scar-fraction", help="Scar volume fraction, 0-1 (paper: 0-0.2)."
    ),
    heterogeneity: float = typer.Option(
        0.0, "--heterogeneity", help="Heterogeneity strength xi_h (paper: 0-0.3)."
    ),
    d_iso: float | None = typer.Option(
        None, "--d-iso", help="Cross-fibre diffusivity, mm^2/ms (default 0.3 for S1, 0.1 for S1S2)."
    ),
    d_ratio: float = typer.Option(
        3.0, "--d-ratio", help="Fibre/cross-fibre diffusivity ratio (paper: 2-4)."
    ),
    device: str = typer.Option(
        "auto",
        "--device",
        help="auto (CUDA if present, else numpy), numpy (float64 SciPy path, fastest on CPU), "
        "cpu (Warp on the CPU), cuda.",
    ),
    out: Path = typer.Option(
        Path("sim.zarr"), "--out", "-o", help="Output simulation store (a .zarr directory)."
    ),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace an existing store once the new one is complete."
    ),
) -> None:
    """Simulate a beating heart's electrophysiology and write frames to a store."""
    from mech2ep.errors import Mech2epError

    if not no_mechanics:
        raise Mech2epError(
            "mechanics are not implemented yet: run with --no-mechanics (voltage frames only)"
        )
    if device not in ("numpy", "auto"):
        from mech2ep.sim._warp import resolve_device

        resolve_device(device)  # an unavailable device fails before any work
    if out.suffix != ".zarr":
        raise Mech2epError(f"--out {out}: a simulation store is a .zarr directory")
    if out.exists() and not overwrite:
        raise Mech2epError(f"{out} exists; choose another --out or pass --overwrite")

    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from mech2ep.data.simulation import simulate_ep_to_store
    from mech2ep.geometry import load_heart, make_heart
    from mech2ep.sim.ep import EPConfig

    kind = protocol.upper().replace("-", "")
    config = EPConfig(
        model=model,
        protocol=kind,
        d_iso=DEFAULT_D_ISO.get(kind, 0.3) if d_iso is None else d_iso,
        d_ratio=d_ratio,
        xi_h=heterogeneity,
        p_scar=scar_fraction,
        duration=DEFAULT_DURATION.get(kind, 2600.0) if duration is None else duration,
        dt_save=dt_save,
        seed=seed,
    )
    the_heart = load_heart(heart) if heart is not None else make_heart(template, seed, dp)
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed:.0f}/{task.total:.0f} ms"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task(f"{config.model} {config.protocol}", total=config.duration)
        written = simulate_ep_to_store(
            the_heart,
            config,
            out,
            overwrite=overwrite,
            progress=lambda t, total: bar.update(task, completed=t),
        )
    typer.echo(
        f"wrote {written}: {the_heart.n_particles} particles, {config.model} {config.protocol}, "
        f"{config.duration:g} ms, a frame every {config.dt_save:g} ms"
    )

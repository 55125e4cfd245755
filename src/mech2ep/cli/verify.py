"""``mech2ep verify ep``: the checks that let a user trust the solver, as a table and JSON."""

from __future__ import annotations

import json
from pathlib import Path

import typer

verify_app = typer.Typer(
    help="Verification suites that compare the solvers with references.", no_args_is_help=True
)


@verify_app.command("ep")
def verify_ep_command(
    json_path: Path | None = typer.Option(
        None, "--json", help="Also write the results as JSON here."
    ),
    quick: bool = typer.Option(
        False, "--quick", help="Spacings 1 and 0.5 mm only (about a minute)."
    ),
    model: list[str] = typer.Option(
        [], "--model", help="Only these models (repeatable; default all four)."
    ),
) -> None:
    """Single cell, planar conduction velocity vs 1-D cable and analytic speed, tissue stats."""
    from rich.console import Console
    from rich.table import Table

    from mech2ep.sim.ionic import get_model
    from mech2ep.sim.verification import verify_ep

    names = tuple(get_model(m).name for m in model) or ("AP", "FK", "MS", "BOCF")
    console = Console(stderr=True)
    with console.status("verifying") as status:
        result = verify_ep(quick=quick, models=names, progress=lambda msg: status.update(msg))
    table = Table(title="Electrophysiology verification (D_iso 0.1 mm²/ms, fibre ratio 3)")
    for col in (
        "model",
        "peak",
        "APD90 ms",
        "dp mm",
        "CV along",
        "CV across",
        "along → dp 0",
        "cable along",
        "analytic along",
        "Δ vs cable %",
    ):
        table.add_column(col, justify="right")
    for name, entry in result["models"].items():
        ref = entry["reference_cv"]
        ext = entry["cv_extrapolated"]
        for k, row in enumerate(entry["cv"]):
            first = k == 0
            table.add_row(
                name if first else "",
                f"{entry['peak']:.3f}" if first else "",
                f"{entry['apd90_ms']:.1f}" if first else "",
                f"{row['dp_mm']:g}",
                f"{row['along_mm_per_ms']:.4f}",
                f"{row['across_mm_per_ms']:.4f}",
                f"{ext['along_mm_per_ms']:.4f}" if first else "",
                f"{ref['cable_along_mm_per_ms']:.4f}" if first else "",
                f"{ref.get('analytic_along_mm_per_ms', float('nan')):.4f}" if first else "",
                f"{entry['agreement_percent']['along_vs_cable']:+.1f}" if first else "",
            )
    Console(width=150).print(table)
    tissue = result["tissue"]
    typer.echo(
        f"scar fraction {tissue['p_scar']:.4f} (target {tissue['p_scar_target']}, one particle "
        f"{tissue['one_particle']:.1e}); diffusion scale mean {tissue['diffusion_scale_mean']:.3f}"
        f" in [{tissue['diffusion_scale_min']:.3f}, {tissue['diffusion_scale_max']:.3f}]"
        f" (xi_h {tissue['xi_h']})"
    )
    for name, run in result["reentry"].items():
        typer.echo(
            f"reentry {name}: S1-S2 in a {run['slab_mm']:g} mm slab, S2 at {run['s2_ms']} ms, "
            f"alive at {run['duration_ms']:g} ms: {'yes' if run['alive_at_end'] else 'NO'}, "
            f"re-entrant: {'yes' if run['reentrant'] else 'NO'}, cycle length "
            f"{run['cycle_length_ms'] or float('nan'):.0f} ms, restarts {run['restarts']}"
        )
    if json_path is not None:
        from mech2ep._atomic import atomic_path

        with atomic_path(json_path) as temp:
            temp.write_text(json.dumps(result, indent=1))
        typer.echo(f"wrote {json_path}")

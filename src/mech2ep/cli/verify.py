"""``mech2ep verify ep`` and ``verify mechanics``: the checks that let a user trust the
solvers, as a table and JSON."""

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


@verify_app.command("mechanics")
def verify_mechanics_command(
    json_path: Path | None = typer.Option(
        None, "--json", help="Also write the results as JSON here."
    ),
    quick: bool = typer.Option(
        False,
        "--quick",
        help="Cantilever at dp 2 and 1.33 mm, heart at dp 3 mm for 400 ms (under a minute).",
    ),
) -> None:
    """Patch test, closed forms, cantilever vs beam theory, active bar, a heart's beat.

    Exit status 1 if a check fails.
    """
    from rich.console import Console
    from rich.table import Table

    from mech2ep.sim.verification_mech import verify_mechanics

    console = Console(stderr=True)
    with console.status("verifying") as status:
        result = verify_mechanics(quick=quick, progress=lambda msg: status.update(msg))
    out = Console(width=150)
    ok = result["checks"]

    def mark(name: str) -> str:
        return "pass" if ok[name] else "FAIL"

    tol = result["tolerances"]
    table = Table(title="Mechanics verification (mm, ms, kPa)")
    for col in ("case", "quantity", "SPH", "reference", "error", "tolerance", "result"):
        table.add_column(col, justify="right" if col in ("SPH", "reference", "error") else "left")
    patch = result["patch_test"]
    table.add_row(
        "patch test",
        f"max ‖F − A‖/‖A‖ ({patch['particles']} particles)",
        f"{patch['F_rel_error']:.1e}",
        "0",
        "",
        f"< {tol['patch_F_rel_error']:g}",
        mark("patch_test"),
    )
    table.add_row(
        "",
        f"interior |f| / max |f| ({patch['interior_particles']} particles)",
        f"{patch['net_force_rel']:.1e}",
        "0",
        "",
        f"< {tol['patch_net_force_rel']:g}",
        "",
    )
    uni = result["uniaxial_fiber"]
    worst = max(uni, key=lambda r: abs(r["rel_error"]))
    table.add_row(
        "uniaxial fibre",
        f"P11, {len(uni)} cases; worst {worst['material']} k_a {worst['k_a']:g} "
        f"λ {worst['stretch']:g}",
        f"{worst['P11_kPa']:.4f}",
        f"{worst['P11_analytic_kPa']:.4f}",
        f"{worst['rel_error']:+.1e}",
        f"< {tol['uniaxial_rel']:g}",
        mark("uniaxial_fiber"),
    )
    shear = result["shear"]
    worst = max(shear, key=lambda r: abs(r["rel_error"]))
    table.add_row(
        "simple shear",
        f"P12, {len(shear)} cases; worst {worst['material']} γ {worst['gamma']:g}",
        f"{worst['P12_kPa']:.5f}",
        f"{worst['analytic_kPa']:.5f}",
        f"{worst['rel_error']:+.1e}",
        f"< {tol['shear_rel']:g}",
        mark("shear"),
    )
    for k, row in enumerate(result["cantilever"]):
        table.add_row(
            "cantilever" if k == 0 else "",
            f"tip deflection, dp {row['dp_mm']:.3g} ({row['particles']} particles)",
            f"{row['deflection_mm']:.4f}",
            f"{row['analytic_mm']:.4f}",
            f"{row['rel_error']:+.1%}",
            "falls with dp" if k == 0 else "",
            mark("cantilever") if k == 0 else "",
        )
    ext = result["cantilever_extrapolated"]
    table.add_row(
        "",
        "tip deflection, extrapolated dp → 0 (order 2)",
        f"{ext['deflection_mm']:.4f}",
        f"{ext['analytic_mm']:.4f}",
        f"{ext['rel_error']:+.1%}",
        f"< {tol['cantilever_extrapolated_rel']:.0%}",
        "",
    )
    bar = result["active_bar"]
    table.add_row(
        "active bar",
        f"fibre stretch at T_a {bar['tension_kPa']:g} kPa "
        f"(1-D incompressible: {bar['stretch_1d_incompressible']:.4f})",
        f"{bar['stretch']:.4f}",
        f"{bar['stretch_analytic']:.4f}",
        f"{bar['rel_error']:+.1%}",
        f"< {tol['active_bar_rel']:.0%} of 1 − λ",
        mark("active_bar"),
    )
    out.print(table)
    heart = result["heart"]
    beat = Table(
        title=f"Heart beat (template 1, seed {heart['seed']}, dp {heart['dp_mm']:g} mm, "
        f"{heart['particles']} particles, AP focal, {heart['duration_ms']:g} ms): {mark('heart')}"
    )
    for col in ("quantity", "value", "plausible range"):
        beat.add_column(col)
    beat.add_row("activated by the end", f"{heart['activated_fraction']:.0%}", "")
    beat.add_row(
        "peak displacement",
        f"{heart['peak_displacement_mm']:.2f} mm at {heart['peak_displacement_time_ms']:g} ms",
        "{} – {} mm".format(*tol["heart_peak_displacement_mm"]),
    )
    beat.add_row(
        "peak |λ_f − 1| (99th percentile)",
        f"{heart['peak_fiber_strain']:.3f} ({heart['fiber_strain_p99']:.3f})",
        "{} – {}".format(*tol["heart_peak_fiber_strain"]),
    )
    beat.add_row(
        "LV free-wall thickening",
        f"{heart['wall_thickening']:+.1%} of {heart['reference_wall_thickness_mm']:.1f} mm",
        "",
    )
    beat.add_row(
        "activation → 50 % shortening (median)",
        f"{heart['activation_contraction_delay_ms']:.1f} ms ({heart['delay_particles']} particles)",
        "{} – {} ms".format(*tol["heart_delay_ms"]),
    )
    out.print(beat)
    timings = ", ".join(f"{k.replace('_', ' ')} {v:.1f} s" for k, v in result["wall_s"].items())
    typer.echo(f"wall time: {timings}")
    typer.echo("all checks passed" if result["passed"] else "SOME CHECKS FAILED")
    if json_path is not None:
        from mech2ep._atomic import atomic_path

        with atomic_path(json_path) as temp:
            temp.write_text(json.dumps(result, indent=1))
        typer.echo(f"wrote {json_path}")
    if not result["passed"]:
        raise typer.Exit(1)

"""``mech2ep verify ep``, ``verify mechanics`` and ``verify fem``: the checks that let a user
trust the solvers, as tables and JSON. The reports come typed from :mod:`mech2ep.verify`; one
printer shows any of them."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from mech2ep.registry import MODELS

if TYPE_CHECKING:
    from mech2ep.verify.results import Cell, Check, Report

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
    """Single cell, planar conduction velocity vs 1-D cable and analytic speed, tissue stats.

    Exit status 1 if a check fails (a speed not converged is reported, not failed).
    """
    from rich.console import Console

    from mech2ep.cli.checks import check_output
    from mech2ep.sim.ionic import get_model
    from mech2ep.verify import verify_ep

    if json_path is not None:  # a bad place fails now, not after the verification
        check_output(json_path, what="--json", overwrite=None)
    names = tuple(get_model(m).name for m in model) or MODELS
    with Console(stderr=True).status("verifying") as status:
        report = verify_ep(quick=quick, models=names, progress=lambda msg: status.update(msg))
    _finish(report, json_path)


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

    from mech2ep.cli.checks import check_output
    from mech2ep.verify import verify_mechanics

    if json_path is not None:  # a bad place fails now, not after the verification
        check_output(json_path, what="--json", overwrite=None)
    with Console(stderr=True).status("verifying") as status:
        report = verify_mechanics(quick=quick, progress=lambda msg: status.update(msg))
    _finish(report, json_path)


@verify_app.command("fem")
def verify_fem_command(
    json_path: Path | None = typer.Option(
        None, "--json", help="Also write the results as JSON here."
    ),
    quick: bool = typer.Option(
        False, "--quick", help="Three element sizes, the SPH/FEM slab at dp 1 mm (about a minute)."
    ),
) -> None:
    """FEM conduction velocity vs its 1-D cable, Holzapfel-Ogden closed forms, SPH vs FEM.

    Exit status 1 if a check fails (a speed not converged is reported, not failed).
    """
    from rich.console import Console

    from mech2ep.cli.checks import check_output
    from mech2ep.verify.fem import verify_fem

    if json_path is not None:  # a bad place fails now, not after the verification
        check_output(json_path, what="--json", overwrite=None)
    with Console(stderr=True).status("verifying") as status:
        report = verify_fem(quick=quick, progress=lambda msg: status.update(msg))
    _finish(report, json_path)


def _finish(report: Report, json_path: Path | None) -> None:
    """Print ``report``, write its JSON, and exit with status 1 if it judged a check failed."""
    print_report(report)
    if json_path is not None:
        from mech2ep._atomic import atomic_path

        with atomic_path(json_path) as temp:
            temp.write_text(report.to_json())
        typer.echo(f"wrote {json_path}")
    if report.passed is False:
        raise typer.Exit(1)


def print_report(report: Report) -> None:
    """One table of every section's checks, then each section's tables and notes, then the
    verdict (where the report judges)."""
    from rich.console import Console
    from rich.table import Table

    out = Console(width=150)
    checks = Table(title=report.title)
    for col in ("case", "quantity", "value", "reference", "error", "tolerance", "result"):
        checks.add_column(
            col, justify="right" if col in ("value", "reference", "error") else "left"
        )
    sections = report.sections()
    for section in sections:
        for k, check in enumerate(section.checks):
            checks.add_row(
                section.title if k == 0 else "",
                check.name,
                _cell(check.value, check.unit),
                _cell(check.reference, check.unit),
                "" if check.error is None else f"{check.error:+.2e}",
                _tolerance(check),
                {True: "pass", False: "FAIL", None: ""}[check.passed],
            )
    if checks.row_count:
        out.print(checks)
    for section in sections:
        for table in section.tables:
            shown = Table(title=table.title)
            for col in table.columns:
                shown.add_column(col)
            for row in table.rows:
                shown.add_row(*(_cell(c) for c in row))
            out.print(shown)
        for note in section.notes:
            typer.echo(note)
    if report.passed is not None:
        typer.echo("all checks passed" if report.passed else "SOME CHECKS FAILED")


def _cell(value: Cell, unit: str = "") -> str:
    """A value for people: numbers to 5 significant digits (exponent outside [1e-3, 1e5)),
    followed by ``unit``."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, str):
        text = value
    elif isinstance(value, int):
        text = str(value)
    elif value == 0 or not math.isfinite(value) or 1e-3 <= abs(value) < 1e5:
        text = f"{value:.5g}"
    else:
        text = f"{value:.2e}"
    return f"{text} {unit}" if unit else text


def _tolerance(check: Check) -> str:
    """What the check asks: ``< tol`` (of |error|, or of the value; 3 significant digits), a
    range, or words."""
    tol = check.tolerance
    if isinstance(tol, tuple):
        return f"{tol[0]:.4g} – {tol[1]:.4g}"
    if tol is not None:
        return f"< {tol:.3g}"
    return check.requirement

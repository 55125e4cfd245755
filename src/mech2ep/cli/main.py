"""Entry point of the ``mech2ep`` command and its error handling."""

from __future__ import annotations

import sys

import typer

from mech2ep import __version__
from mech2ep.cli.dataset import dataset_app
from mech2ep.cli.evaluate import evaluate
from mech2ep.cli.export import export
from mech2ep.cli.fem import fem_app
from mech2ep.cli.geometry import geometry
from mech2ep.cli.model import model_app
from mech2ep.cli.predict import predict
from mech2ep.cli.simulate import simulate
from mech2ep.cli.train import train
from mech2ep.cli.verify import verify_app
from mech2ep.errors import Mech2epError, missing_extra

app = typer.Typer(
    name="mech2ep",
    help="Predict 3-D electrical waves in the heart from its motion (geometry → simulation → "
    "dataset → network → analysis). Units: mm, ms, kPa, degrees.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.command(no_args_is_help=False)(geometry)
app.command(no_args_is_help=False)(simulate)
app.add_typer(verify_app, name="verify")
app.add_typer(fem_app, name="fem")
app.command(no_args_is_help=True)(export)
app.add_typer(dataset_app, name="dataset")
app.add_typer(model_app, name="model")
app.command(no_args_is_help=True)(train)
app.command(no_args_is_help=True)(predict)
app.command(no_args_is_help=True)(evaluate)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"mech2ep {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """mech2ep: electrical waves from cardiac motion."""


def _command_path(args: list[str]) -> str:
    """The command that ``args`` name, e.g. "mech2ep train" or "mech2ep model summary"."""
    command = typer.main.get_command(app)
    path = ["mech2ep"]
    for word in args:
        sub = getattr(command, "commands", {}).get(word)  # a group's subcommands
        if sub is None:
            break
        path.append(word)
        command = sub
    return " ".join(path)


def run() -> None:
    """Console-script entry: user errors become one line on stderr and exit status 1, and so
    does a command that needs an extra that is not installed (``mech2ep[nn]``)."""
    try:
        app(standalone_mode=True)
    except Mech2epError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(1)
    except ImportError as exc:
        line = missing_extra(exc, _command_path(sys.argv[1:]))
        if line is None:
            raise
        typer.echo(f"error: {line}", err=True)
        sys.exit(1)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)

"""The ``mech2ep`` command: parses arguments and calls the packages; holds no logic."""

from mech2ep.cli.main import app, run

__all__ = ["app", "run"]

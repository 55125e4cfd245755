"""``python -m mech2ep`` runs the command line."""

from mech2ep.cli.main import run

run()

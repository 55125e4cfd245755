"""``python -m mech2ep`` runs the command line."""

from mech2ep.cli.main import run

if __name__ == "__main__":  # not on import (pytest's doctest collection imports every module)
    run()

"""Run the real console path in a subprocess, as a user would."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def mech2ep(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``python -m mech2ep ARGS`` with captured text output."""
    return subprocess.run(
        [sys.executable, "-m", "mech2ep", *args], capture_output=True, text=True, cwd=cwd
    )

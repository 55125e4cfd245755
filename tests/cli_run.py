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


def mech2ep_all(
    commands: list[list[str]], *, parallel: int = 4, timeout: float = 300.0
) -> list[subprocess.CompletedProcess[str]]:
    """Run several ``python -m mech2ep`` commands at once (each start imports torch: ~4 s);
    results in the order given."""
    results: list[subprocess.CompletedProcess[str]] = []
    for i in range(0, len(commands), parallel):
        running = [
            (
                args,
                subprocess.Popen(
                    [sys.executable, "-m", "mech2ep", *args],
                    stdout=subprocess.PIPE,
                    stderr=subprocess.PIPE,
                    text=True,
                ),
            )
            for args in commands[i : i + parallel]
        ]
        for args, process in running:
            stdout, stderr = process.communicate(timeout=timeout)
            results.append(subprocess.CompletedProcess(args, process.returncode, stdout, stderr))
    return results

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


def mech2ep_in_process(*args: str) -> subprocess.CompletedProcess[str]:
    """``mech2ep ARGS`` through the console entry point (:func:`mech2ep.cli.main.run`) in this
    process: the same error handling as a subprocess without its ~4 s interpreter and PyTorch
    start-up. An exception that escapes the entry point (a traceback in a real run) comes back
    as exit status 1 with the traceback on stderr."""
    import contextlib
    import io
    import traceback

    from mech2ep.cli.main import run

    out, err = io.StringIO(), io.StringIO()
    saved = sys.argv
    sys.argv = ["mech2ep", *args]
    code: int = 0
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                run()
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
            except BaseException:
                traceback.print_exc()
                code = 1
    finally:
        sys.argv = saved
    return subprocess.CompletedProcess(["mech2ep", *args], code, out.getvalue(), err.getvalue())


def kill_once_writing(*args: str, out: Path, settle: float = 0.0) -> None:
    """Start ``python -m mech2ep ARGS --out OUT``, wait (≤ 120 s) until its temporary store
    ``.OUT.*`` beside OUT exists, i.e. the run is writing, ``settle`` s more, then SIGKILL it.
    Fails if the run never started writing."""
    import signal
    import time

    process = subprocess.Popen(
        [sys.executable, "-m", "mech2ep", *args, "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    pattern = f".{out.name}.*"
    try:
        deadline = time.time() + 120
        while not list(out.parent.glob(pattern)) and time.time() < deadline:
            time.sleep(0.1)
        assert list(out.parent.glob(pattern)), "the run never started writing"
        time.sleep(settle)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()

"""Progress bars of the command line: rich drawings of the library's progress callbacks.

The library reports progress only through callbacks (:mod:`mech2ep.progress`); these turn
them into transient bars, which vanish when the work is done and draw nothing where the
output is not a terminal.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import typer

from mech2ep.progress import Progress


@contextmanager
def count_bar(description: str, *, stderr: bool = True) -> Iterator[Progress]:
    """A transient bar of ``description``; yields the ``progress(done, total)`` that moves it.

    ``stderr`` False draws it on stdout.
    """
    from rich.console import Console
    from rich.progress import Progress as Bar

    with Bar(transient=True, console=Console(stderr=stderr)) as bar:
        task = bar.add_task(description, total=None)

        def report(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield report


class TrainingDisplay:
    """A bar of batches and samples/s during each epoch, and a printed line after it.

    Pass :meth:`progress` and :meth:`on_epoch` to :func:`mech2ep.nn.training.train`.
    """

    def __init__(self, epochs: int) -> None:
        self.epochs = epochs
        self._bar: Any = None
        self._task: Any = None
        self._started = 0.0

    @property
    def showing(self) -> bool:
        """Whether an epoch's bar is open now."""
        return self._bar is not None

    def progress(self, epoch: int, done: int, total: int, samples: int) -> None:
        """:data:`~mech2ep.nn.training.TrainProgress`: a new bar at ``done = 0``; it closes
        when every batch is done."""
        if done == 0:
            self._open(epoch, total)
            return
        if self._bar is None:
            return
        rate = samples / max(time.perf_counter() - self._started, 1e-9)
        self._bar.update(self._task, completed=done, rate=f"{rate:.1f}")
        if done >= total:
            self._close()

    def on_epoch(self, row: dict[str, Any], improved: bool) -> None:
        """:data:`~mech2ep.nn.training.EpochReport`: the epoch's line on stdout."""
        from mech2ep.nn.run_log import epoch_line

        self._close()
        typer.echo(epoch_line(row, self.epochs, improved))

    def _open(self, epoch: int, total: int) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            TextColumn,
            TimeRemainingColumn,
        )
        from rich.progress import Progress as Bar

        self._close()
        columns = (
            TextColumn(f"epoch {epoch}/{self.epochs}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]} samples/s"),
            TimeRemainingColumn(),
        )
        self._bar = Bar(*columns, transient=True)
        self._bar.start()
        self._task = self._bar.add_task("train", total=total, rate="-")
        self._started = time.perf_counter()

    def _close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

    def close(self) -> None:
        """Remove a bar left open (an interrupted epoch)."""
        self._close()


class TimeBar:
    """A transient bar of simulated time: a spinner while the run is set up (meshing), then
    ``completed/total ms`` once :meth:`start` names the run."""

    def __init__(self, bar: Any, task: Any) -> None:
        self._bar, self._task = bar, task

    def start(self, description: str, total: float) -> None:
        """The run begins: ``total`` ms to simulate."""
        self.update(0.0, total, description)

    def update(self, t: float, total: float, description: str | None = None) -> None:
        """:data:`mech2ep.data.simulation.Progress`: ``t`` of ``total`` ms simulated."""
        more = {} if description is None else {"description": description}
        self._bar.update(self._task, completed=t, total=total, ms=f"{t:.0f}/{total:.0f} ms", **more)


@contextmanager
def time_bar(description: str) -> Iterator[TimeBar]:
    """A transient bar on stderr, first showing ``description`` (the set-up)."""
    from rich.console import Console
    from rich.progress import BarColumn, TextColumn, TimeRemainingColumn
    from rich.progress import Progress as Bar

    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[ms]}"),
        TimeRemainingColumn(),
    )
    with Bar(*columns, transient=True, console=Console(stderr=True)) as bar:
        yield TimeBar(bar, bar.add_task(description, total=None, ms=""))

"""What a training run reports: metrics.csv, TensorBoard, a progress bar, a line per epoch."""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch

from mech2ep._atomic import atomic_path
from mech2ep.data.samples import Batch

__all__ = ["RunLog", "epoch_line", "progress_bar"]


class RunLog:
    """metrics.csv (rewritten atomically from the history) and TensorBoard scalars."""

    def __init__(self, run: Path, start_epoch: int) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.run = run
        self.board = SummaryWriter(str(run / "tensorboard"), purge_step=start_epoch + 1)

    def write(self, history: list[dict[str, Any]]) -> None:
        fields = list(history[0])
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=fields)
        writer.writeheader()
        writer.writerows(history)
        with atomic_path(self.run / "metrics.csv") as temp:
            temp.write_text(buffer.getvalue())
        row = history[-1]
        for key, value in row.items():
            if key != "epoch" and isinstance(value, float) and math.isfinite(value):
                self.board.add_scalar(key, value, row["epoch"])
        self.board.flush()

    def close(self) -> None:
        self.board.close()


def epoch_line(row: dict[str, Any], epochs: int, improved: bool) -> str:
    """One line per finished epoch (the progress bar disappears when the epoch ends)."""
    line = f"epoch {row['epoch']}/{epochs}: train loss {row['train_loss']:.4g}"
    if "val_mae" in row:
        line += f", validation MAE {row['val_mae']:.4f} (training mean: {row['val_mae_mean']:.4f})"
    line += f", {row['samples_per_s']:.1f} samples/s, {row['wall_s']:.0f} s"
    return line + (" *best*" if improved else "")


def progress_bar(
    loader: torch.utils.data.DataLoader[Batch],
    total: int,
    epoch: int,
    epochs: int,
    show: bool,
) -> Iterator[Batch]:
    """The loader's batches, with a bar of batches done and samples/s while ``show``."""
    if not show:
        yield from loader
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    columns = (
        TextColumn(f"epoch {epoch + 1}/{epochs}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[rate]} samples/s"),
        TimeRemainingColumn(),
    )
    started = time.perf_counter()
    done = 0
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task("train", total=total, rate="-")
        for batch in loader:
            yield batch
            done += len(batch)
            rate = done / max(time.perf_counter() - started, 1e-9)
            bar.update(task, advance=1, rate=f"{rate:.1f}")

"""What a training run records: metrics.csv and TensorBoard scalars; and the line per epoch
that the command line prints (through :func:`~mech2ep.nn.training.train`'s ``on_epoch``)."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from mech2ep._atomic import atomic_path

__all__ = ["RunLog", "epoch_line"]


class RunLog:
    """metrics.csv (rewritten atomically from the history) and TensorBoard scalars."""

    def __init__(self, run: Path, start_epoch: int) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.run = run
        self.board = SummaryWriter(str(run / "tensorboard"), purge_step=start_epoch + 1)

    def write(self, history: list[dict[str, Any]]) -> None:
        fields = list(dict.fromkeys(key for row in history for key in row))  # rows may grow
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
    """One line per finished epoch: its losses, validation MAE, samples/s and wall time, s."""
    line = f"epoch {row['epoch']}/{epochs}: train loss {row['train_loss']:.4g}"
    if "val_mae" in row:
        line += f", validation MAE {row['val_mae']:.4f} (training mean: {row['val_mae_mean']:.4f})"
    line += f", {row['samples_per_s']:.1f} samples/s, {row['wall_s']:.0f} s"
    return line + (" *best*" if improved else "")

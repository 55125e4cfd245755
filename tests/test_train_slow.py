"""End to end: the tiny ResUNet learns focal waves from the motion of unseen coarse hearts.

Slow (about 5–8 minutes on 2 cores): ``pytest -m slow tests/test_train_slow.py``.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from cli_run import mech2ep_all
from mech2ep.nn.training import TrainConfig, train

pytestmark = pytest.mark.slow

TRAIN_SEEDS, VAL_SEEDS = (1, 2, 3, 4, 6, 7), (5,)


def _simulate(folder: Path, seed: int) -> list[str]:
    store = folder / f"{seed:05d}.zarr"
    return [
        "simulate", "--template", "1", "--seed", str(seed), "--dp", "3", "--model", "AP",
        "--protocol", "S1", "--duration", "700", "--dt-save", "10", "--out", str(store),
    ]  # fmt: skip


def test_tiny_model_beats_the_training_mean_on_unseen_hearts(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # two simulations at once on two cores
    commands = [_simulate(tmp_path / "train", s) for s in TRAIN_SEEDS]
    commands += [_simulate(tmp_path / "val", s) for s in VAL_SEEDS]
    for done in mech2ep_all(commands, parallel=min(2, os.cpu_count() or 1), timeout=900):
        assert done.returncode == 0, done.stderr
    monkeypatch.delenv("OMP_NUM_THREADS")
    config = TrainConfig(
        data=[str(tmp_path / "train")],
        val=[str(tmp_path / "val")],
        out=str(tmp_path / "run"),
        size="tiny",
        epochs=8,
        batch_size=8,
        stride=2,
        augment=False,  # six hearts: augmentation slows learning more than it helps here
        seed=0,
    )
    history = train(config)
    best = min(h["val_mae"] for h in history)
    baseline = history[-1]["val_mae_mean"]  # predicting the training targets' mean
    assert best <= 0.6 * baseline, (best, baseline, [h["val_mae"] for h in history])

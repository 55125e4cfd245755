"""``mech2ep evaluate``: held-out scores beside the recorded training mean; bad input refused."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from cli_run import mech2ep
from mech2ep.analysis.evaluate import evaluate
from mech2ep.data.store import open_store
from mech2ep.nn.checkpoint import read_checkpoint
from mech2ep.nn.training import TrainConfig, train
from waves import write_wave_store


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """A tiny model trained one epoch on two wave stores; a third held out."""
    root = tmp_path_factory.mktemp("evaluate")
    train_dir, held = root / "train", root / "held" / "00000.zarr"
    for i in range(2):
        write_wave_store(train_dir / f"{i:05d}.zarr", seed=i, side=6, frames=8)
    write_wave_store(held, seed=7, side=6, frames=8)
    config = {"data": [str(train_dir)], "val_fraction": 0.0, "out": str(root / "run")}
    train(TrainConfig.model_validate({**config, "epochs": 1, "batch_size": 2, "seed": 1}))
    return root / "run" / "last.pt", train_dir, held


def test_checkpoint_records_the_split_and_the_training_mean(trained) -> None:
    model, _, _ = trained
    data = read_checkpoint(model)["data"]
    assert sorted(Path(s).name for s in data["train_stores"]) == ["00000.zarr", "00001.zarr"]
    assert data["val_stores"] == []
    voltages = [open_store(s).voltage().astype(np.float64) for s in data["train_stores"]]
    # the mean of the training targets (frames from the 6th on), within the baseline's sampling
    targets = np.concatenate([v[5:].ravel() for v in voltages])
    assert abs(data["target_mean"] - targets.mean()) < 0.05


def test_evaluate_scores_a_held_out_store(trained) -> None:
    model, _, held = trained
    rows = evaluate(model, [held], mean_value=0.4)
    (row,) = rows
    truth = open_store(held).voltage().astype(np.float64)
    assert row["frames"] == 3  # 8 frames, a window of 6
    assert row["mae_mean"] == pytest.approx(np.abs(0.4 - truth[5:]).mean(), rel=1e-6)
    assert 0.0 <= row["mae"] <= 1.0


def test_evaluate_cli_writes_the_report(trained, tmp_path: Path) -> None:
    model, _, held = trained
    result = mech2ep(
        "evaluate", "--data", str(held.parent), "--model", str(model), "--out", "r", cwd=tmp_path
    )
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert len(report["simulations"]) == 1 and report["by"]["all"][0]["n"] == 1
    assert (tmp_path / "r" / "metrics.csv").read_text().startswith("store,")
    page = (tmp_path / "r" / "index.html").read_text()
    sources = re.findall(r"src='([^']+)'", page)
    # three aggregate figures and the held-out store's truth | prediction | difference
    assert len(sources) == 4 and all((tmp_path / "r" / s).stat().st_size > 1000 for s in sources)
    assert "sim001_voltage.png" in sources
    assert "http" not in page and "<script src" not in page  # offline, one file + data
    assert "mech2epViewer" in page and "value='sim001'" in page
    assert (
        (tmp_path / "r" / "viewer" / "sim001.js")
        .read_text()
        .startswith('mech2epViewer.register("sim001", {')
    )
    row = report["simulations"][0]
    for value in (row["mae"], row["mae_mean"], 1 - row["mae"]):  # MAE, baseline, accuracy
        assert f"{value:.3f}" in page


def test_evaluating_training_data_is_refused(trained, tmp_path: Path) -> None:
    model, train_dir, _ = trained
    result = mech2ep(
        "evaluate", "--data", str(train_dir), "--model", str(model), "--out", "r", cwd=tmp_path
    )
    assert result.returncode == 1 and "trained on it" in result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "r").exists()


def test_model_ship_keeps_weights_and_split_drops_the_optimizer(trained, tmp_path: Path) -> None:
    from mech2ep.nn.checkpoint import load

    model, _, held = trained
    result = mech2ep("model", "ship", str(model), "--out", str(tmp_path / "m.pt"))
    assert result.returncode == 0, result.stderr
    shipped = read_checkpoint(tmp_path / "m.pt")
    full = read_checkpoint(model)
    assert shipped["optimizer"] is None and full["optimizer"] is not None
    assert shipped["data"] == full["data"] and shipped["history"] == full["history"]
    assert (tmp_path / "m.pt").stat().st_size < 0.6 * model.stat().st_size
    x = open_store(held).positions()
    a, b = load(model).predict(x), load(tmp_path / "m.pt").predict(x)
    np.testing.assert_array_equal(a, b)  # NaN (unpredicted frames) equal to NaN


def test_an_unwritable_report_directory_fails_before_predicting(trained, tmp_path: Path) -> None:
    model, _, held = trained
    (tmp_path / "file").write_text("")
    result = mech2ep(
        "evaluate", "--data", str(held), "--model", str(model), "--out", "file/r", cwd=tmp_path
    )
    assert result.returncode == 1 and "--out file/r: cannot write" in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1

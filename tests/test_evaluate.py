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


def test_the_dense_backend_gives_the_same_scores(trained) -> None:
    """The dense backend computes the same function (tests/test_dense_backend.py): the same
    MAE to float rounding."""
    model, _, held = trained
    (sparse,) = evaluate(model, [held], mean_value=0.4, backend="sparse")
    (dense,) = evaluate(model, [held], mean_value=0.4)  # auto: dense on the CPU
    assert dense["mae"] == pytest.approx(sparse["mae"], abs=1e-6)
    assert dense["mae_mean"] == sparse["mae_mean"]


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
    # three aggregate figures and the held-out store's voltage and activation figures and video
    assert len(sources) == 6 and all((tmp_path / "r" / s).stat().st_size > 1000 for s in sources)
    assert sources[3:] == ["sim001_voltage.png", "sim001_activation.png", "sim001.mp4"]
    assert "<video controls loop preload='metadata' src='sim001.mp4'></video>" in page
    assert _video_frames(tmp_path / "r" / "sim001.mp4") == 3  # every predicted frame (≤ 60)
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
    assert (row["figure"], row["activation_figure"], row["video"]) == tuple(sources[3:])


def _video_frames(path: Path) -> int:
    import imageio.v2 as imageio

    with imageio.get_reader(path) as reader:
        return sum(1 for _ in reader)


def test_no_videos_keeps_the_figures(trained, tmp_path: Path) -> None:
    """--no-videos: both figures of the drawn simulation, no MP4 and no video in the page."""
    from cli_run import mech2ep_in_process

    model, _, held = trained
    result = mech2ep_in_process(
        "evaluate", "--data", str(held), "--model", str(model), "--out", str(tmp_path / "r"),
        "--no-videos", "--viewer", "0",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    written = sorted(p.name for p in (tmp_path / "r").iterdir() if p.name.startswith("sim"))
    assert written == ["sim001_activation.png", "sim001_voltage.png"]
    page = (tmp_path / "r" / "index.html").read_text()
    assert "sim001_activation.png" in page and "<video" not in page
    row = json.loads((tmp_path / "r" / "metrics.json").read_text())["simulations"][0]
    assert "video" not in row and row["activation_figure"] == "sim001_activation.png"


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


def test_workers_give_the_serial_rows_in_order(trained, tmp_path: Path) -> None:
    """Two worker processes: the same rows, in the input order, the same files numbered as
    the serial loop numbers them, and the progress per simulation."""
    model, train_dir, held = trained
    stores = [held, *sorted(train_dir.glob("*.zarr"))]
    serial = evaluate(model, stores, mean_value=0.4)
    seen: list[tuple[int, int]] = []
    parallel = evaluate(
        model,
        stores,
        mean_value=0.4,
        workers=2,
        progress=lambda done, total: seen.append((done, total)),
        viewer_folder=tmp_path,
        viewer_count=2,
        figure_folder=tmp_path,
        figure_count=1,
    )
    assert [r["store"] for r in parallel] == [str(s) for s in stores]
    for one, other in zip(serial, parallel, strict=True):
        assert other["mae"] == pytest.approx(one["mae"], abs=1e-6)
        assert other["mae_mean"] == pytest.approx(one["mae_mean"], abs=1e-6)
    assert seen == [(1, 3), (2, 3), (3, 3)]
    assert [r.get("viewer") for r in parallel] == ["sim001", "sim002", None]
    assert [r.get("figure") for r in parallel] == ["sim001_voltage.png", None, None]
    assert [r.get("activation_figure") for r in parallel] == ["sim001_activation.png", None, None]
    assert [r.get("video") for r in parallel] == ["sim001.mp4", None, None]
    assert sorted(p.name for p in (tmp_path / "viewer").iterdir()) == ["sim001.js", "sim002.js"]
    drawn = sorted(p.name for p in tmp_path.iterdir() if p.is_file())
    assert drawn == ["sim001.mp4", "sim001_activation.png", "sim001_voltage.png"]  # first only
    assert _video_frames(tmp_path / "sim001.mp4") == parallel[0]["frames"]


def test_a_bad_store_in_a_worker_is_the_serial_one_line_error(trained, tmp_path: Path) -> None:
    from mech2ep.errors import Mech2epError

    model, _, held = trained
    stores = [held, tmp_path / "nothing.zarr", held]
    with pytest.raises(Mech2epError) as serial:
        evaluate(model, stores, mean_value=0.4)
    with pytest.raises(Mech2epError) as parallel:
        evaluate(model, stores, mean_value=0.4, workers=2)
    assert str(parallel.value) == str(serial.value) and "nothing.zarr" in str(serial.value)
    assert parallel.value.__cause__ is None  # no worker traceback chained to it
    with pytest.raises(Mech2epError, match="workers = 0"):
        evaluate(model, stores, mean_value=0.4, workers=0)


@pytest.mark.parametrize(
    ("option", "value"), [("--workers", "0"), ("--workers", "-2"), ("--figures", "-1")]
)
def test_bad_counts_are_one_line_errors(trained, tmp_path: Path, option: str, value: str) -> None:
    from cli_run import mech2ep_in_process

    model, _, held = trained
    result = mech2ep_in_process(
        "evaluate", "--data", str(held), "--model", str(model), "--out", str(tmp_path / "r"),
        option, value,
    )  # fmt: skip
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 1, result.stderr
    assert lines[0].startswith(f"error: {option} {value}: must be ≥")
    assert not (tmp_path / "r").exists()

"""Training: seeded determinism, exact resume, run-directory contents, CLI errors."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from cli_run import mech2ep, mech2ep_in_process
from mech2ep.data.samples import SampleDataset
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError
from mech2ep.nn import training
from mech2ep.nn.checkpoint import load, read_checkpoint
from mech2ep.nn.training import TrainConfig, collect_stores, load_config, train


def _config(data: Path, out: Path, **extra: object) -> TrainConfig:
    settings = {"data": [str(data)], "out": str(out), "epochs": 3, "batch_size": 2, "seed": 3}
    settings.update(extra)
    return TrainConfig.model_validate(settings)


def _losses(history: list[dict[str, object]]) -> list[object]:
    return [(h["train_loss"], h.get("val_mae")) for h in history]


def test_same_seed_same_run_and_resume_continues_exactly(wave_data: Path, tmp_path: Path) -> None:
    whole = train(_config(wave_data, tmp_path / "a"))
    again = train(_config(wave_data, tmp_path / "b"))
    assert _losses(whole) == _losses(again)
    other = train(_config(wave_data, tmp_path / "c", seed=4, epochs=1))
    assert other[0]["train_loss"] != whole[0]["train_loss"]
    loaded = train(_config(wave_data, tmp_path / "w", epochs=1, workers=2))
    assert _losses(loaded) == _losses(whole[:1])  # loader processes change nothing

    split = _config(wave_data, tmp_path / "d")
    first = train(split, stop_after=1)
    assert len(first) == 1 and read_checkpoint(tmp_path / "d" / "last.pt")["epoch"] == 1
    resumed = train(split, resume=True)
    assert _losses(resumed) == _losses(whole)  # bit-identical, not just close
    a, d = load(tmp_path / "a" / "last.pt"), load(tmp_path / "d" / "last.pt")
    for (name, p), q in zip(a.state_dict().items(), d.state_dict().values(), strict=True):
        assert torch.equal(p, q), name


def test_default_augmentation_is_all_but_rotation_and_empty_means_all(tmp_path: Path) -> None:
    default = _config(tmp_path, tmp_path / "r").augmentation_object()
    assert default is not None and default.rotation is False
    assert default.scale == (0.9, 1.1) and default.crop == "half-space"
    assert default.subsample == "random" and default.noise_positions_mm > 0
    # configs saved before the default changed hold {}: they keep meaning every transform
    saved = _config(tmp_path, tmp_path / "r", augmentation={}).augmentation_object()
    assert saved is not None and saved.rotation is True
    assert _config(tmp_path, tmp_path / "r", augment=False).augmentation_object() is None


def test_run_directory_holds_checkpoints_metrics_and_config(
    wave_data: Path, tmp_path: Path
) -> None:
    run = tmp_path / "run"
    history = train(_config(wave_data, run, epochs=2))
    names = {p.name for p in run.iterdir()}
    assert {"last.pt", "best.pt", "metrics.csv", "config.yaml", "tensorboard"} <= names
    assert not [n for n in names if n.startswith(".")]  # no temporary files left
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    assert [int(r["epoch"]) for r in rows] == [1, 2]
    assert float(rows[-1]["val_mae"]) == pytest.approx(history[-1]["val_mae"])
    best = read_checkpoint(run / "best.pt")
    assert best["best"]["by"] == "val_mae"
    assert best["best"]["value"] == min(h["val_mae"] for h in history)
    last = read_checkpoint(run / "last.pt")
    assert last["optimizer"] and last["scheduler"] and last["rng"]
    assert last["train_config"]["seed"] == 3 and last["version"]
    assert any(p.name.startswith("events") for p in (run / "tensorboard").iterdir())
    assert load(run / "best.pt").config.feature_scale > 0


@pytest.mark.parametrize(
    ("choice", "n_train"),
    [
        ({}, 2),  # the default 0.1 of 3 rounds to none: the last store is held out
        ({"val_fraction": 0.7, "seed": 8}, 1),
    ],
)
def test_held_out_simulations_are_not_trained_on(
    wave_data: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    choice: dict[str, object],
    n_train: int,
) -> None:
    """What the run trained on and validated on: disjoint stores, together all of them; the
    epoch's samples are the training stores' windows (3 each) and no others."""
    made: list[list[str]] = []  # the stores of each SampleDataset the run makes, training first

    def recording(stores: list[str], *args: Any, **kwargs: Any) -> SampleDataset:
        made.append([Path(s).name for s in stores])
        return SampleDataset(stores, *args, **kwargs)

    monkeypatch.setattr(training, "SampleDataset", recording)
    history = train(_config(wave_data, tmp_path / "run", epochs=1, **choice))
    trained, validated = made
    assert len(trained) == n_train and len(validated) == 3 - n_train
    assert not set(trained) & set(validated)
    assert sorted(trained + validated) == [f"{i:05d}.zarr" for i in range(3)]
    assert history[0]["samples"] == 3 * n_train and "val_mae" in history[0]
    if not choice:
        assert validated == ["00002.zarr"]


def test_init_starts_from_a_checkpoints_weights(wave_data: Path, tmp_path: Path) -> None:
    """--init: the run starts at the checkpoint's weights and input scale (with a learning rate
    of 1e-12 its parameters stay within 1e-9 of them; without --init they start elsewhere);
    a checkpoint of another network, window or voxel size is a one-line error."""
    first = tmp_path / "first"
    train(_config(wave_data, first, epochs=1))
    start = read_checkpoint(first / "last.pt")
    tuned = tmp_path / "tuned"
    train(_config(wave_data, tuned, epochs=1, lr=1e-12, init=str(first / "last.pt")))
    fresh = tmp_path / "fresh"
    train(_config(wave_data, fresh, epochs=1, lr=1e-12, seed=9))
    kept, other = read_checkpoint(tuned / "last.pt"), read_checkpoint(fresh / "last.pt")
    assert kept["model_config"] == start["model_config"]  # the feature scale included
    names = [n for n, _ in load(first / "last.pt").named_parameters()]
    gaps = [float((kept["model"][n] - start["model"][n]).abs().max()) for n in names]
    assert max(gaps) < 1e-9
    assert max(float((other["model"][n] - start["model"][n]).abs().max()) for n in names) > 1e-2
    for change, named in [
        ({"size": "small"}, "network 8-16-32/64 x1 (15 in) (this run: 32-64-128/256"),
        ({"window": 5}, "window 6 (this run: 5)"),
        ({"voxel_size": 7.0}, "voxel size"),
        ({"rate": True}, "displacement rates False (this run: True)"),
    ]:
        config = _config(wave_data, tmp_path / "bad", init=str(first / "last.pt"), **change)
        with pytest.raises(Mech2epError, match=r"--init .*a different model") as caught:
            train(config)
        assert named in str(caught.value) and "\n" not in str(caught.value)
        assert not (tmp_path / "bad").exists()


def test_a_rate_run_records_rates_and_scales_them(wave_data: Path, tmp_path: Path) -> None:
    """rate=True: the checkpoint says so and its feature scale is the RMS of the rates, which
    for frames DT apart is the plain run's scale × 20/DT."""
    plain, rated = tmp_path / "plain", tmp_path / "rated"
    train(_config(wave_data, plain, epochs=1, samples_per_epoch=4))
    train(_config(wave_data, rated, epochs=1, samples_per_epoch=4, rate=True))
    a = read_checkpoint(plain / "last.pt")["model_config"]
    b = read_checkpoint(rated / "last.pt")["model_config"]
    dt = float(np.diff(open_store(next((wave_data / "sims").iterdir())).time).mean())
    assert a["rate"] is False and b["rate"] is True
    assert b["feature_scale"] == pytest.approx(a["feature_scale"] * 20.0 / dt, rel=1e-6)


def test_a_yaml_list_is_a_one_line_error(tmp_path: Path) -> None:
    listed = tmp_path / "listed.yaml"
    listed.write_text("- epochs: 3\n- seed: 1\n")
    with pytest.raises(Mech2epError, match=r"listed\.yaml: must be a mapping") as raised:
        load_config(listed, data=["x"], out="y")
    assert "\n" not in str(raised.value)


def test_cli_display_of_the_training_callbacks(capsys: pytest.CaptureFixture[str]) -> None:
    """The CLI's bar follows ``progress``; ``on_epoch`` closes it and prints the epoch line."""
    from mech2ep.cli.progress import TrainingDisplay

    display = TrainingDisplay(epochs=2)
    for done, samples in ((0, 0), (1, 2), (2, 3)):
        display.progress(1, done, 2, samples)
    assert not display.showing  # closed with the epoch's last batch
    display.progress(2, 0, 2, 0)
    assert display.showing
    row = {"epoch": 2, "train_loss": 0.25, "samples_per_s": 3.0, "wall_s": 1.2}
    display.on_epoch(row, True)
    assert not display.showing
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == "epoch 2/2: train loss 0.25, 3.0 samples/s, 1 s *best*"


def test_collect_stores_refuses_folders_without_stores(tmp_path: Path) -> None:
    with pytest.raises(Mech2epError, match="no such dataset"):
        collect_stores([str(tmp_path / "missing")])
    with pytest.raises(Mech2epError, match="holds no simulation stores"):
        collect_stores([str(tmp_path)])


def test_cli_trains_resumes_and_refuses_bad_runs(wave_data: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    base = ["train", "--data", str(wave_data), "--out", str(run), "--batch-size", "4"]
    done = mech2ep(*base, "--epochs", "1")
    assert done.returncode == 0, done.stderr
    assert "epoch 1/1: train loss" in done.stdout  # a line per epoch
    assert "epoch 1/1" in done.stdout.splitlines()[-1] and "validation MAE" in done.stdout
    more = mech2ep(*base, "--epochs", "2", "--resume")
    assert more.returncode == 0, more.stderr
    assert "epoch 2/2" in more.stdout
    assert read_checkpoint(run / "last.pt")["epoch"] == 2
    # the run's own config.yaml names its data and folder: it resumes with nothing else
    alone = mech2ep("train", "--config", str(run / "config.yaml"), "--epochs", "3", "--resume")
    assert alone.returncode == 0, alone.stderr
    assert read_checkpoint(run / "last.pt")["epoch"] == 3
    good_yaml, bad_yaml = tmp_path / "train.yaml", tmp_path / "typo.yaml"
    good_yaml.write_text("epochs: 1\nbatch_size: 4\nseed: 5\nscheduler: cosine\n")
    bad_yaml.write_text("epochz: 3\n")
    from_yaml = ["train", "--data", str(wave_data), "--out", str(tmp_path / "yaml")]

    bad = {
        "already holds a run": [*base, "--epochs", "1"],
        "different configuration (lr)": [*base, "--epochs", "3", "--lr", "0.01", "--resume"],
        "nothing to resume": ["train", "--data", str(wave_data), "--out", str(tmp_path / "x"),
                              "--resume"],
        "no such dataset": ["train", "--data", str(tmp_path / "nope"), "--out",
                            str(tmp_path / "y")],
        "--size": [*base[:-2], "--size", "huge"],
        "--data: Field required": ["train", "--out", str(tmp_path / "z")],
        "--batch-size": [*base[:-1], "0"],
        "typo.yaml: epochz: Extra inputs are not permitted": [*from_yaml, "--config",
                                                              str(bad_yaml)],
    }  # fmt: skip
    commands = [*bad.values(), [*from_yaml, "--config", str(good_yaml)]]
    *outs, configured = [mech2ep_in_process(*args) for args in commands]
    assert configured.returncode == 0, configured.stderr
    saved = read_checkpoint(tmp_path / "yaml" / "last.pt")["train_config"]
    assert (saved["seed"], saved["scheduler"], saved["epochs"]) == (5, "cosine", 1)
    for message, out in zip(bad, outs, strict=True):
        assert out.returncode == 1, (message, out.stderr)
        assert out.stderr.startswith("error:") and message in out.stderr, out.stderr
        assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert read_checkpoint(run / "last.pt")["epoch"] == 3  # the refused runs changed nothing


def test_two_process_ddp_on_the_cpu_covers_every_batch_once(
    wave_data: Path, tmp_path: Path
) -> None:
    """torchrun with 2 CPU processes (gloo): rank 0 writes the run; each epoch sees all batches."""
    run = tmp_path / "ddp"
    args = ["--data", str(wave_data), "--out", str(run), "--batch-size", "1", "--epochs", "1"]
    done = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
         "-m", "mech2ep", "train", *args],
        capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    history = read_checkpoint(run / "last.pt")["history"]
    # 2 training stores × 3 windows = 6 samples = 6 batches of 1, dealt 3 + 3.
    assert history[0]["samples"] == 6
    assert "val_mae" in history[0]

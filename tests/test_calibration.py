"""Calibration metrics against cases with a known answer, the calibrated checkpoint, predict
--uncertainty and the confidence benchmark on a tiny case (issue 35 part 4)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from cli_run import mech2ep
from mech2ep.analysis.calibration import (
    calibration_score,
    coverage,
    frame_rank_correlation,
    reliability,
    std_scale,
    z_of,
)
from mech2ep.data.observation import Observation
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError
from mech2ep.nn.checkpoint import load, read_checkpoint
from mech2ep.nn.training import TrainConfig, train
from waves import write_wave_store

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


def _gaussian_case(rng: np.random.Generator, frames: int = 40, points: int = 2000):
    """Errors drawn from N(0, σ²) with σ known and growing with the frame."""
    sigma = np.repeat(np.linspace(0.01, 0.2, frames)[:, None], points, axis=1)
    truth = rng.uniform(0, 1, size=(frames, points))
    mean = truth + rng.normal(0.0, sigma)
    return truth, mean, sigma


def test_honest_gaussian_errors_are_covered_at_every_level() -> None:
    truth, mean, sigma = _gaussian_case(np.random.default_rng(0))
    n = truth.size  # 80,000 points: the binomial standard error at 0.9 is 0.001
    for level, observed in reliability(truth, mean, sigma):
        assert observed == pytest.approx(level, abs=4 * np.sqrt(level * (1 - level) / n))
    assert z_of(0.9) == pytest.approx(1.644854, abs=1e-6)
    # σ growing with the frame and the errors with it: the frames' ranks agree
    assert frame_rank_correlation(truth, mean, sigma) > 0.95
    assert std_scale(truth, mean, sigma) == pytest.approx(1.0, abs=0.02)


def test_an_overconfident_sigma_is_found_and_its_scale_restores_coverage() -> None:
    truth, mean, sigma = _gaussian_case(np.random.default_rng(1))
    narrow = sigma / 2.0  # half the true σ: the 90 % interval covers P(|Z| < 0.82) = 0.59
    assert coverage(truth, mean, narrow) == pytest.approx(0.589, abs=0.01)
    scale = std_scale(truth, mean, narrow)
    assert scale == pytest.approx(2.0, rel=0.02)
    assert coverage(truth, mean, narrow * scale) == pytest.approx(0.9, abs=1e-3)
    score = calibration_score(truth, mean, narrow)
    assert score.coverage_90 == pytest.approx(coverage(truth, mean, narrow))
    assert score.point_spearman > 0.3 and score.mean_std == pytest.approx(narrow.mean())


def test_a_sigma_unrelated_to_the_error_ranks_nothing() -> None:
    rng = np.random.default_rng(2)
    truth, mean, _ = _gaussian_case(rng)
    shuffled = rng.permutation(np.linspace(0.01, 0.2, 40))[:, None] * np.ones((1, 2000))
    rho = frame_rank_correlation(truth, mean, shuffled)
    assert abs(rho) < 0.45  # 40 frames: |ρ| of independent ranks exceeds 0.45 with p < 0.005
    with pytest.raises(ValueError, match="differ"):
        coverage(truth, mean, shuffled[:, :5])


@pytest.fixture(scope="module")
def gaussian_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("nll")
    for i in range(2):
        write_wave_store(root / "sims" / f"{i:05d}.zarr", seed=i, side=6, frames=8)
    config = TrainConfig.model_validate(
        {"data": [str(root)], "out": str(root / "run"), "epochs": 1, "batch_size": 2,
         "size": "tiny", "loss": "gaussian_nll", "imaging": {"kinds": {"walls": 1.0}}}
    )  # fmt: skip
    train(config)
    return root


def test_calibrate_writes_the_scale_and_predict_writes_voltage_std(
    gaussian_run: Path, tmp_path: Path
) -> None:
    held = write_wave_store(tmp_path / "held.zarr", seed=7, side=6, frames=8)
    calibrated = tmp_path / "cal.pt"
    done = mech2ep("model", "calibrate", str(gaussian_run / "run" / "last.pt"),
                   "--data", str(held), "--out", str(calibrated))  # fmt: skip
    assert done.returncode == 0, done.stderr
    payload = read_checkpoint(calibrated)
    scale = payload["model_config"]["std_scale"]
    assert scale == pytest.approx(payload["calibration"]["scale"])
    assert payload["calibration"]["coverage_after"] == pytest.approx(0.9, abs=0.01)
    from mech2ep.nn.predict import predict_to_store

    out = predict_to_store(calibrated, held, tmp_path / "p.zarr", align="none", uncertainty=True)
    std = np.asarray(open_store(out).group["frames/voltage_std"])
    mean = np.asarray(open_store(out).group["frames/voltage_pred"])
    assert std.shape == mean.shape and (std[5:] > 0).all() and np.isnan(std[:5]).all()
    model = load(calibrated, backend="dense")
    raw = load(gaussian_run / "run" / "last.pt", backend="dense")
    seen = Observation(open_store(held).positions(), np.asarray(open_store(held).time))
    np.testing.assert_allclose(
        model.predict_uncertainty(seen)[1][5:], raw.predict_uncertainty(seen)[1][5:] * scale,
        rtol=1e-5,
    )  # fmt: skip
    with pytest.raises(Mech2epError, match="predicts no uncertainty"):
        predict_to_store("pretrained", held, tmp_path / "q.zarr", uncertainty=True)
    assert not (tmp_path / "q.zarr").exists()


def test_the_confidence_benchmark_runs_on_a_tiny_case(gaussian_run: Path, tmp_path: Path) -> None:
    import confidence

    held = write_wave_store(tmp_path / "held.zarr", seed=8, side=6, frames=8)
    test = write_wave_store(tmp_path / "test.zarr", seed=9, side=6, frames=8)
    out = tmp_path / "c.json"
    confidence.main([
        "--model", str(gaussian_run / "run" / "last.pt"), "--calibrated", str(tmp_path / "c.pt"),
        "--validation", str(held), "--data", str(test), "--shapes", str(held),
        "--rows", "full,walls", "--json", str(out), "--figure", str(tmp_path / "c.png"),
    ])  # fmt: skip
    result = json.loads(out.read_text())
    assert result["calibration"]["coverage_after"] == pytest.approx(0.9, abs=0.02)
    rows = {r["row"]: r for r in result["summary"]["test"]}
    assert set(rows) == {"full", "walls", "all rows"} and rows["all rows"]["n"] == 2
    assert (tmp_path / "c.png").stat().st_size > 10_000


def test_evaluate_scores_a_gaussian_models_calibration(gaussian_run: Path, tmp_path: Path) -> None:
    from mech2ep.analysis.evaluate import evaluate
    from mech2ep.analysis.metrics import aggregate

    held = write_wave_store(tmp_path / "held.zarr", seed=6, side=6, frames=8)
    row = evaluate(gaussian_run / "run" / "last.pt", [held], 0.5, backend="dense")[0]
    assert 0 <= row["std_coverage_90"] <= 1 and row["std_mean_std"] > 0
    assert len(row["std_reliability"]) == 11
    assert aggregate([row], ())[0]["std_coverage_90"] == row["std_coverage_90"]
    from mech2ep.analysis.evaluate import write_report

    page = (write_report([row], tmp_path / "report") / "index.html").read_text()
    assert "90 % interval coverage" in page and f"{row['std_coverage_90']:.3f}" in page

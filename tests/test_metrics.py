"""Prediction metrics against hand-computed values on synthetic waves."""

from __future__ import annotations

import numpy as np
import pytest

from mech2ep.analysis.metrics import activation_times, aggregate, score_simulation


def planar_wave(speed: float, x: np.ndarray, time: np.ndarray, width: float = 30.0) -> np.ndarray:
    """Voltage 1 where the front x = speed·t has passed within ``width`` ms, else 0; (T, N)."""
    arrival = x / speed
    since = time[:, None] - arrival[None, :]
    return ((since >= 0) & (since < width)).astype(np.float64)


def smooth_wave(speed: float, x: np.ndarray, time: np.ndarray) -> np.ndarray:
    """A linear upstroke over 10 ms behind the front x = speed·t, then a plateau."""
    since = time[:, None] - (x / speed)[None, :]
    return np.clip(since / 10.0, 0.0, 1.0)


X = np.linspace(0.0, 50.0, 101)
POSITIONS = np.stack([X, np.zeros_like(X), np.zeros_like(X)], axis=1)
TIME = np.arange(0.0, 200.0, 5.0)


def test_activation_times_of_a_linear_upstroke_are_exact() -> None:
    """Upstroke u = (t − x/c)/10: u = ½ at t = x/c + 5, linear between frames, so exact."""
    act = activation_times(smooth_wave(0.5, X, TIME), TIME)
    reached = X / 0.5 + 5.0 <= TIME[-1]
    np.testing.assert_allclose(act[reached], X[reached] / 0.5 + 5.0, atol=1e-9)
    assert np.isnan(act[~reached]).all()


def test_a_perfect_prediction_scores_zero_and_correlation_one() -> None:
    truth = smooth_wave(0.5, X, TIME)
    pred = truth.copy()
    pred[:5] = np.nan  # the first window − 1 frames
    score = score_simulation(truth, pred, TIME, POSITIONS, mean_value=0.3)
    assert score.mae == 0.0 and score.frames == len(TIME) - 5
    assert score.activation_correlation == pytest.approx(1.0)
    assert score.activation_rms_ms == 0.0 and score.origin_distance_mm == 0.0
    # the mean predictor's MAE by hand: mean |0.3 − truth| over the predicted frames
    assert score.mae_mean == pytest.approx(np.abs(0.3 - truth[5:]).mean())


def test_a_delayed_prediction_shifts_activation_by_the_delay() -> None:
    """Predicting the truth k frames late delays every activation by k·Δt."""
    truth = smooth_wave(0.5, X, TIME)
    k = 2
    pred = np.full_like(truth, np.nan)
    pred[6:] = truth[6 - k : -k]
    score = score_simulation(truth, pred, TIME, POSITIONS, mean_value=0.3)
    assert score.activation_rms_ms == pytest.approx(k * 5.0, abs=1e-9)
    assert score.activation_correlation == pytest.approx(1.0)


def test_focal_origin_found_within_one_spacing() -> None:
    """A wave from x = 20 mm both ways: the earliest point of each map is the origin."""
    dist = np.abs(X - 20.0)
    truth = np.clip((TIME[:, None] - dist[None, :] / 0.5) / 10.0, 0, 1)
    shifted = np.clip((TIME[:, None] - np.abs(X - 21.0)[None, :] / 0.5) / 10.0, 0, 1)
    score = score_simulation(truth, shifted, TIME, POSITIONS, mean_value=0.3)
    assert score.origin_distance_mm <= 1.0 + 1e-9


def test_wave_frames_are_those_with_five_percent_excited() -> None:
    truth = planar_wave(0.5, X, TIME)
    score = score_simulation(truth, truth, TIME, POSITIONS, mean_value=0.0)
    expected = int(((truth >= 0.5).mean(axis=1) >= 0.05).sum())
    assert score.wave_frames == expected and 0 < expected < len(TIME)


def test_bad_shapes_are_refused() -> None:
    with pytest.raises(ValueError, match="same"):
        score_simulation(np.zeros((4, 3)), np.zeros((4, 2)), TIME[:4], POSITIONS[:3], 0.0)
    with pytest.raises(ValueError, match="no predicted frame"):
        score_simulation(np.zeros((4, 3)), np.full((4, 3), np.nan), TIME[:4], POSITIONS[:3], 0.0)


def test_aggregate_means_by_category() -> None:
    rows = [
        {"model": "AP", "mae": 0.1, "mae_mean": 0.4},
        {"model": "AP", "mae": 0.3, "mae_mean": 0.4},
        {"model": "MS", "mae": 0.2, "mae_mean": 0.5},
    ]
    by_model = aggregate(rows, ("model",))
    assert [(r["model"], r["n"]) for r in by_model] == [("AP", 2), ("MS", 1)]
    assert by_model[0]["mae"] == pytest.approx(0.2) and by_model[0]["ratio_to_mean"] == 0.5

"""Prediction metrics against hand-computed values on synthetic waves."""

from __future__ import annotations

import numpy as np
import pytest

from mech2ep.analysis.metrics import (
    activation_times,
    aggregate,
    beat_activation,
    beat_windows,
    focal_origin,
    score_simulation,
    upstrokes,
)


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


def paced_wave(period: float, x: np.ndarray, time: np.ndarray, speed: float = 0.5) -> np.ndarray:
    """Beats every ``period`` ms from x = 0: each a 10 ms linear upstroke behind the front,
    a 150 ms plateau, then rest; (T, N)."""
    since = (time[:, None] - (x / speed)[None, :]) % period
    started = time[:, None] >= (x / speed)[None, :]
    return np.where(started & (since < 160.0), np.clip(since / 10.0, 0.0, 1.0), 0.0)


PACED_TIME = np.arange(0.0, 1600.0, 5.0)


def test_upstrokes_of_every_beat_are_exact() -> None:
    """u = ½ at t = x/c + 5 + k·T, linear between frames, so exact for every beat k."""
    point, when = upstrokes(paced_wave(600.0, X, PACED_TIME), PACED_TIME)
    assert np.all(np.diff(when) >= 0)
    expected = X[point] / 0.5 + 5.0
    np.testing.assert_allclose((when - expected) % 600.0, 0.0, atol=1e-9)
    assert len(when) == 3 * len(X)  # 0, 600 and 1200 ms, each reaching x = 50 mm by 105 ms


def test_beats_are_the_bursts_of_the_truths_upstrokes() -> None:
    """Three beats, cut halfway through the quiet gaps; the first (begun before the first
    frame interval ends) is not scored."""
    beats = beat_windows(paced_wave(600.0, X, PACED_TIME), PACED_TIME)
    assert len(beats) == 3
    (s0, e0, k0), (s1, e1, k1), (s2, e2, k2) = beats
    # bursts: 5-105, 605-705, 1205-1305 ms; gap midpoints 355 and 955
    assert s0 == -np.inf and e0 == pytest.approx(355.0) and not k0
    assert (s1, e1, k1) == (pytest.approx(355.0), pytest.approx(955.0), True)
    assert s2 == pytest.approx(955.0) and e2 == np.inf and k2
    np.testing.assert_allclose(
        beat_activation(paced_wave(600.0, X, PACED_TIME), PACED_TIME, s1, e1), X / 0.5 + 605.0
    )


def test_a_beat_the_prediction_half_misses_is_scored_per_beat() -> None:
    """The prediction stays at 0.4 in the second beat for x > 25 mm: per beat, the maps agree
    wherever both activate (r = 1, RMS 0); the first-upstroke map would put those points a
    whole beat (600 ms) late."""
    truth = paced_wave(600.0, X, PACED_TIME)
    pred = truth.copy()
    beat2 = (PACED_TIME >= 355.0) & (PACED_TIME < 955.0)
    far = X > 25.0
    pred[np.ix_(beat2, far)] = np.minimum(pred[np.ix_(beat2, far)], 0.4)
    score = score_simulation(truth, pred, PACED_TIME, POSITIONS, mean_value=0.2)
    assert score.beats == 2
    assert score.activation_correlation == pytest.approx(1.0)
    assert score.activation_rms_ms == pytest.approx(0.0, abs=1e-9)
    assert score.origin_distance_mm == 0.0
    # the first upstroke after the first beat: 600 ms apart where the prediction missed beat 2
    late = PACED_TIME >= 355.0
    first_truth = activation_times(truth[late], PACED_TIME[late])
    first_pred = activation_times(pred[late], PACED_TIME[late])
    np.testing.assert_allclose((first_pred - first_truth)[far], 600.0, atol=1e-9)


def test_a_few_spurious_early_crossings_do_not_move_the_origin() -> None:
    """A wave from x = 20 mm on 1,001 points; three predicted points at x = 90 mm cross 0.5 at
    1 ms. The earliest point alone is 70 mm off; the median of the earliest 1 % (10 points:
    the 3 strays and 7 within 0.35 mm of the origin) stays within 0.5 mm."""
    x = np.linspace(0.0, 100.0, 1001)
    positions = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    truth = np.abs(x - 20.0) / 0.5 + 5.0
    guess = truth.copy()
    guess[[900, 901, 902]] = 1.0
    assert focal_origin(truth, positions)[0] == pytest.approx(20.0, abs=0.5)
    assert positions[int(np.argmin(guess))][0] == pytest.approx(90.0)
    assert focal_origin(guess, positions)[0] == pytest.approx(20.0, abs=0.5)

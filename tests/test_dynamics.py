"""Excited regions and temporal change against hand counts on small lattices."""

from __future__ import annotations

import numpy as np
import pytest

from mech2ep.analysis.dynamics import (
    MIN_REGION,
    excited_regions,
    neighbour_pairs,
    temporal_change,
)
from mech2ep.analysis.metrics import score_simulation


def sheet(nx: int, ny: int, dp: float = 2.0) -> np.ndarray:
    g = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij"), axis=-1).reshape(-1, 2)
    return np.column_stack([g * dp, np.zeros(len(g))])


def test_regions_are_counted_by_face_connectivity() -> None:
    """On a 20 × 10 sheet: two 3 × 3 blobs apart → 2; joined by a row → 1; a diagonal touch is
    not a connection; a speck below MIN_REGION is no region."""
    x = sheet(20, 10)
    pairs = neighbour_pairs(x)
    assert len(pairs) == 19 * 10 + 20 * 9  # face neighbours only
    i, j = (x[:, 0] / 2).astype(int), (x[:, 1] / 2).astype(int)
    two = ((i < 3) & (j < 3)) | ((i >= 10) & (i < 13) & (j < 3))
    joined = two | ((j == 1) & (i < 13))
    diagonal = ((i < 3) & (j < 3)) | ((i >= 3) & (i < 6) & (j >= 3) & (j < 6))
    speck = (i == 15) & (j >= 5) & (j < 5 + MIN_REGION - 1)
    frames = np.array([two, joined, diagonal, speck, two | speck], dtype=float)
    np.testing.assert_array_equal(excited_regions(frames, pairs), [2, 1, 2, 0, 2])


def test_temporal_change_by_hand() -> None:
    v = np.array([[0.0, 0.0], [1.0, 0.5], [1.0, 1.0]])
    assert temporal_change(v) == pytest.approx((1.0 + 0.5 + 0.0 + 0.5) / 4)
    assert np.isnan(temporal_change(v[:1]))


def test_a_perfect_prediction_has_the_truths_dynamics() -> None:
    """A wave crossing the sheet: regions 1 in both, no difference, temporal ratio 1; a frozen
    prediction (its first frame repeated) has ratio 0."""
    x = sheet(20, 10)
    time = np.arange(0.0, 200.0, 10.0)
    truth = (
        (time[:, None] - x[None, :, 0] / 0.4 >= 0) & (time[:, None] - x[None, :, 0] / 0.4 < 60)
    ).astype(float)
    score = score_simulation(truth, truth, time, x, mean_value=0.2)
    assert score.regions_truth == pytest.approx(1.0) and score.regions_difference == 0.0
    assert score.temporal_ratio == pytest.approx(1.0)
    frozen = np.repeat(truth[5:6], len(time), axis=0)
    assert score_simulation(truth, frozen, time, x, mean_value=0.2).temporal_ratio == 0.0

"""benchmarks/generalisation_fem_gap.py (issue 33 part 1, third round): the locality measure,
the rigid-motion removal, the carrying of motion between point sets and the thinning, each on
a case with a known answer."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import generalisation_fem_gap as gap


def _cloud(n: int = 400, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-20.0, 20.0, size=(n, 3))


def test_locality_is_zero_when_only_excited_points_move_and_one_when_all_move_alike() -> None:
    rest = _cloud()
    excited = rest[:, 0] < 0  # about half the points, in every frame but the first
    voltage = np.zeros((6, len(rest)))
    voltage[1:, excited] = 1.0
    steps = np.arange(6.0)[:, None, None] * np.array([0.0, 0.0, 0.3])
    local = rest[None] + steps * excited[None, :, None]
    result = gap.locality(local, voltage)
    assert result["rest_over_excited"] == pytest.approx(0.0, abs=1e-12)
    assert result["step_voltage_r"] == pytest.approx(1.0)
    assert result["mean_step_mm"] == pytest.approx(0.3 * excited.mean())  # 0.3 mm, excited only
    assert result["peak_displacement_mm"] == pytest.approx(1.5)
    alike = rest[None] + steps
    assert gap.locality(alike, voltage)["rest_over_excited"] == pytest.approx(1.0)


def test_without_rigid_removes_a_rotation_and_a_translation_exactly() -> None:
    rest = _cloud()
    angle = np.deg2rad(25.0)
    turn = np.array(
        [[np.cos(angle), -np.sin(angle), 0.0], [np.sin(angle), np.cos(angle), 0.0], [0, 0, 1]]
    )
    moved = np.stack([rest, rest @ turn.T + [3.0, -2.0, 7.0]])
    back = gap.without_rigid(moved, rest)
    np.testing.assert_allclose(back, np.stack([rest, rest]), atol=1e-9)


def test_carry_reproduces_a_uniform_translation_and_a_constant_voltage() -> None:
    rest, to = _cloud(400, 1), _cloud(50, 2) * 0.8
    shift = np.array([1.0, 2.0, -0.5])
    positions = np.stack([rest, rest + shift])
    voltage = np.full((2, len(rest)), 0.4)
    moved, carried = gap.carry(rest, positions, voltage, to)
    np.testing.assert_allclose(moved[1] - to, np.broadcast_to(shift, to.shape))
    np.testing.assert_allclose(carried, 0.4)


def test_thinned_keeps_one_point_per_cell() -> None:
    axis = np.arange(12.0)  # a 1 mm lattice, 12³ points, cells of 3 mm: 4³ cells
    rest = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    keep = gap.thinned(rest, 3.0)
    assert len(keep) == 4**3
    assert len(np.unique(np.floor(rest[keep] / 3.0), axis=0)) == 4**3

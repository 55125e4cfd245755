"""Filament detection against voltage fields whose filaments are known by construction."""

from __future__ import annotations

import numpy as np
import pytest

from mech2ep.analysis.filaments import filaments, frame_filaments, lattice_plaquettes
from mech2ep.analysis.metrics import score_simulation
from mech2ep.errors import Mech2epError

PERIOD_MS, DT_MS = 200.0, 10.0  # a 50 ms delay is a quarter period: 5 frames


def slab(nx: int = 12, ny: int = 12, nz: int = 5, dp: float = 1.0) -> np.ndarray:
    i, j, k = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    return (np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1) + 0.5) * dp


def rotor_voltage(
    x: np.ndarray, centres: list[tuple[float, float, int]], frames: int = 30, steep: float = 0.0
) -> np.ndarray:
    """v = 0.5 + 0.5 cos(sum of ±angles about the centres − ωt): straight rotors along z.

    ``steep`` > 0 gives an action-potential-like waveform (a logistic of the cosine) instead of
    a sinusoid; the filaments are the same (a monotone map of each embedding coordinate).
    """
    angle = sum(s * np.arctan2(x[:, 1] - cy, x[:, 0] - cx) for cx, cy, s in centres)
    t = np.arange(frames)[:, None] * DT_MS
    c = np.cos(angle[None, :] - 2 * np.pi * t / PERIOD_MS)
    return 1 / (1 + np.exp(-steep * c)) if steep else 0.5 + 0.5 * c


@pytest.mark.parametrize("steep", [0.0, 8.0], ids=["sinusoid", "action-potential-like"])
def test_a_straight_rotor_is_one_filament_through_the_slab(steep: float) -> None:
    x = slab(nz=5, dp=1.5)
    v = rotor_voltage(x, [(8.1, 8.6, 1)], steep=steep)
    frames, count, length = filaments(x, v, DT_MS)
    assert frames[0] == 5 and len(frames) == 25
    assert np.all(count == 1)
    assert np.allclose(length, 5 * 1.5)  # one pierced plaquette per layer, 5 layers

    lattice = lattice_plaquettes(x)
    found = frame_filaments(np.arctan2(v[0] - 0.5, v[5] - 0.5), lattice)
    pierced = found.charge != 0
    assert np.all(lattice.axis[pierced] == 2)  # z-normal plaquettes: the filament runs along z
    assert np.all(np.abs(lattice.centre[pierced, :2] - [8.1, 8.6]).max(axis=1) <= 0.75 + 1e-9)


def test_a_planar_wave_has_no_filament() -> None:
    x = slab()
    t = np.arange(30)[:, None] * DT_MS
    v = 0.5 + 0.5 * np.cos(2 * np.pi * x[None, :, 0] / 8.0 - 2 * np.pi * t / PERIOD_MS)
    _, count, length = filaments(x, v, DT_MS)
    assert np.all(count == 0) and np.all(length == 0)


def test_a_figure_of_eight_is_two_filaments_of_opposite_charge() -> None:
    x = slab(nx=20, ny=12, nz=3)
    v = rotor_voltage(x, [(5.2, 6.3, 1), (14.3, 6.2, -1)])
    _, count, _ = filaments(x, v, DT_MS)
    assert np.all(count == 2)
    lattice = lattice_plaquettes(x)
    found = frame_filaments(np.arctan2(v[2] - 0.5, v[7] - 0.5), lattice)
    assert sorted(set(found.charge[found.charge != 0])) == [-1, 1]


def test_delay_rounds_to_frames_and_other_spacings_agree() -> None:
    x = slab(nz=4)
    v = rotor_voltage(x, [(6.2, 5.9, 1)], frames=20)
    frames, count, _ = filaments(x, v, DT_MS, delay_ms=44.0)  # 4.4 frames -> 4
    assert frames[0] == 4 and np.all(count == 1)


def test_positions_off_a_lattice_are_refused() -> None:
    x = slab() + np.random.default_rng(0).normal(0, 0.2, (12 * 12 * 5, 3))
    with pytest.raises(Mech2epError, match="cubic lattice"):
        lattice_plaquettes(x)
    with pytest.raises(Mech2epError, match="delay"):
        filaments(slab(), np.zeros((3, 12 * 12 * 5)), DT_MS, delay_ms=100.0)


def test_scores_count_the_filaments_of_truth_and_prediction() -> None:
    """A rotor predicted perfectly: one filament in both; predicted as a planar wave: none."""
    x = slab(nz=3)
    truth = rotor_voltage(x, [(6.2, 5.9, 1)], frames=24)
    t = np.arange(24) * DT_MS
    perfect = truth.copy()
    perfect[:5] = np.nan  # the first window's frames are not predicted
    score = score_simulation(truth, perfect, t, x, mean_value=0.3)
    assert score.filaments_truth == 1.0 and score.filaments_pred == 1.0
    assert score.filaments_difference == 0.0
    planar = 0.5 + 0.5 * np.cos(2 * np.pi * x[None, :, 0] / 8.0 - 2 * np.pi * t[:, None] / 200.0)
    planar[:5] = np.nan
    other = score_simulation(truth, planar, t, x, mean_value=0.3)
    assert other.filaments_pred == 0.0 and other.filaments_difference == 1.0
    off_lattice = x + np.random.default_rng(1).normal(0, 0.3, x.shape)
    assert np.isnan(score_simulation(truth, perfect, t, off_lattice, 0.3).filaments_truth)

"""The coupled loop owns restarts and the wall-time limit; recorders only receive frames."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from mech2ep.errors import Mech2epError
from mech2ep.sim.coupled import Frame, WallLimitReached, run
from mech2ep.sim.ep import EPConfig, EPSimulation
from mech2ep.sim.solid import SolidConfig, SPHSolid

DP = 1.0  # mm


def block(nx: int, ny: int, nz: int) -> np.ndarray:
    """Lattice particle centres of an nx × ny × nz block at spacing DP, mm."""
    axes = [(np.arange(n) + 0.5) * DP for n in (nx, ny, nz)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def ep_on(x: np.ndarray, **settings: Any) -> EPSimulation:
    n = len(x)
    config = EPConfig(**{"d_iso": 0.1, "d_ratio": 2.5, **settings})
    return EPSimulation(x, np.full(n, DP**3), np.tile([1.0, 0.0, 0.0], (n, 1)), DP, config)


def solid_on(x: np.ndarray) -> SPHSolid:
    n = len(x)
    fiber, sheet = np.tile([1.0, 0.0, 0.0], (n, 1)), np.tile([0.0, 1.0, 0.0], (n, 1))
    held = x[:, 0] < DP  # one end clamped
    return SPHSolid(x, np.full(n, DP**3), fiber, sheet, DP, SolidConfig(), fixed=held)


def test_restarts_reset_the_solid_and_number_the_attempts() -> None:
    """A 6 mm block cannot hold reentry: every S1-S2 attempt dies. Each attempt's frames start
    at index 0 from the undeformed solid, and the contraction of an attempt moves it."""
    x = block(6, 6, 5)
    ep = ep_on(
        x, model="MS", protocol="S1S2", duration=600.0, dt_save=10.0, max_restarts=1, s2_radius=2.0
    )
    solid = solid_on(x)
    frames: list[Frame] = []
    with pytest.raises(Mech2epError, match="in 2 attempts"):
        run(ep, solid, [frames.append])
    starts = [f for f in frames if f.index == 0]
    assert [f.attempt for f in starts] == [0, 1]
    for attempt in (0, 1):
        own = [f for f in frames if f.attempt == attempt]
        assert [f.index for f in own] == list(range(len(own)))
        assert own[0].positions is not None and np.array_equal(own[0].positions, x)
        moved = max(np.abs(f.positions - x).max() for f in own if f.positions is not None)
        assert moved > 1e-3  # mm: the wave contracted the block before it died


def test_focal_run_frames_and_mechanics_summary() -> None:
    x = block(8, 6, 5)
    ep = ep_on(x, model="AP", duration=100.0, dt_save=20.0, interval=1000.0)
    frames: list[Frame] = []
    result = run(ep, solid_on(x), [frames.append])
    assert [f.index for f in frames] == [0, 1, 2, 3, 4, 5]
    assert [f.time for f in frames] == [0.0, 20.0, 40.0, 60.0, 80.0, 100.0]
    assert result.restarts == 0 and result.mechanics is not None
    assert result.mechanics["mechanics_substeps"] >= 100.0 / result.mechanics["mechanics_dt_ms"]


def test_wall_limit_stops_before_recording() -> None:
    x = block(4, 3, 3)
    frames: list[Frame] = []
    with pytest.raises(WallLimitReached, match="max_wall 1e-09 s reached at t = 0 of 100 ms"):
        run(ep_on(x, duration=100.0), None, [frames.append], max_wall=1e-9)
    assert frames == []

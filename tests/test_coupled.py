"""The coupled loop owns restarts and the wall-time limit; recorders only receive frames."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from mech2ep.errors import Mech2epError
from mech2ep.geometry.heart import Heart
from mech2ep.sim.config import SimulationConfig, simulated_diffusivity
from mech2ep.sim.coupled import CoupledSimulation
from mech2ep.sim.ep import EPConfig, EPSimulation
from mech2ep.sim.loop import EPStepper, Frame, WallLimitReached, run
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


class Countdown:
    """A stepper with only :class:`~mech2ep.sim.loop.EPStepper`'s members: every particle's
    voltage is ``left`` / 10, one less each step; the attempt is lost when it reaches 0, but
    from the ``lives``-th attempt on never."""

    def __init__(self, config: EPConfig, lives: int) -> None:
        self.config, self.dt, self.dp = config, 1.0, DP
        self.lives, self.attempts = lives, 0

    def start(self) -> None:
        self.attempts += 1
        self.left = 10

    def voltage(self) -> np.ndarray:
        return np.full(4, self.left / 10)

    def advance(self, t: float, frame: bool) -> str | None:
        if self.attempts < self.lives and self.left == 0:
            return f"S1: gone at t = {t:g} ms"
        self.left -= 1
        return None

    def firing_times(self) -> dict[str, Any]:
        return {"S1#0": 0.0}


def test_the_loop_needs_only_the_stepper_protocol() -> None:
    """Seven members run the loop: frames of each attempt from index 0, a lost attempt
    restarted, the cause of the last one named when every attempt is lost."""
    config = EPConfig(duration=20.0, dt_save=5.0, max_restarts=2)
    stepper: EPStepper = Countdown(config, lives=2)
    frames: list[Frame] = []
    result = run(stepper, None, [frames.append])
    assert result.restarts == 1 and result.steps == 20 and result.protocol == {"S1#0": 0.0}
    assert [(f.attempt, f.index) for f in frames] == [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1),
                                                      (1, 2), (1, 3), (1, 4)]  # fmt: skip
    with pytest.raises(Mech2epError, match=r"^S1: gone at t = 10 ms in 3 attempts; "):
        run(Countdown(config, lives=9), None)


def test_a_coupled_simulation_shows_what_a_store_records(heart3: Heart) -> None:
    """The accessors a simulator adapter reads: scar, heterogeneity, the diffusivity as
    simulated (calibrated before the solver is built: AP S1-S2 at dp 3 runs at the continuum
    speed), backends, step and frames."""
    config = SimulationConfig.model_validate(
        {
            "duration": 100.0,
            "dt_save": 20.0,
            "device": "numpy",
            "geometry": {"dp": heart3.dp},
            "electrophysiology": {"protocol": "S1S2", "p_scar": 0.1},
            "mechanics": {"enabled": False},
        }
    )
    sim = CoupledSimulation(heart3, config)
    assert sim.ep_config.calibrate_cv and sim.solid is None
    assert sim.diffusivity == simulated_diffusivity(sim.ep_config, heart3.dp)
    assert sim.diffusivity != (sim.ep_config.d_iso, sim.ep_config.d_ratio)
    assert sim.scar.shape == (heart3.n_particles,) and sim.scar.dtype == bool and sim.scar.any()
    assert sim.heterogeneity_provenance()["p_scar"] == 0.1
    assert (sim.ep_backend, sim.mechanics_backend) == ("numpy", "numpy")
    assert sim.dt == sim.ep.dt and sim.duration == 100.0 and sim.n_frames == 6

"""A heart's electromechanics as configured: the device choice, the EP solver, the solid.

:class:`CoupledSimulation` builds what a :class:`~mech2ep.sim.config.SimulationConfig` asks
for — the EP solver on its backend (the calibrated diffusivity resolved first,
:func:`~mech2ep.sim.config.simulated_diffusivity`), the heart's solid unless mechanics is off —
and runs them through the coupled loop (:func:`mech2ep.sim.loop.run`). Its accessors are what
a store records of the run (scar, heterogeneity, diffusivity as simulated, backends, time
step, frames). The loop's names (``run``, ``Frame``, ``RunResult``, ``WallLimitReached``, …)
are importable from here too.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.sim._warp import resolve_device
from mech2ep.sim.config import SimulationConfig, simulated_diffusivity
from mech2ep.sim.electromechanics import heart_solid
from mech2ep.sim.ep import EPSimulation
from mech2ep.sim.ep_config import Diffusivity, EPConfig
from mech2ep.sim.ep_warp import WarpEPSimulation
from mech2ep.sim.loop import (
    CEASED,
    EPStepper,
    Frame,
    Recorder,
    RunResult,
    WallLimitReached,
    run,
)
from mech2ep.sim.schedule import FrameSchedule
from mech2ep.sim.solid import SolidStepping

if TYPE_CHECKING:
    from mech2ep.geometry.heart import Heart

__all__ = [
    "CEASED",
    "CoupledSimulation",
    "EPStepper",
    "Frame",
    "Recorder",
    "RunResult",
    "WallLimitReached",
    "backends",
    "run",
]


def backends(device: str) -> tuple[str, str]:
    """(EP backend, mechanics backend) for a ``device`` setting.

    "auto": CUDA for both when present; else the SciPy EP path (faster than Warp's CPU
    backend for EP, docs/benchmarks.md) and the Warp CPU solid. "numpy": the float64
    reference paths for both; "cpu", "cuda", "cuda:N": Warp for both.
    """
    if device == "numpy":
        return "numpy", "numpy"
    if device == "auto":
        resolved = resolve_device("auto")
        return ("numpy", "cpu") if not resolved.startswith("cuda") else (resolved, resolved)
    resolved = resolve_device(device)
    return resolved, resolved


class CoupledSimulation:
    """A heart's electromechanics as configured: the EP solver, the solid, the loop.

    Parameters
    ----------
    heart : the heart (particles, fibres, regions)
    config : the simulation's configuration (``device`` picks the backends, see
        :func:`backends`; ``mechanics.enabled`` false: EP only)

    Attributes
    ----------
    config : the configuration
    ep_config : what the EP solver takes (the ``electrophysiology`` section, timing, seed)
    ep : the EP solver, as the loop sees it (NumPy or Warp)
    solid : the heart's solid, None for an EP-only run
    ep_backend, mechanics_backend : "numpy" or the Warp device of each (:func:`backends`;
        the mechanics one names what would run it when mechanics is off)
    """

    def __init__(self, heart: Heart, config: SimulationConfig) -> None:
        self.config = config
        self.ep_config: EPConfig = config.ep_config()
        self.ep_backend, self.mechanics_backend = backends(config.device)
        diffusivity = simulated_diffusivity(self.ep_config, heart.dp)
        args = (heart.positions, heart.volume, heart.fiber, heart.dp, self.ep_config)
        solver: EPSimulation | WarpEPSimulation
        if self.ep_backend == "numpy":
            solver = EPSimulation(*args, diffusivity=diffusivity)
        else:
            solver = WarpEPSimulation(*args, device=self.ep_backend, diffusivity=diffusivity)
        self._setup = solver.setup
        self.ep: EPStepper = solver
        solid_config = config.solid_config()
        self.solid: SolidStepping | None = None
        if solid_config is not None:
            self.solid = heart_solid(heart, solid_config, self.scar, device=self.mechanics_backend)

    @property
    def scar(self) -> NDArray[np.bool_]:
        """(N,) bool: non-conducting, non-contracting particles (read-only)."""
        return self._setup.het.scar

    def heterogeneity_provenance(self) -> dict[str, Any]:
        """The parameters that reproduce the heterogeneity and scar, JSON-ready."""
        return self._setup.het.provenance()

    @property
    def diffusivity(self) -> Diffusivity:
        """The diffusivity as simulated: ``d_iso`` mm²/ms and ``d_ratio`` (the configured
        ones, or calibrated when ``electrophysiology.calibrate_cv``)."""
        return self._setup.diffusivity

    @property
    def dt(self) -> float:
        """The EP time step, ms."""
        return self._setup.dt

    @property
    def duration(self) -> float:
        """Simulated time, ms."""
        return self.ep_config.duration

    @property
    def schedule(self) -> FrameSchedule:
        """The saved frames of the run."""
        return FrameSchedule(self.ep_config.duration, self.ep_config.dt_save, self.dt)

    @property
    def n_frames(self) -> int:
        """Saved frames of the run (the first at t = 0)."""
        return self.schedule.n_frames

    def run(self, recorders: Sequence[Recorder] = ()) -> RunResult:
        """The coupled run; the configuration's ``max_wall`` bounds its wall time."""
        return run(self.ep, self.solid, recorders, max_wall=self.config.max_wall)

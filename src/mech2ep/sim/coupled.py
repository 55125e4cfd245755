"""The coupled time loop, written out once: stimulate, react, diffuse, contract, record.

One step of dt ms (forward coupling only, as in the paper: the voltage drives the active
tension, nothing flows back into the electrophysiology)::

    v ← voltage now
    contract: the solid updates T_a with v held over the last EP step, then takes as many
              whole steps of its own stable step as fit (the remainder is carried on)
    record:   at a saved frame, the solid integrates what it carried, and every recorder
              receives the frame (index, time, voltage, positions)
    stop or restart: at the end; at a frame, when an S1 stimulus did not capture (its wave
              never left the site); or, for S1-S2, when all excitation has ceased with no pulse
              pending (a fresh attempt from rest, new sites from the same rng)
    stimulate, react ½dt, diffuse dt, react ½dt (Strang splitting, in the EP solver)

The loop owns the restarts and the wall-time limit; recorders only record. The frames of
every attempt start again at index 0 (``Frame.attempt`` counts the attempts), so a recorder
that accumulates starts over at index 0.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError
from mech2ep.sim.protocols import QUIET, restart_advice
from mech2ep.sim.schedule import FrameSchedule

if TYPE_CHECKING:
    from mech2ep.geometry.heart import Heart
    from mech2ep.sim.config import SimulationConfig
    from mech2ep.sim.ep import EPConfig
    from mech2ep.sim.solid import SolidStepping

#: Below this normalised voltage everywhere (and no pulse pending), excitation has ceased: the
#: protocols' threshold of silent tissue.
CEASED = QUIET


class WallLimitReached(Mech2epError):
    """The run stopped at its wall-time limit (``max_wall``)."""

    def __init__(self, limit: float, t: float, duration: float) -> None:
        self.limit, self.t, self.duration = limit, t, duration
        super().__init__(f"max_wall {limit:g} s reached at t = {t:.0f} of {duration:g} ms")


@dataclass(frozen=True)
class Frame:
    """One saved frame: what every recorder receives.

    Attributes
    ----------
    index : frame number of the attempt, from 0
    time : ms, ``index · dt_save``
    voltage : (N,) normalised voltage (0 on scar)
    positions : (N, 3) deformed positions, mm, or None without mechanics
    attempt : 0 for the first attempt, k after k restarts
    """

    index: int
    time: float
    voltage: NDArray[np.float64]
    positions: NDArray[np.float64] | None
    attempt: int


Recorder = Callable[[Frame], None]


class EPStepper(Protocol):
    """What the loop asks of an electrophysiology solver (NumPy or Warp)."""

    @property
    def config(self) -> EPConfig: ...

    @property
    def dt(self) -> float: ...

    @property
    def dp(self) -> float:
        """Particle spacing, mm (for the advice when every attempt stopped early)."""

    def start(self) -> None:
        """A fresh attempt: resting state, stimulation protocol drawn from the rng."""

    def observe_voltage(self, needed: bool) -> NDArray[np.float64]:
        """The voltage now if ``needed`` (or the solver needs it itself), else the last one."""

    def ceased_since_check(self, check: bool) -> bool:
        """Whether excitation ceased at a step not yet checked (solvers that check on the
        device report here, at frames and the last step); False if not ``check``."""

    def ceased(self, t: float, voltage: NDArray[np.float64], frame: bool) -> bool:
        """Whether the attempt is lost at time t (ms): at a frame, an S1 stimulus that did not
        capture; for S1S2, all excitation ceased with no pulse pending."""

    @property
    def stop_cause(self) -> str:
        """Why the last attempt stopped early, one line ("" while it runs)."""

    def step(self, t: float, voltage: NDArray[np.float64]) -> None:
        """Stimulate, react ½dt, diffuse dt, react ½dt: from t to t + dt."""

    def firing_times(self) -> dict[str, Any]:
        """The stimuli of the current attempt, for the store's attributes."""


@dataclass
class RunResult:
    """What a run returns besides what its recorders saw."""

    restarts: int
    steps: int
    dt: float
    protocol: dict[str, Any] = field(default_factory=dict)
    mechanics: dict[str, Any] | None = None


def run(
    ep: EPStepper,
    solid: SolidStepping | None = None,
    recorders: Sequence[Recorder] = (),
    *,
    max_wall: float | None = None,
) -> RunResult:
    """Integrate ``ep`` (and ``solid``, driven by its voltage) to the configured duration.

    ``max_wall``: stop with :class:`WallLimitReached` once this many seconds of wall time
    have passed (checked at every frame).
    """
    from mech2ep.sim.solid import MechanicsFailure

    config = ep.config
    schedule = FrameSchedule(config.duration, config.dt_save, ep.dt)
    started = time.perf_counter()
    mechanics_wall = 0.0
    restarts = 0
    while True:
        ep.start()
        substeps = 0
        if solid is not None:
            solid.reset()
        t_last = 0.0
        finished = False
        for step in range(schedule.n_steps + 1):
            t = step * ep.dt
            index = schedule.frame_at(step)
            last = step == schedule.n_steps
            if ep.ceased_since_check(index is not None or last):
                break
            voltage = ep.observe_voltage(index is not None or solid is not None)
            positions = None
            if solid is not None:
                begun = time.perf_counter()
                try:
                    if t > t_last:
                        substeps += solid.advance(t - t_last, voltage, carry=True)
                    if index is not None:
                        substeps += solid.catch_up()
                        positions = solid.positions
                except MechanicsFailure as exc:
                    raise MechanicsFailure(f"t = {t:.1f} ms: {exc}") from None
                mechanics_wall += time.perf_counter() - begun
            t_last = t
            if index is not None:
                if max_wall is not None and time.perf_counter() - started > max_wall:
                    raise WallLimitReached(max_wall, t, config.duration)
                frame = Frame(index, schedule.frame_time(index), voltage, positions, restarts)
                for record in recorders:
                    record(frame)
            if last:
                finished = True
                break
            if ep.ceased(t, voltage, index is not None):
                break
            ep.step(t, voltage)
        if finished:
            summary = None
            if solid is not None:
                summary = {
                    "mechanics_dt_ms": solid.dt,
                    "bulk_modulus_kpa": solid.bulk,
                    "mechanics_substeps": substeps,
                    "mechanics_wall_s": round(mechanics_wall, 3),
                    "held_particles": int(np.count_nonzero(solid.base)),
                }
            return RunResult(restarts, schedule.n_steps, ep.dt, ep.firing_times(), summary)
        restarts += 1
        if restarts > config.max_restarts:
            hint = restart_advice(
                ep.stop_cause,
                model=config.model,
                dp=ep.dp,
                calibrate_cv=config.calibrate_cv,
                cv_fraction=config.cv_fraction,
                s2_radius=config.s2_radius,
            )
            raise Mech2epError(f"{ep.stop_cause} in {restarts} attempts; {hint}")


def backends(device: str) -> tuple[str, str]:
    """(EP backend, mechanics backend) for a ``device`` setting.

    "auto": CUDA for both when present; else the SciPy EP path (faster than Warp's CPU
    backend for EP, docs/benchmarks.md) and the Warp CPU solid. "numpy": the float64
    reference paths for both; "cpu", "cuda", "cuda:N": Warp for both.
    """
    from mech2ep.sim._warp import resolve_device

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
    """

    def __init__(self, heart: Heart, config: SimulationConfig) -> None:
        from mech2ep.sim.electromechanics import heart_solid
        from mech2ep.sim.ep import EPSimulation

        self.config = config
        self.ep_config = config.ep_config()
        self.ep_backend, self.mechanics_backend = backends(config.device)
        args = (heart.positions, heart.volume, heart.fiber, heart.dp, self.ep_config)
        if self.ep_backend == "numpy":
            self.ep: Any = EPSimulation(*args)
        else:
            from mech2ep.sim.ep_warp import WarpEPSimulation

            self.ep = WarpEPSimulation(*args, device=self.ep_backend)
        solid_config = config.solid_config()
        self.solid = None
        if solid_config is not None:
            self.solid = heart_solid(
                heart, solid_config, self.ep.het.scar, device=self.mechanics_backend
            )

    @property
    def schedule(self) -> FrameSchedule:
        """The saved frames of the run."""
        return FrameSchedule(self.ep_config.duration, self.ep_config.dt_save, self.ep.dt)

    def run(self, recorders: Sequence[Recorder] = ()) -> RunResult:
        """The coupled run; the configuration's ``max_wall`` bounds its wall time."""
        return run(self.ep, self.solid, recorders, max_wall=self.config.max_wall)

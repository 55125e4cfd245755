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
that accumulates starts over at index 0. What the loop asks of an EP solver is
:class:`EPStepper`; of a solid, :class:`~mech2ep.sim.solid.SolidStepping`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError, WallLimitReached
from mech2ep.sim.ep_config import EPConfig
from mech2ep.sim.protocols import QUIET, restart_advice
from mech2ep.sim.schedule import FrameSchedule
from mech2ep.sim.solid import MechanicsFailure, SolidStepping

__all__ = ["CEASED", "EPStepper", "Frame", "Recorder", "RunResult", "WallLimitReached", "run"]

#: Below this normalised voltage everywhere (and no pulse pending), excitation has ceased: the
#: protocols' threshold of silent tissue.
CEASED = QUIET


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


#: Receives every saved frame of every attempt.
Recorder = Callable[[Frame], None]


class EPStepper(Protocol):
    """What the loop asks of an electrophysiology solver (the NumPy
    :class:`~mech2ep.sim.ep.EPSimulation`, the Warp
    :class:`~mech2ep.sim.ep_warp.WarpEPSimulation`)."""

    @property
    def config(self) -> EPConfig:
        """The run's duration, frame interval and restarts (and what the restart advice
        names)."""

    @property
    def dt(self) -> float:
        """The time step, ms (a whole fraction of ``config.dt_save``)."""

    @property
    def dp(self) -> float:
        """Particle spacing, mm (for the advice when every attempt stopped early)."""

    def start(self) -> None:
        """A fresh attempt: resting state, stimulation protocol drawn from the rng."""

    def voltage(self) -> NDArray[np.float64]:
        """(N,) normalised voltage now, 0 on scar. The loop reads it at frames and, with a
        solid, at every step; between them the solver reads it for itself when it must."""

    def advance(self, t: float, frame: bool) -> str | None:
        """From t to t + dt (ms): stimulate, react ½dt, diffuse dt, react ½dt; unless the
        attempt is lost at t (at a ``frame``, an S1 stimulus that did not capture; for S1S2,
        all excitation ceased with no pulse pending).

        Returns why the attempt is lost (one line), else None. A solver that checks between
        frames on the device reports a loss found there at the step before the next frame or
        the end, so that frame is not recorded (as if it had stopped at once).
        """

    def firing_times(self) -> dict[str, Any]:
        """The stimuli of the current attempt, for the store's attributes."""


@dataclass
class RunResult:
    """What a run returns besides what its recorders saw.

    Attributes
    ----------
    restarts : attempts lost before the one that finished
    steps : EP steps of the run
    dt : EP time step, ms
    protocol : start of every stimulus of the finished attempt, ms (``firing_times``)
    mechanics : the solid's summary (time step, bulk modulus, substeps, wall time, held
        particles), None without a solid
    """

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
    have passed (checked at every frame). Every attempt lost: a :class:`Mech2epError` with
    the last cause and what to change.
    """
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
        lost: str | None = None
        for step in range(schedule.n_steps + 1):
            t = step * ep.dt
            index = schedule.frame_at(step)
            voltage = ep.voltage() if index is not None or solid is not None else None
            positions = None
            if solid is not None and voltage is not None:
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
            if index is not None and voltage is not None:
                if max_wall is not None and time.perf_counter() - started > max_wall:
                    raise WallLimitReached(max_wall, t, config.duration)
                frame = Frame(index, schedule.frame_time(index), voltage, positions, restarts)
                for record in recorders:
                    record(frame)
            if step == schedule.n_steps:
                break
            lost = ep.advance(t, index is not None)
            if lost is not None:
                break
        if lost is None:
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
                lost,
                model=config.model,
                dp=ep.dp,
                calibrate_cv=config.calibrate_cv,
                cv_fraction=config.cv_fraction,
                s2_radius=config.s2_radius,
            )
            raise Mech2epError(f"{lost} in {restarts} attempts; {hint}")

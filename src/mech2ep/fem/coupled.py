"""The FEM time loop, written out once: react and diffuse, build tension, contract, record.

Forward coupling only (as the paper's and the SPH simulator's): the voltage drives the active
tension, the tension drives the quasi-static mechanics at every saved frame, and the motion does
not feed back into the electrophysiology. Frames at t = 0, dt_save, … ≤ duration (ms), as
``mech2ep simulate`` saves them. Units: mm, ms, kPa.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import WallLimitReached
from mech2ep.fem.active import active_tension_step

__all__ = ["FrameSink", "LoopTimings", "run_loop"]

#: Receives every saved frame: (index, time ms, voltage (N,) in [0, 1], positions (N, 3) or None).
FrameSink = Callable[[int, float, NDArray[Any], NDArray[Any] | None], None]


@dataclass
class LoopTimings:
    """Wall time of each part of a run, s (docs/benchmarks.md splits a run by them)."""

    electrophysiology: float = 0.0
    tension: float = 0.0
    mechanics: float = 0.0
    recording: float = 0.0
    frames: int = 0

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready, rounded to ms."""
        parts = {
            "electrophysiology_s": self.electrophysiology,
            "tension_s": self.tension,
            "mechanics_s": self.mechanics,
            "recording_s": self.recording,
        }
        return {**{k: round(v, 3) for k, v in parts.items()}, "frames": self.frames}


def run_loop(
    ep: Any,
    solid: Any | None,
    *,
    n_frames: int,
    steps_per_frame: int,
    dt: float,
    dt_save: float,
    k_t: float,
    record: FrameSink,
    max_wall: float | None = None,
) -> LoopTimings:
    """Run ``ep`` (a :class:`~mech2ep.fem.ep.Monodomain`) for ``n_frames`` frames and, with
    ``solid`` (a :class:`~mech2ep.fem.mechanics.QuasiStaticSolid`), solve the mechanics at each.

    The active tension T_a (kPa, per node) follows the voltage at every EP step (k_T ``k_t``;
    the solid zeroes it in its own scar). Raises
    :class:`~mech2ep.errors.WallLimitReached` past ``max_wall`` s, and the EP's capture error
    when the stimulus does not take.
    """
    started = time.perf_counter()
    timings = LoopTimings()
    n = len(ep.u)
    tension = np.zeros(n)
    duration = (n_frames - 1) * dt_save
    for index in range(n_frames):
        if index > 0:
            for _ in range(steps_per_frame):
                clock = time.perf_counter()
                ep.step()
                timings.electrophysiology += time.perf_counter() - clock
                if solid is not None:
                    clock = time.perf_counter()
                    tension = active_tension_step(tension, ep.u, dt, k_t)
                    timings.tension += time.perf_counter() - clock
            ep.check_capture()
        positions = None
        if solid is not None:
            clock = time.perf_counter()
            positions = solid.solve(tension, interval=dt_save)
            timings.mechanics += time.perf_counter() - clock
        clock = time.perf_counter()
        record(index, index * dt_save, ep.voltage(), positions)
        timings.recording += time.perf_counter() - clock
        timings.frames += 1
        if (
            max_wall is not None
            and time.perf_counter() - started > max_wall
            and index + 1 < n_frames
        ):
            raise WallLimitReached(max_wall, index * dt_save, duration)
    return timings

"""The frame schedule of a run: which time steps are saved frames, and at what time.

Frames are counted, not compared in floating point: frame k is the state after
``k * steps_per_frame`` steps, at ``k * dt_save`` ms, for k = 0 … ``n_frames - 1``, the last at
or before ``duration`` (a ratio ``duration / dt_save`` within 1e-9 of a whole number counts as
that number). The run takes at least enough steps to reach the last frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Relative slack of ``duration / dt_save`` and ``duration / dt`` against rounding.
_SLACK = 1e-9


@dataclass(frozen=True)
class FrameSchedule:
    """Saved frames of a run of ``duration`` ms, one every ``dt_save`` ms, steps of ``dt`` ms.

    ``dt`` must divide ``dt_save`` into a whole number of steps (as the EP loops choose it).
    """

    duration: float
    dt_save: float
    dt: float

    def __post_init__(self) -> None:
        if not (self.duration > 0 and self.dt_save > 0 and self.dt > 0):
            raise ValueError(
                f"duration {self.duration}, dt_save {self.dt_save}, dt {self.dt}: "
                "all must be positive (ms)"
            )
        ratio = self.dt_save / self.dt
        if abs(ratio - round(ratio)) > 1e-6 * max(ratio, 1.0) or round(ratio) < 1:
            raise ValueError(f"dt {self.dt} ms does not divide dt_save {self.dt_save} ms")

    @property
    def steps_per_frame(self) -> int:
        """Time steps between two saved frames."""
        return round(self.dt_save / self.dt)

    @property
    def n_frames(self) -> int:
        """Saved frames, the first at t = 0 and the last at or before ``duration``."""
        return math.floor(self.duration / self.dt_save + _SLACK) + 1

    @property
    def n_steps(self) -> int:
        """Time steps of the run: to ``duration``, and never short of the last frame."""
        to_end = math.ceil(self.duration / self.dt - _SLACK)
        return max(to_end, (self.n_frames - 1) * self.steps_per_frame)

    def frame_at(self, step: int) -> int | None:
        """The frame index saved after ``step`` steps, or None if that step saves none."""
        index, remainder = divmod(step, self.steps_per_frame)
        return index if remainder == 0 and index < self.n_frames else None

    def frame_time(self, index: int) -> float:
        """Time of frame ``index``, ms (from the index, not from summed steps)."""
        return index * self.dt_save

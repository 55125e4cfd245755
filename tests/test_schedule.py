"""The frame schedule: exact frame counts and times for any save interval and duration."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from mech2ep.sim.ep import EPConfig, EPSimulation
from mech2ep.sim.schedule import FrameSchedule


def _saved(schedule: FrameSchedule) -> list[tuple[int, int]]:
    """(step, frame index) of every step the schedule saves, walking all its steps."""
    saved = []
    for step in range(schedule.n_steps + 1):
        index = schedule.frame_at(step)
        if index is not None:
            saved.append((step, index))
    return saved


def _check(schedule: FrameSchedule) -> None:
    saved = _saved(schedule)
    indices = [index for _, index in saved]
    assert indices == list(range(schedule.n_frames))
    ratio = schedule.duration / schedule.dt_save
    last = schedule.n_frames - 1
    assert schedule.frame_time(last) == last * schedule.dt_save
    # The last frame at or before the end (ratios within 1e-9 of a whole number count as it) …
    assert last <= ratio + 1e-9
    # … and no frame fits after it.
    assert last + 1 > ratio + 1e-9
    # The run reaches the end and the last frame.
    assert schedule.n_steps * schedule.dt >= schedule.duration * (1 - 1e-9)
    assert saved[-1][0] <= schedule.n_steps


def test_random_save_intervals_and_durations() -> None:
    """Δt_save in the paper's 13–32 ms, durations up to 4 s, steps dividing Δt_save."""
    rng = np.random.default_rng(12)
    for _ in range(600):
        dt_save = float(rng.uniform(13.0, 32.0))
        steps = int(rng.integers(1, 400))
        duration = float(rng.uniform(50.0, 4000.0))
        _check(FrameSchedule(duration, dt_save, dt_save / steps))


@pytest.mark.parametrize("offset", [-1e-9, -1e-10, 0.0, 1e-10, 1e-9, 2e-9])
def test_durations_within_1e_9_of_a_whole_number_of_frames(offset: float) -> None:
    rng = np.random.default_rng(3)
    for _ in range(300):
        dt_save = float(rng.uniform(13.0, 32.0))
        whole = int(rng.integers(1, 300))
        duration = whole * dt_save * (1 + offset)
        schedule = FrameSchedule(duration, dt_save, dt_save / int(rng.integers(1, 200)))
        _check(schedule)
        # A ratio within the slack of a whole number counts as that number.
        if abs(offset * whole) < 1e-9:
            assert schedule.n_frames == whole + 1


def test_the_draw_that_failed_a_dataset_build() -> None:
    """Δt_save 21.3168 ms over 1300 ms (60.98 frames) with 43 steps per frame: the old loop
    rounded the step count up past 61 frames and saved a 62nd."""
    schedule = FrameSchedule(1300.0, 21.3168, 21.3168 / 43)
    assert schedule.n_frames == 61
    assert math.ceil(1300.0 / schedule.dt) >= 61 * 43  # the step count passes a 62nd frame …
    _check(schedule)  # … which the schedule does not save


@pytest.mark.parametrize("backend", ["numpy", "warp-cpu"])
def test_the_ep_loop_saves_exactly_the_scheduled_frames(backend: str) -> None:
    """The loops themselves, on a small block, at the failing draw's Δt_save."""
    axis = np.arange(4) + 0.5
    positions = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    volume = np.ones(len(positions))
    fiber = np.tile([1.0, 0.0, 0.0], (len(positions), 1))
    config = EPConfig(model="AP", duration=1300.0, dt_save=21.3168, dt_max=0.5)
    if backend == "numpy":
        sim: Any = EPSimulation(positions, volume, fiber, 1.0, config)
    else:
        from mech2ep.sim.ep_warp import WarpEPSimulation

        sim = WarpEPSimulation(positions, volume, fiber, 1.0, config, device="cpu")
    schedule = FrameSchedule(config.duration, config.dt_save, sim.dt)
    # The old step count, ceil(duration / dt), passes the step of a 62nd frame here.
    assert math.ceil(config.duration / sim.dt - 1e-9) >= 61 * schedule.steps_per_frame
    times: list[float] = []
    sim.run([lambda t, v: times.append(t)])
    assert len(times) == schedule.n_frames == 61
    np.testing.assert_allclose(times, np.arange(61) * 21.3168, rtol=1e-12)


@pytest.mark.parametrize(
    ("duration", "dt_save", "dt"), [(0.0, 20.0, 1.0), (100.0, -1.0, 1.0), (100.0, 20.0, 0.3)]
)
def test_bad_schedules_are_refused(duration: float, dt_save: float, dt: float) -> None:
    with pytest.raises(ValueError, match="dt"):
        FrameSchedule(duration, dt_save, dt)

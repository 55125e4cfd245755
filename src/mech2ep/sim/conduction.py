"""Plane waves in particle slabs and in a fine 1-D cable: the conduction speeds that the
verification (``mech2ep verify ep``) and the speed calibration (:mod:`mech2ep.sim.calibration`)
compare.

Units: mm, ms, mm²/ms; voltage normalised to [0, 1].
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.activation import ActivationTimes
from mech2ep.sim.ep import EPConfig, EPSimulation
from mech2ep.sim.ionic import get_model
from mech2ep.sim.protocols import Protocol, Site

__all__ = [
    "FIT_WINDOW",
    "PLANAR_DT",
    "SLAB_LENGTH",
    "SLAB_WIDTH",
    "analytic_speed",
    "cable_speed",
    "ep_config",
    "planar_wave_speed",
    "slab",
]

#: Slab for planar waves, mm: long along the direction of travel, a few spacings across.
SLAB_LENGTH, SLAB_WIDTH = 20.0, 3.0
#: Time step of every planar-wave run, ms: one step for all spacings, small enough (MS's
#: upstroke takes ~1 ms) that the spatial error dominates and extrapolation in dp is clean.
PLANAR_DT = 0.05
#: Conduction velocity is fitted where the front is established: away from both ends, mm.
FIT_WINDOW = (6.0, 14.0)


def ep_config(**settings: Any) -> EPConfig:
    """An EPConfig from keywords: model names arrive as text, and EPConfig validates them."""
    return EPConfig(**settings)


def slab(dp: float, length: float = SLAB_LENGTH, width: float = SLAB_WIDTH) -> NDArray[np.float64]:
    """Lattice particles of a slab [0, length] × [0, width]² (at least 3 across), mm."""
    along = (np.arange(round(length / dp)) + 0.5) * dp
    across = (np.arange(max(round(width / dp), 3)) + 0.5) * dp
    return np.stack(np.meshgrid(along, across, across, indexing="ij"), -1).reshape(-1, 3)


def planar_wave_speed(
    model: str,
    dp: float,
    d_iso: float,
    d_ratio: float,
    fibre: tuple[float, float, float],
    *,
    length: float = SLAB_LENGTH,
    window: tuple[float, float] = FIT_WINDOW,
    dt_max: float | None = PLANAR_DT,
    dt_save: float = 0.25,
    duration: float | None = None,
) -> float:
    """Speed (mm/ms) of a plane wave started at x = 0 and travelling along +x.

    The slab (``length`` mm along x) has its fibres along ``fibre``; the speed is the slope of
    position against activation time (voltage rising through ½, interpolated between frames
    ``dt_save`` ms apart) over ``window`` (mm). The step is capped at ``dt_max`` ms (None: the
    simulator's own step, as datasets run). ``duration`` (ms) defaults to the time a wave of
    the analytic speed (or 0.6 mm/ms) needs to cross the window, with margin. NaN where the
    wave does not cross the window.
    """
    x = slab(dp, length=length)
    n = len(x)
    if duration is None:
        expected = analytic_speed(model, d_iso * (d_ratio if fibre[0] else 1.0)) or 0.6
        duration = 1.3 * window[1] / max(expected, 0.05) + 20.0
    config = ep_config(
        model=model,
        protocol="S1",
        d_iso=d_iso,
        d_ratio=d_ratio,
        duration=duration,
        dt_save=dt_save,
        seed=0,
        dt_max=dt_max,
    )
    # the first millimetre; two layers at coarser spacings, where one drains into the next
    stimulated = 1.0 if dp <= 1.0 else 2.0 * dp
    plane = Site("S1", np.flatnonzero(x[:, 0] < stimulated), start=0.0)
    fibres = np.tile(np.asarray(fibre, float), (n, 1))
    sim = EPSimulation(x, np.full(n, dp**3), fibres, dp, config)
    sim.setup.fixed_protocol = Protocol("S1", sim.setup.pulse_ms, [plane])
    times = ActivationTimes(n)
    sim.run([times])
    fit = (x[:, 0] > window[0]) & (x[:, 0] < window[1]) & np.isfinite(times.times)
    if fit.sum() < 5:
        return float("nan")  # the wave did not propagate through the window
    return float(np.polyfit(times.times[fit], x[fit, 0], 1)[0])


def analytic_speed(model: str, diffusivity: float) -> float | None:
    """Front speed (mm/ms) where it is known in closed form, for diffusivity in mm²/ms.

    AP: c = √(k D_m / 2)(1 − 2a) in model units, D_m = 12.9 D, time unit 12.9 ms.
    MS: c = √(D / (2 τ_in)) (u₂ − 2u₁), u₁,₂ = (1 ∓ √(1 − 4 τ_in/τ_out))/2.
    Both are the travelling front of the bistable reaction with the recovery variable frozen
    ahead of the front (docs/models.md). None for the other models.
    """
    name = model.upper()
    if name == "AP":
        k, a, scale = 8.0, 0.2, 12.9
        return math.sqrt(k * diffusivity * scale / 2.0) * (1.0 - 2.0 * a) / scale
    if name == "MS":
        tau_in, tau_out = 0.3, 6.0
        root = math.sqrt(1.0 - 4.0 * tau_in / tau_out)
        u1, u2 = (1.0 - root) / 2.0, (1.0 + root) / 2.0
        return math.sqrt(diffusivity / (2.0 * tau_in)) * (u2 - 2.0 * u1)
    return None


def cable_speed(model: str, diffusivity: float, dx: float = 0.05, length: float = 20.0) -> float:
    """Front speed (mm/ms) in a fine 1-D finite-difference cable of the same ionic model.

    Three-point Laplacian, no-flux ends, Strang splitting like the particle solver but with
    an explicit step 0.2 dx²/D; the first 1.5 mm start excited. An independent check of the
    particle discretisation (the reaction is shared). ``diffusivity`` in mm²/ms, ``dx`` and
    ``length`` in mm.
    """
    m = get_model(model)
    n = round(length / dx)
    x = (np.arange(n) + 0.5) * dx
    state = m.initial_state(n)
    dt = min(0.2 * dx * dx / diffusivity, m.max_dt)
    amplitude, pulse = m.stimulus
    expected = analytic_speed(model, diffusivity) or 0.6
    t_end = 1.3 * FIT_WINDOW[1] / expected + 20.0
    times = ActivationTimes(n)
    stim = np.where(x < 1.5, amplitude * 3.0, 0.0)
    none = np.zeros(n)
    gate = np.ones(n)
    t = 0.0
    while t < t_end:
        times(t, m.voltage(state))
        m.react(state, dt / 2, stim if t < pulse else none, gate)
        u = state[0]
        lap = np.empty(n)
        lap[1:-1] = u[2:] - 2 * u[1:-1] + u[:-2]
        lap[0], lap[-1] = u[1] - u[0], u[-2] - u[-1]
        state[0] = u + dt * diffusivity * lap / dx**2
        m.react(state, dt / 2, stim if t < pulse else none, gate)
        t += dt
    window = (x > FIT_WINDOW[0]) & (x < FIT_WINDOW[1]) & np.isfinite(times.times)
    return float(np.polyfit(times.times[window], x[window], 1)[0])

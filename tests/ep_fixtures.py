"""Fixtures of the electrophysiology tests: particle slabs, planar-wave speeds and the closed
forms they are compared with, written for the tests (not taken from ``mech2ep.verify``).

Units: mm, ms, mm²/ms.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from mech2ep.sim.ep import ActivationTimes, EPConfig, EPSimulation
from mech2ep.sim.protocols import Protocol, Site

#: Planar-wave speeds are fitted between these x positions, mm (away from both slab ends).
FIT_WINDOW = (6.0, 14.0)


def slab(dp: float, length: float = 20.0, width: float = 3.0) -> np.ndarray:
    """Lattice particle centres of [0, length] × [0, width]², at least 3 across, (N, 3) mm."""
    along = (np.arange(round(length / dp)) + 0.5) * dp
    across = (np.arange(max(round(width / dp), 3)) + 0.5) * dp
    return np.stack(np.meshgrid(along, across, across, indexing="ij"), -1).reshape(-1, 3)


def analytic_speed(model: str, diffusivity: float) -> float:
    """Closed-form front speed (mm/ms) of the bistable reaction, recovery frozen ahead of the
    front: AP √(k D 12.9 / 2)(1 − 2a)/12.9 (k = 8, a = 0.2); MS √(D/(2τ_in))(u₂ − 2u₁),
    u₁,₂ = (1 ∓ √(1 − 4τ_in/τ_out))/2 (τ_in = 0.3, τ_out = 6 ms). ``diffusivity`` in mm²/ms."""
    if model == "AP":
        return math.sqrt(8.0 * diffusivity * 12.9 / 2.0) * (1.0 - 2.0 * 0.2) / 12.9
    if model == "MS":
        root = math.sqrt(1.0 - 4.0 * 0.3 / 6.0)
        u1, u2 = (1.0 - root) / 2.0, (1.0 + root) / 2.0
        return math.sqrt(diffusivity / (2.0 * 0.3)) * (u2 - 2.0 * u1)
    raise ValueError(f"no closed-form front speed for {model}")


def planar_wave_speed(
    model: str, dp: float, d_iso: float, d_ratio: float, fibre: tuple[float, float, float]
) -> float:
    """Speed (mm/ms) of a plane wave from the x < 1 mm face of a 20 × 3 × 3 mm slab at spacing
    dp (mm), fibres along ``fibre``, step 0.05 ms: the slope of position against activation
    time (voltage up through ½) over :data:`FIT_WINDOW`; NaN if the wave does not get there."""
    x = slab(dp)
    n = len(x)
    diffusivity = d_iso * (d_ratio if fibre[0] else 1.0)
    expected = analytic_speed(model, diffusivity) if model in ("AP", "MS") else 0.6
    config = EPConfig(
        model=model,
        protocol="S1",
        d_iso=d_iso,
        d_ratio=d_ratio,
        duration=1.3 * FIT_WINDOW[1] / max(expected, 0.05) + 20.0,
        dt_save=0.25,
        seed=0,
        dt_max=0.05,
    )
    plane = Site("S1", np.flatnonzero(x[:, 0] < 1.0), start=0.0)
    sim = EPSimulation(x, np.full(n, dp**3), np.tile(np.asarray(fibre, float), (n, 1)), dp, config)
    sim.setup.fixed_protocol = Protocol("S1", sim.setup.pulse_ms, [plane])
    times = ActivationTimes(n)
    sim.run([times])
    window = (x[:, 0] > FIT_WINDOW[0]) & (x[:, 0] < FIT_WINDOW[1]) & np.isfinite(times.times)
    if window.sum() < 5:
        return float("nan")
    return float(np.polyfit(times.times[window], x[window, 0], 1)[0])


class PlanarSpeeds(NamedTuple):
    """Planar conduction velocity along and across the fibres, mm/ms."""

    along_mm_per_ms: float
    across_mm_per_ms: float


def conduction_velocity(model: str, dp: float, d_iso: float, d_ratio: float) -> PlanarSpeeds:
    """Along- (fibres along x) and cross-fibre (fibres along y) planar speeds, mm/ms."""
    return PlanarSpeeds(
        planar_wave_speed(model, dp, d_iso, d_ratio, (1.0, 0.0, 0.0)),
        planar_wave_speed(model, dp, d_iso, d_ratio, (0.0, 1.0, 0.0)),
    )


def richardson(dps: np.ndarray, values: np.ndarray) -> tuple[float, float]:
    """(v₀, p) of v(dp) = v₀ + C dp^p from three spacings: p from the ratio of successive
    differences (clamped to [0.5, 4]; 2 if they change sign), v₀ by least squares."""
    order = np.argsort(dps)
    h, v = np.asarray(dps, float)[order], np.asarray(values, float)[order]
    d1, d2 = v[1] - v[0], v[2] - v[1]
    p = 2.0
    if d1 != 0 and d2 / d1 > 0:
        p = min(max(math.log(abs(d2 / d1)) / math.log(h[1] / h[0]), 0.5), 4.0)
    v0 = np.linalg.lstsq(np.stack([np.ones_like(h), h**p], axis=1), v, rcond=None)[0][0]
    return float(v0), float(p)

"""Electrophysiology on particles: planar conduction against independent references,
protocols, scar, reproducibility and bad input."""

from __future__ import annotations

import re

import numpy as np
import pytest

from ep_fixtures import analytic_speed, conduction_velocity, planar_wave_speed, richardson, slab
from mech2ep.errors import Mech2epError
from mech2ep.sim.ep import ActivationTimes, EPConfig, EPSimulation
from mech2ep.sim.protocols import make_protocol


def cable_speed_aliev_panfilov(diffusivity: float, dx: float = 0.05, length: float = 20.0) -> float:
    """Independent reference: a 1-D finite-difference cable of the Aliev–Panfilov model.

    Written from the model equations (docs/models.md), not from mech2ep: explicit Euler in ms,
    du/dt = D u_xx + (−k u (u − a)(u − 1) − u v)/12.9, dv/dt = (ε + μ₁ v/(u + μ₂))(−v − k u
    (u − b − 1))/12.9, no-flux ends, u = 1 on the first 1 mm at t = 0.
    """
    k, a, b, eps, mu1, mu2, scale = 8.0, 0.2, 0.2, 0.002, 0.2, 0.3, 12.9
    n = round(length / dx)
    x = (np.arange(n) + 0.5) * dx
    u = np.where(x < 1.0, 1.0, 0.0)
    v = np.zeros(n)
    dt = 0.2 * dx * dx / diffusivity
    t, crossed = 0.0, np.full(n, np.nan)
    while t < 1.3 * 14.0 / analytic_speed("AP", diffusivity) + 20.0:
        lap = np.empty(n)
        lap[1:-1] = u[2:] - 2 * u[1:-1] + u[:-2]
        lap[0], lap[-1] = u[1] - u[0], u[-2] - u[-1]
        du = diffusivity * lap / dx**2 + (-k * u * (u - a) * (u - 1) - u * v) / scale
        dv = (eps + mu1 * v / (u + mu2)) * (-v - k * u * (u - b - 1)) / scale
        new = u + dt * du
        up = np.isnan(crossed) & (u < 0.5) & (new >= 0.5)
        crossed[up] = t + dt * (0.5 - u[up]) / (new[up] - u[up])
        u, v, t = new, v + dt * dv, t + dt
    window = (x > 6.0) & (x < 14.0)
    return float(np.polyfit(crossed[window], x[window], 1)[0])


def test_fd_cable_reference_matches_the_analytic_front_speed() -> None:
    """The reference itself: within 1.5 % of √(kD/2)(1 − 2a) (which neglects recovery)."""
    assert abs(cable_speed_aliev_panfilov(0.3) / analytic_speed("AP", 0.3) - 1) < 0.015


def test_planar_conduction_along_and_across_fibres_aliev_panfilov() -> None:
    """dp = 0.5 mm slab, D_iso = 0.1, ratio 3: along within 3 % of the 1-D FD cable, across
    within 4 % of the analytic speed, anisotropy ratio within 3 % of √3."""
    cv = conduction_velocity("AP", 0.5, 0.1, 3.0)
    cable = cable_speed_aliev_panfilov(0.3)
    assert abs(cv.along_mm_per_ms / cable - 1) < 0.03, (cv, cable)
    assert abs(cv.across_mm_per_ms / analytic_speed("AP", 0.1) - 1) < 0.04, cv
    assert abs(cv.along_mm_per_ms / cv.across_mm_per_ms / np.sqrt(3.0) - 1) < 0.03


def test_mitchell_schaeffer_speed_approaches_analytic_as_dp_shrinks() -> None:
    exact = analytic_speed("MS", 0.3)
    coarse = planar_wave_speed("MS", 1.0, 0.1, 3.0, (1.0, 0.0, 0.0))
    fine = planar_wave_speed("MS", 0.5, 0.1, 3.0, (1.0, 0.0, 0.0))
    assert abs(fine - exact) < abs(coarse - exact)
    assert abs(fine / exact - 1) < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("model", ["AP", "MS"])
def test_conduction_velocity_converges_to_analytic(model: str) -> None:
    """dp = 1, 0.5, 0.25 mm: the Richardson-extrapolated along-fibre speed is within 1.5 %
    of the analytic front speed (measured: AP −0.6 %, MS −0.7 %)."""
    dps = np.array([1.0, 0.5, 0.25])
    speeds = np.array([planar_wave_speed(model, dp, 0.1, 3.0, (1.0, 0.0, 0.0)) for dp in dps])
    v0, order = richardson(dps, speeds)
    assert np.all(np.diff(np.abs(speeds - analytic_speed(model, 0.3))) < 0)
    assert abs(v0 / analytic_speed(model, 0.3) - 1) < 0.015, (speeds, v0, order)


def test_extrapolation_recovers_a_known_limit() -> None:
    dps = np.array([1.0, 0.5, 0.25])
    v0, order = richardson(dps, 2.0 - 0.3 * dps**2)
    assert abs(v0 - 2.0) < 1e-12 and abs(order - 2.0) < 1e-9


def _small_slab_sim(**overrides) -> EPSimulation:
    x = slab(1.0, length=16.0, width=6.0)
    config = EPConfig(
        **{
            "model": "AP",
            "protocol": "S1",
            "d_iso": 0.2,
            "duration": 60.0,
            "dt_save": 5.0,
            "seed": 3,
            **overrides,
        }
    )
    return EPSimulation(x, np.ones(len(x)), np.tile([1.0, 0.0, 0.0], (len(x), 1)), 1.0, config)


def test_same_seed_same_voltage_bit_for_bit() -> None:
    frames = []
    for _ in range(2):
        record: list[np.ndarray] = []
        _small_slab_sim(xi_h=0.2, p_scar=0.1).run([lambda t, v, r=record: r.append(v.copy())])
        frames.append(np.stack(record))
    assert np.array_equal(frames[0], frames[1])
    assert frames[0].max() > 0.5  # something was excited


def test_s1_pacing_fires_at_its_site_every_interval() -> None:
    """A drawn S1 protocol: its site is a ball of ``radius`` mm and it fires at 0, T, 2T."""
    x = slab(1.0, length=16.0, width=6.0)
    protocol = make_protocol("S1", x, np.random.default_rng(5), 2.0, radius=2.5, interval=500.0)
    site = protocol.sites[0].particles
    centre = x[site].mean(axis=0)
    assert np.all(np.linalg.norm(x[site] - centre, axis=1) <= 2 * 2.5)
    config = EPConfig(model="AP", d_iso=0.2, duration=1050.0, dt_save=1.0)
    sim = EPSimulation(x, np.ones(len(x)), np.tile([1.0, 0, 0], (len(x), 1)), 1.0, config, protocol)
    onsets: list[float] = []
    was_excited = [False]

    def watch(t: float, v: np.ndarray) -> None:
        excited = bool(v[site].mean() > 0.5)
        if excited and not was_excited[0]:
            onsets.append(t)  # a rising edge at the site
        was_excited[0] = excited

    sim.run([watch])
    assert len(onsets) == 3
    assert np.allclose(onsets, [0.0, 500.0, 1000.0], atol=5.0), onsets


def test_scar_stays_at_rest_while_tissue_around_it_fires() -> None:
    sim = _small_slab_sim(p_scar=0.2, duration=80.0, dt_save=2.0)
    peak = np.zeros(sim.setup.n)
    sim.run([lambda t, v: np.maximum(peak, v, out=peak)])
    scar = ~sim.setup.excitable
    assert scar.sum() > 0.15 * sim.setup.n
    assert np.all(peak[scar] == 0.0)
    assert peak[~scar].max() > 0.9


def test_activation_observer_interpolates_crossing_times() -> None:
    obs = ActivationTimes(2)
    obs(0.0, np.array([0.0, 0.0]))
    obs(1.0, np.array([0.25, 1.0]))
    obs(2.0, np.array([0.75, 1.0]))
    assert np.allclose(obs.times, [1.5, 0.5])


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"model": "XY"}, "model = 'XY'"),
        ({"d_iso": -0.1}, "d_iso = -0.1"),
        ({"d_iso": float("nan")}, "d_iso = nan"),
        ({"p_scar": 1.5}, "p_scar = 1.5"),
        ({"protocol": "S3"}, "protocol = 'S3'"),
        ({"duration": 0.0}, "duration = 0.0"),
        ({"stimulus_radius": 1}, None),
    ],
)
def test_bad_ep_input_is_refused(overrides, message) -> None:
    """Bad values are refused by the configuration, naming the key; good ones pass."""
    if message is None:
        EPConfig(**overrides)
        return
    with pytest.raises(Mech2epError, match=re.escape(message)):
        EPConfig(**overrides)

"""The Warp EP time loop against the NumPy reference, on every Warp device.

Tolerances. The Warp path runs the same step in float32 (unit round-off 6e-8) where the
reference uses float64. Away from a wavefront the two states then differ by accumulated
round-off, O(1e-5) after a few hundred steps; at a front the difference shows as a small shift
δ of the front in time, so |Δv| ≈ |∂v/∂t| δ with upstroke rates up to a few per ms. Measured
on CPU over 60 ms of a plane wave (max over the four models): |Δv| ≤ 6e-6 and activation
times within 1.2e-5 ms. The bounds below, |Δv| < 2e-3 and activation within 0.05 ms (one
twentieth of the save interval), leave a margin of more than 100 for other devices (CUDA
contracts multiply–adds and has its own exp), yet a wrong sub-step (a missing half reaction,
Euler instead of Heun, a missed scar reset) moves the front by a whole step or more and
fails them.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import warp_devices
from ep_fixtures import slab
from mech2ep.errors import Mech2epError
from mech2ep.sim.ep import ActivationTimes, EPConfig, EPSimulation
from mech2ep.sim.ep_warp import WarpEPSimulation
from mech2ep.sim.ionic import MODELS
from mech2ep.sim.protocols import Protocol, Site

DV_TOL = 2e-3  # normalised voltage
ACTIVATION_TOL_MS = 0.05
X = slab(1.0, length=12, width=4)  # 12 × 4 × 4 particles, dp = 1 mm
N = len(X)
FIBRES = np.tile([1.0, 0.0, 0.0], (N, 1))


def _record(sim: EPSimulation | WarpEPSimulation, times: ActivationTimes | None = None):
    """Run ``sim``; its frames (t, v) as a list of times and a stacked array."""
    ts: list[float] = []
    vs: list[np.ndarray] = []

    def keep(t: float, v: np.ndarray) -> None:
        ts.append(t)
        vs.append(v.copy())

    result = sim.run([keep] if times is None else [keep, times])
    return result, ts, np.stack(vs)


def _plane_pair(model: str, device: str):
    """NumPy and Warp simulations of a plane wave along the fibres (x) of the slab."""
    config = EPConfig(
        model=model, protocol="S1", d_iso=0.1, d_ratio=3.0, duration=60.0, dt_save=1.0
    )
    plane = Site("S1", np.flatnonzero(X[:, 0] < 1.0), start=0.0)
    sims = []
    for make in (EPSimulation, lambda *a: WarpEPSimulation(*a, device=device)):
        sim = make(X, np.ones(N), FIBRES, 1.0, config, Protocol("S1", 1.0, [plane]))
        sim.setup.fixed_protocol = Protocol("S1", sim.setup.pulse_ms, [plane])
        sims.append(sim)
    return sims


@pytest.mark.parametrize("device", warp_devices())
@pytest.mark.parametrize("model", MODELS)
def test_plane_wave_matches_numpy(model: str, device: str) -> None:
    """60 ms of a plane wave: every saved frame within DV_TOL, every activation time within
    ACTIVATION_TOL_MS, the same particles activated (all of them) — and the stimulus is
    uploaded only when the pulse starts and ends, the voltage downloaded only at frames."""
    reference, warp_sim = _plane_pair(model, device)
    at_ref, at_warp = ActivationTimes(N), ActivationTimes(N)
    res_ref, t_ref, v_ref = _record(reference, at_ref)
    res_warp, t_warp, v_warp = _record(warp_sim, at_warp)
    assert t_warp == t_ref and res_warp.steps == res_ref.steps and res_warp.dt == res_ref.dt
    assert np.abs(v_warp - v_ref).max() < DV_TOL
    assert np.all(np.isfinite(at_ref.times))  # the wave crossed the whole slab
    assert np.array_equal(np.isnan(at_warp.times), np.isnan(at_ref.times))
    assert np.abs(at_warp.times - at_ref.times).max() < ACTIVATION_TOL_MS
    assert warp_sim.uploads == 2  # pulse on at t = 0, off after pulse_ms
    assert warp_sim.downloads == len(t_ref)


@pytest.mark.parametrize("device", warp_devices())
def test_same_seed_same_voltage_and_scar_stays_at_rest(device: str) -> None:
    """Drawn protocol, ±20 % heterogeneity, 20 % scar: two Warp runs agree bit for bit on
    CPU (within DV_TOL elsewhere), match the NumPy run, and scar never leaves rest."""
    config = EPConfig(
        model="AP", protocol="S1", d_iso=0.2, duration=60.0, dt_save=2.0, seed=3, xi_h=0.2,
        p_scar=0.2,
    )  # fmt: skip
    runs = []
    for _ in range(2):
        sim = WarpEPSimulation(X, np.ones(N), FIBRES, 1.0, config, device=device)
        runs.append(_record(sim)[2])
    if device == "cpu":
        assert np.array_equal(runs[0], runs[1])
    else:
        assert np.abs(runs[0] - runs[1]).max() < DV_TOL
    reference = _record(EPSimulation(X, np.ones(N), FIBRES, 1.0, config))[2]
    assert np.abs(runs[0] - reference).max() < DV_TOL
    scar = ~sim.setup.excitable
    assert scar.sum() > 0.15 * N
    assert np.all(runs[0][:, scar] == 0.0)
    assert runs[0][:, ~scar].max() > 0.9  # tissue around the scar fired
    # scar holds the exact rest state on the device, every variable
    state = sim._state.numpy()
    rest = sim.setup.model.rest_state().astype(np.float32)
    assert np.array_equal(state[:, scar], np.repeat(rest[:, None], scar.sum(), axis=1))


@pytest.mark.parametrize("device", warp_devices())
def test_s1s2_restarts_like_numpy(device: str) -> None:
    """S1S2 on a slab too small for reentry: excitation ceases after S2, so the run restarts.
    Both paths end the same way (same error, or same restarts and firing times), observe the
    same frames (t restarting at 0 at the same places) within DV_TOL; once no pulse is
    pending the Warp path checks for cessation on the device, not by downloading v."""
    config = EPConfig(
        model="AP", protocol="S1S2", d_iso=0.1, d_ratio=3.0, duration=600.0, dt_save=5.0,
        seed=1, s2_radius=4.0, n_s2=1, max_restarts=1,
    )  # fmt: skip
    seen = []
    for sim in (
        EPSimulation(X, np.ones(N), FIBRES, 1.0, config),
        WarpEPSimulation(X, np.ones(N), FIBRES, 1.0, config, device=device),
    ):
        ts: list[float] = []
        vs: list[np.ndarray] = []
        try:
            result = sim.run([lambda t, v, ts=ts, vs=vs: (ts.append(t), vs.append(v.copy()))])
            outcome: object = (result.restarts, result.steps, result.protocol)
        except Mech2epError as error:
            outcome = str(error)
        seen.append((outcome, ts, np.stack(vs)))
    (end_ref, t_ref, v_ref), (end_warp, t_warp, v_warp) = seen
    assert end_warp == end_ref
    assert t_warp == t_ref
    assert t_ref.count(0.0) >= 2, "the scenario should restart at least once"
    assert np.abs(v_warp - v_ref).max() < DV_TOL
    assert isinstance(sim, WarpEPSimulation)  # its last attempt:
    assert sim.device_checks > 10  # no pulse pending, cessation checked on the device
    assert sim.downloads < round(max(t_ref) / sim.dt)  # so not every step downloaded

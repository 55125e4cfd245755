"""Ionic models: single cells against an independent stiff ODE solve, time-step convergence,
gate scaling, the voltage map, Warp against NumPy on every device, and bad input.

Protocol for every single-cell number here: a resting cell, the model's default stimulus
(amplitude A in u/ms for D ms) switched on at t = 0, no other input. APD90 is the time between
the upward and the downward crossing of u_rest + 0.1 (u_max − u_rest), linearly interpolated.

The reference is written below from the equations in docs/models.md, independently of
``mech2ep.sim.ionic``: scalar right-hand sides solved with SciPy's LSODA (rtol 1e-8, atol 1e-10)
piecewise — stimulus on over [0, D], off after, and a new piece at every threshold crossing —
and sampled every 2 µs.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from conftest import warp_devices
from mech2ep.errors import Mech2epError
from mech2ep.sim.ionic import MODELS, IonicModel, get_model

T_END = 400.0  # ms: every model here has repolarised (APD90 < 300 ms) by then
T_REST = 1000.0  # ms of unstimulated running for the fixed-point check
SAMPLE = 0.002  # ms between reference samples

# ---------------------------------------------------------------------------------------------
# Independent reference: docs/models.md's equations, scalar, in ms (AP rescaled by 12.9 ms/unit).
# Each Heaviside H(u − θ) is a fixed branch flag ``above[i]`` within a piece of the solve; the
# solver stops at every crossing of a threshold (a terminal event), flips that flag and goes
# on, so LSODA only ever sees smooth right-hand sides (H(0) = 1: crossing up switches on).
# ---------------------------------------------------------------------------------------------

Flags = tuple[bool, ...]


def _half_tanh(x: float) -> float:
    return 0.5 * (1.0 + math.tanh(x))


def _rhs_ap(t: float, y: NDArray[np.float64], stim: float, above: Flags) -> list[float]:
    u, v = y
    a, b, k, mu1, mu2, eps = 0.2, 0.2, 8.0, 0.2, 0.3, 0.002
    du = -k * u * (u - a) * (u - 1.0) - u * v
    dv = (eps + mu1 * v / (u + mu2)) * (-v - k * u * (u - b - 1.0))
    return [du / 12.9 + stim, dv / 12.9]


def _rhs_fk(t: float, y: NDArray[np.float64], stim: float, above: Flags) -> list[float]:
    u, v, w = y
    tvp, tv1m, tv2m, twp, twm = 10.0, 18.2, 18.2, 1020.0, 80.0
    td, t0, tr, tsi, k, uc, ucsi = 1.0 / 5.8, 12.5, 130.0, 127.0, 10.0, 0.13, 0.85
    p, q = float(above[0]), float(above[1])  # H(u − u_c), H(u − u_v)
    j_fi = -(v / td) * p * (1.0 - u) * (u - uc)
    j_so = u * (1.0 - p) / t0 + p / tr
    j_si = -w * (1.0 + math.tanh(k * (u - ucsi))) / (2.0 * tsi)
    tvm = q * tv1m + (1.0 - q) * tv2m
    dv = (1.0 - p) * (1.0 - v) / tvm - p * v / tvp
    dw = (1.0 - p) * (1.0 - w) / twm - p * w / twp
    return [-(j_fi + j_so + j_si) + stim, dv, dw]


def _rhs_ms(t: float, y: NDArray[np.float64], stim: float, above: Flags) -> list[float]:
    u, h = y
    du = h * u * u * (1.0 - u) / 0.3 - u / 6.0
    dh = -h / 150.0 if above[0] else (1.0 - h) / 120.0  # u ≥ u_gate: closing
    return [du + stim, dh]


_BOCF = dict(  # TNNP set, docs/models.md (k_w⁻ = 65)
    uo=0.0, uu=1.58, thv=0.3, thw=0.015, thvm=0.015, tho=0.006, tv1m=60.0, tv2m=1150.0,
    tvp=1.4506, tw1m=70.0, tw2m=20.0, kwm=65.0, uwm=0.03, twp=280.0, tfi=0.11, to1=6.0,
    to2=6.0, tso1=43.0, tso2=0.2, kso=2.0, uso=0.65, ts1=2.7342, ts2=3.0, ks=2.0994,
    us=0.9087, tsi=2.8723, twinf=0.07, wstar=0.94,
)  # fmt: skip


def _rhs_bocf(t: float, y: NDArray[np.float64], stim: float, above: Flags) -> list[float]:
    u, v, w, s = y
    c = _BOCF
    hv, hw, ho = float(above[0]), float(above[1]), float(above[2])
    hvm = hw  # θ_v⁻ = θ_w in this set: one threshold, one flag
    tvm = (1.0 - hvm) * c["tv1m"] + hvm * c["tv2m"]
    twm = c["tw1m"] + (c["tw2m"] - c["tw1m"]) * _half_tanh(c["kwm"] * (u - c["uwm"]))
    tso = c["tso1"] + (c["tso2"] - c["tso1"]) * _half_tanh(c["kso"] * (u - c["uso"]))
    ts = (1.0 - hw) * c["ts1"] + hw * c["ts2"]
    to = (1.0 - ho) * c["to1"] + ho * c["to2"]
    vinf = 1.0 - hvm
    winf = (1.0 - ho) * (1.0 - u / c["twinf"]) + ho * c["wstar"]
    j_fi = -v * hv * (u - c["thv"]) * (c["uu"] - u) / c["tfi"]
    j_so = (u - c["uo"]) * (1.0 - hw) / to + hw / tso
    j_si = -hw * w * s / c["tsi"]
    dv = (1.0 - hv) * (vinf - v) / tvm - hv * v / c["tvp"]
    dw = (1.0 - hw) * (winf - w) / twm - hw * w / c["twp"]
    ds = (_half_tanh(c["ks"] * (u - c["us"])) - s) / ts
    return [-(j_fi + j_so + j_si) + stim, dv, dw, ds]


assert _BOCF["thvm"] == _BOCF["thw"]

REFERENCE = {  # right-hand side, thresholds of its flags, resting state, excitation threshold
    "AP": (_rhs_ap, (), (0.0, 0.0), 0.2),
    "FK": (_rhs_fk, (0.13, 0.04), (0.0, 1.0, 1.0), 0.13),
    "MS": (_rhs_ms, (0.13,), (0.0, 1.0), (1.0 - math.sqrt(1.0 - 4.0 * 0.3 / 6.0)) / 2.0),
    "BOCF": (
        _rhs_bocf,
        (_BOCF["thv"], _BOCF["thw"], _BOCF["tho"]),
        (0.0, 1.0, 1.0, _half_tanh(-_BOCF["ks"] * _BOCF["us"])),
        0.3,
    ),
}


class _Crossing:
    """Terminal solve_ivp event: u crosses ``threshold`` in ``direction`` (+1 up, −1 down)."""

    terminal = True

    def __init__(self, threshold: float, direction: float) -> None:
        self.threshold, self.direction = threshold, direction

    def __call__(self, t: float, y: NDArray[np.float64], *args: object) -> float:
        return float(y[0] - self.threshold)


def measure(t: NDArray[np.float64], u: NDArray[np.float64], u_rest: float) -> dict[str, float]:
    """Peak of u, APD90 (ms) and the largest du/dt between samples (u/ms) of one trace."""
    peak_index = int(np.argmax(u))
    peak = float(u[peak_index])
    level = u_rest + 0.1 * (peak - u_rest)
    up = int(np.argmax(u >= level))
    down = peak_index + int(np.argmax(u[peak_index:] < level))
    assert up > 0 and down > peak_index, "trace does not cross the APD90 level twice"
    t_up = t[up - 1] + (level - u[up - 1]) / (u[up] - u[up - 1]) * (t[up] - t[up - 1])
    t_down = t[down - 1] + (u[down - 1] - level) / (u[down - 1] - u[down]) * (t[down] - t[down - 1])
    vmax = float(np.max(np.diff(u) / np.diff(t)))
    return {"peak": peak, "apd90": float(t_down - t_up), "vmax": vmax}


@cache
def reference(name: str, amplitude: float, duration: float) -> dict[str, float]:
    """Peak, APD90 and vmax of the piecewise LSODA solution of docs/models.md's equations."""
    rhs, thresholds, y0, _ = REFERENCE[name]
    y = np.array(y0, dtype=float)
    above = [bool(y[0] >= th) for th in thresholds]
    t_grid = np.arange(0.0, T_END + SAMPLE / 2, SAMPLE)
    u_grid = np.full_like(t_grid, np.nan)
    pieces = 0
    for t, t_stop, stim in ((0.0, duration, amplitude), (duration, T_END, 0.0)):
        while t < t_stop:
            events = [
                _Crossing(th, -1.0 if up else 1.0) for th, up in zip(thresholds, above, strict=True)
            ]
            sol = solve_ivp(
                rhs, (t, t_stop), y, method="LSODA", rtol=1e-8, atol=1e-10, max_step=0.5,
                args=(stim, tuple(above)), events=events or None, dense_output=True,
            )  # fmt: skip
            assert sol.success, sol.message
            inside = (t_grid >= t) & (t_grid <= sol.t[-1])
            u_grid[inside] = sol.sol(t_grid[inside])[0]
            t, y = float(sol.t[-1]), sol.y[:, -1]
            for i, hits in enumerate(sol.t_events or []):
                if len(hits):
                    above[i] = not above[i]
            pieces += 1
            assert pieces < 200, "reference solve does not get past a threshold"
    assert not np.isnan(u_grid).any()
    return measure(t_grid, u_grid, y0[0])


# ---------------------------------------------------------------------------------------------
# The code under test, driven by one explicit time loop.
# ---------------------------------------------------------------------------------------------


def simulate(
    model: IonicModel, dt: float, t_end: float, stim_factor: list[float], gate_scale: list[float]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Cells from rest, cell j stimulated by stim_factor[j] × the default pulse from t = 0.

    Returns the times (steps + 1,) and every state (steps + 1, n_states, n_cells).
    """
    amplitude, duration = model.stimulus
    state = model.initial_state(len(stim_factor))
    pulse = amplitude * np.asarray(stim_factor, dtype=float)
    off = np.zeros_like(pulse)
    scale = np.asarray(gate_scale, dtype=float)
    steps = round(t_end / dt)
    states = np.empty((steps + 1, *state.shape))
    states[0] = state
    for k in range(steps):
        model.react(state, dt, pulse if (k + 0.5) * dt < duration else off, scale)
        states[k + 1] = state
    return dt * np.arange(steps + 1), states


# Columns of the shared run at max_dt: (stimulus factor, gate_scale).
COLUMNS = {"ap": (1.0, 1.0), "slow": (1.0, 0.7), "fast": (1.0, 1.3), "rest": (0.0, 1.0),
           "weak": (0.2, 1.0)}  # fmt: skip


@cache
def shared_run(name: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One run per model at its max_dt over T_REST, one cell per entry of COLUMNS."""
    model = get_model(name)
    factors, scales = zip(*COLUMNS.values(), strict=True)
    return simulate(model, model.max_dt, T_REST, list(factors), list(scales))


def column(name: str, key: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Times and u of one column of the shared run, up to T_END."""
    t, states = shared_run(name)
    keep = t <= T_END + 1e-9
    return t[keep], states[keep, 0, list(COLUMNS).index(key)]


@cache
def apd90_at(name: str, dt: float) -> float:
    """APD90 of the default protocol stepped at dt (the shared run where dt = max_dt)."""
    model = get_model(name)
    u_rest = float(model.rest_state()[0])
    if dt == model.max_dt:
        return measure(*column(name, "ap"), u_rest)["apd90"]
    t, states = simulate(model, dt, T_END, [1.0], [1.0])
    return measure(t, states[:, 0, 0], u_rest)["apd90"]


RANGES = {  # physiological ranges of each state variable
    "AP": [(0.0, 1.0), (0.0, 2.5)],
    "FK": [(0.0, 1.0), (0.0, 1.0), (0.0, 1.0)],
    "MS": [(0.0, 1.0), (0.0, 1.0)],
    "BOCF": [(0.0, 1.55), (0.0, 1.0), (0.0, 1.0), (0.0, 1.0)],
}


def random_states(name: str, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """Seeded random states in RANGES, rounded to float32 so both paths see the same input.

    Half the cells have u in [0, 0.05], where the low thresholds (θ_o, θ_w, u_v, …) lie.
    """
    rows = [rng.uniform(lo, hi, n) for lo, hi in RANGES[name]]
    rows[0][: n // 2] = rng.uniform(0.0, 0.05, n // 2)
    return np.array(rows).astype(np.float32).astype(np.float64)


# ---------------------------------------------------------------------------------------------
# Single cells
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", MODELS)
def test_resting_state_is_the_reference_rest(name: str) -> None:
    """The model's rest equals the reference's (FK: u* ≈ 4e-9 instead of 0, the exact root)."""
    model = get_model(name)
    np.testing.assert_allclose(model.rest_state(), REFERENCE[name][2], rtol=0, atol=1e-8)
    assert model.initial_state(3).shape == (model.n_states, 3)
    assert model.state_names[0] == "u"


@pytest.mark.parametrize("name", MODELS)
def test_resting_state_is_a_fixed_point(name: str) -> None:
    """1000 ms without stimulus at max_dt: every state variable stays within 1e-9."""
    model = get_model(name)
    t, states = shared_run(name)
    assert t[-1] == pytest.approx(T_REST)
    rest = states[:, :, list(COLUMNS).index("rest")]
    assert np.abs(rest - model.rest_state()).max() < 1e-9


@pytest.mark.parametrize("name", MODELS)
def test_rates_match_the_reference_equations(name: str) -> None:
    """(react(x, δ) − x)/δ with δ = 1e-6 ms equals the reference right-hand side at 2000 random
    states, random stimuli and gate scales (gate rates × gate_scale), to rtol 1e-5.

    This probes every term, including those a single beat from rest never reaches (recovery
    time constants, the low thresholds); Rush–Larsen differs from the derivative by O(δ/τ).
    """
    rng = np.random.default_rng(11)
    model = get_model(name)
    rhs, thresholds, _, _ = REFERENCE[name]
    n, delta = 2000, 1e-6
    state = random_states(name, n, rng)
    stim = rng.uniform(0.0, 0.5, n)
    scale = rng.uniform(0.7, 1.3, n)
    stepped = state.copy()
    model.react(stepped, delta, stim, scale)
    rate = (stepped - state) / delta
    expected = np.empty_like(state)
    for j in range(n):
        above = tuple(bool(state[0, j] >= th) for th in thresholds)
        expected[:, j] = rhs(0.0, state[:, j], stim[j], above)
    expected[1:] *= scale  # gate_scale multiplies every gate's rate, not u's
    np.testing.assert_allclose(rate, expected, rtol=1e-5, atol=1e-8)


@pytest.mark.parametrize("name", MODELS)
def test_default_stimulus_excites_and_a_fifth_of_it_does_not(name: str) -> None:
    """The default pulse triggers an action potential; 0.2× of it stays below threshold."""
    threshold = REFERENCE[name][3]
    assert column(name, "ap")[1].max() > 0.9 * get_model(name).u_peak
    assert column(name, "weak")[1].max() < threshold


@pytest.mark.parametrize("name", MODELS)
def test_single_cell_matches_reference(name: str) -> None:
    """Peak and APD90 at max_dt within 1 % of the LSODA reference; upstroke velocity within 2 %.

    1 % and 2 % are the criteria max_dt was chosen by (the measured errors are in
    docs/ionic.md). AP's upstroke velocity is the stimulus's, so it is not compared.
    """
    model = get_model(name)
    ref = reference(name, *model.stimulus)
    got = measure(*column(name, "ap"), float(model.rest_state()[0]))
    assert got["peak"] == pytest.approx(ref["peak"], rel=0.01)
    assert got["apd90"] == pytest.approx(ref["apd90"], rel=0.01)
    if name != "AP":
        assert got["vmax"] == pytest.approx(ref["vmax"], rel=0.02)


@pytest.mark.parametrize("name", MODELS)
def test_apd90_converges_as_dt_halves(name: str) -> None:
    """APD90 at max_dt, max_dt/2, max_dt/4: successive differences and the error shrink."""
    model = get_model(name)
    apd = [apd90_at(name, model.max_dt / 2**j) for j in range(3)]
    ref = reference(name, *model.stimulus)["apd90"]
    assert abs(apd[2] - apd[1]) < abs(apd[1] - apd[0])
    assert abs(apd[2] - ref) < abs(apd[0] - ref)
    assert abs(apd[2] - ref) < 0.002 * ref


@pytest.mark.parametrize("name", MODELS)
def test_gate_scale_shortens_the_action_potential(name: str) -> None:
    """Faster gates (gate_scale 1.3) repolarise sooner than slower ones (0.7), by > 10 %."""
    u_rest = float(get_model(name).rest_state()[0])
    apd = {key: measure(*column(name, key), u_rest)["apd90"] for key in ("slow", "ap", "fast")}
    assert apd["fast"] < apd["ap"] < apd["slow"]
    assert apd["slow"] > 1.1 * apd["fast"]


GATE_TIMES = {  # parameters whose rate gate_scale multiplies: time constants (÷) or rates (×)
    "AP": ({}, {"eps", "mu1"}),
    "FK": ({"tau_v_plus", "tau_v1_minus", "tau_v2_minus", "tau_w_plus", "tau_w_minus"}, {}),
    "MS": ({"tau_open", "tau_close"}, {}),
    "BOCF": (
        {"tau_v1_minus", "tau_v2_minus", "tau_v_plus", "tau_w1_minus", "tau_w2_minus",
         "tau_w_plus", "tau_s1", "tau_s2"},
        {},
    ),
}  # fmt: skip


@pytest.mark.parametrize("name", MODELS)
def test_gate_scale_equals_rescaled_gate_time_constants(name: str) -> None:
    """gate_scale g is the same step as every gate time constant divided by g (u untouched)."""
    rng = np.random.default_rng(7)
    model = get_model(name)
    state = random_states(name, 200, rng)
    g = 1.25
    times, rates = GATE_TIMES[name]
    defaults = model.params
    scaled = get_model(
        name,
        **{k: getattr(defaults, k) / g for k in times},
        **{k: getattr(defaults, k) * g for k in rates},
    )
    stim = rng.uniform(0.0, 0.5, 200)
    a, b = state.copy(), state.copy()
    model.react(a, model.max_dt, stim, np.full(200, g))
    scaled.react(b, model.max_dt, stim, np.ones(200))
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)
    unscaled = state.copy()
    model.react(unscaled, model.max_dt, stim, np.ones(200))
    np.testing.assert_array_equal(a[0], unscaled[0])  # u's step uses the old gates only
    assert np.abs(a[1:] - unscaled[1:]).max() > 1e-6


@pytest.mark.parametrize("name", MODELS)
def test_voltage_maps_rest_to_zero_and_peak_to_one(name: str) -> None:
    """voltage(rest) = 0; voltage at the reference's peak and at the simulated peak ≈ 1 (±0.05)."""
    model = get_model(name)
    rest = model.initial_state(1)
    assert model.voltage(rest)[0] == pytest.approx(0.0, abs=1e-12)
    peak = rest.copy()
    for u in (reference(name, *model.stimulus)["peak"], column(name, "ap")[1].max()):
        peak[0] = u
        assert model.voltage(peak)[0] == pytest.approx(1.0, abs=0.05)


def test_ap_time_scale() -> None:
    """AP's reaction is per ms: one step of dt ms is dt/12.9 model units (subthreshold decay)."""
    model = get_model("AP")
    assert model.time_scale_ms == 12.9
    state = np.array([[0.01], [0.0]])
    model.react(state, 1.0, np.zeros(1), np.ones(1))
    du_model = -8.0 * 0.01 * (0.01 - 0.2) * (0.01 - 1.0)  # per model unit at u = 0.01
    assert state[0, 0] == pytest.approx(0.01 + du_model / 12.9, rel=1e-12)


# ---------------------------------------------------------------------------------------------
# Warp against NumPy, on every device
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("device", warp_devices())
@pytest.mark.parametrize("name", MODELS)
def test_warp_step_matches_numpy(name: str, device: str) -> None:
    """One step at max_dt on 4096 random cells: float32 Warp = float64 NumPy (rtol 1e-4)."""
    from mech2ep.sim._warp import warp

    wp = warp()
    rng = np.random.default_rng(2024)
    model = get_model(name)
    n = 4096
    state = random_states(name, n, rng)
    stim = rng.uniform(0.0, 0.5, n).astype(np.float32)
    scale = rng.uniform(0.7, 1.3, n).astype(np.float32)
    state_wp = wp.array(state.astype(np.float32), dtype=wp.float32, device=device)
    model.react_warp(
        state_wp,
        model.max_dt,
        wp.array(stim, dtype=wp.float32, device=device),
        wp.array(scale, dtype=wp.float32, device=device),
    )
    expected = state.copy()
    model.react(expected, model.max_dt, stim.astype(np.float64), scale.astype(np.float64))
    np.testing.assert_allclose(state_wp.numpy(), expected, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("device", warp_devices())
@pytest.mark.parametrize("name", MODELS)
def test_warp_trace_matches_numpy(name: str, device: str) -> None:
    """200 ms of the default protocol (gate_scale 1, 0.7, 1.3) at max_dt: |Δstate| < 1e-3."""
    from mech2ep.sim._warp import warp

    wp = warp()
    model = get_model(name)
    amplitude, duration = model.stimulus
    keys = ("ap", "slow", "fast")
    scale = np.array([COLUMNS[k][1] for k in keys], dtype=np.float32)
    state = wp.array(model.initial_state(3).astype(np.float32), dtype=wp.float32, device=device)
    pulse = wp.array(np.full(3, amplitude, np.float32), dtype=wp.float32, device=device)
    off = wp.zeros(3, dtype=wp.float32, device=device)
    gates = wp.array(scale, dtype=wp.float32, device=device)
    _, states = shared_run(name)
    steps = round(200.0 / model.max_dt)
    cols = [list(COLUMNS).index(k) for k in keys]
    worst = 0.0
    for k in range(steps):
        model.react_warp(state, model.max_dt, pulse if (k + 0.5) * model.max_dt < duration else off,
                         gates)  # fmt: skip
        if (k + 1) % 10 == 0 or k + 1 == steps:
            worst = max(worst, float(np.abs(state.numpy() - states[k + 1][:, cols]).max()))
    assert worst < 1e-3


# ---------------------------------------------------------------------------------------------
# Names, parameters and bad input
# ---------------------------------------------------------------------------------------------


def test_get_model_names_and_attributes() -> None:
    """Every name (any case) gives its model with positive max_dt, a stimulus and a time scale."""
    assert MODELS == ("AP", "FK", "MS", "BOCF")
    for name in MODELS:
        model = get_model(name.lower())
        assert model.name == name
        assert model.max_dt > 0 and model.stimulus[0] > 0 and model.stimulus[1] > 0
        assert model.time_scale_ms == (12.9 if name == "AP" else 1.0)
    assert get_model("ms", tau_close=120.0).params.tau_close == 120.0


def test_unknown_model_name() -> None:
    with pytest.raises(
        Mech2epError, match=r"^unknown ionic model 'XY' \(choose AP, FK, MS, BOCF\)$"
    ):
        get_model("XY")


@pytest.mark.parametrize(
    ("name", "override", "words"),
    [
        ("MS", {"tau_close": -150.0}, "MS parameter tau_close must be positive"),
        ("FK", {"tau_d": 0.0}, "FK parameter tau_d must be positive"),
        ("BOCF", {"tau_fi": -0.11}, "BOCF parameter tau_fi must be positive"),
        ("AP", {"eps": -0.002}, "AP parameter eps must be positive"),
        ("AP", {"a": 0.7}, "AP parameter a must lie in"),
        ("MS", {"tau_in": 2.0}, "need 4 tau_in < tau_out"),
        ("FK", {"tau_x": 1.0}, "unknown parameter 'tau_x' for ionic model FK"),
        ("FK", {"k": float("nan")}, "FK parameter k must be finite"),
    ],
)
def test_bad_parameters(name: str, override: dict[str, float], words: str) -> None:
    with pytest.raises(Mech2epError, match=words) as err:
        get_model(name, **override)
    assert "\n" not in str(err.value)


def test_bad_step_input() -> None:
    model = get_model("FK")
    with pytest.raises(Mech2epError, match=r"state must have shape \(3, n\)"):
        model.react(np.zeros((2, 4)), 0.05, np.zeros(4), np.ones(4))
    with pytest.raises(Mech2epError, match="stimulus must have shape"):
        model.react(model.initial_state(4), 0.05, np.zeros(3), np.ones(4))
    with pytest.raises(Mech2epError, match="dt must be > 0"):
        model.react(model.initial_state(4), -0.05, np.zeros(4), np.ones(4))

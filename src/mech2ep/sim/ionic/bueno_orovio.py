"""Bueno-Orovio–Cherry–Fenton minimal model: the equations once in NumPy and once in Warp.

Time in ms; H(x) = 1 for x ≥ 0; H_v = H(u − θ_v), H_w = H(u − θ_w), H_o = H(u − θ_o):

    J_fi = −v H_v (u − θ_v)(u_u − u)/τ_fi
    J_so = (u − u_o)(1 − H_w)/τ_o + H_w/τ_so,   J_si = −H_w w s/τ_si
    du/dt = −(J_fi + J_so + J_si)
    dv/dt = (1 − H_v)(v_∞ − v)/τ_v⁻ − H_v v/τ_v⁺
    dw/dt = (1 − H_w)(w_∞ − w)/τ_w⁻ − H_w w/τ_w⁺
    ds/dt = ((1 + tanh(k_s (u − u_s)))/2 − s)/τ_s
    τ_v⁻ = τ_v1⁻ below θ_v⁻, τ_v2⁻ above
    τ_w⁻ = τ_w1⁻ + (τ_w2⁻ − τ_w1⁻)(1 + tanh(k_w⁻(u − u_w⁻)))/2
    τ_so = τ_so1 + (τ_so2 − τ_so1)(1 + tanh(k_so(u − u_so)))/2
    τ_s = τ_s1 below θ_w, τ_s2 above;  τ_o = τ_o1 below θ_o, τ_o2 above
    v_∞ = 1 below θ_v⁻, 0 above;  w_∞ = 1 − u/τ_w∞ below θ_o, w_∞* above
"""
# Warp kernels need real (not postponed) annotations: no ``from __future__ import annotations``.

import math
from dataclasses import dataclass, field
from functools import cache, lru_cache
from typing import Any, ClassVar

import numpy as np

from mech2ep.errors import Mech2epError
from mech2ep.sim.ionic._base import (
    FloatArray,
    IonicModel,
    ModelParams,
    logistic,
    require,
    rush_larsen,
)


@dataclass(frozen=True)
class BOCFParams(ModelParams):
    """BOCF minimal-model parameters: the TNNP (epicardial) fit, paper Table 1, k_w⁻ = 65.

    Attributes
    ----------
    u_o, u_u : resting and fast-current reversal values of u (dimensionless).
    theta_v, theta_w, theta_v_minus, theta_o : thresholds θ_v, θ_w, θ_v⁻, θ_o (of u).
    tau_v1_minus, tau_v2_minus, tau_v_plus : fast gate v opening (below/above θ_v⁻) and
        closing times (ms).
    tau_w1_minus, tau_w2_minus, k_w_minus, u_w_minus : slow gate w opening time, a tanh blend
        between τ_w1⁻ and τ_w2⁻ of steepness k_w⁻ (per unit u) centred at u_w⁻.
    tau_w_plus : w closing time (ms).
    tau_fi : fast inward current time (ms).
    tau_o1, tau_o2 : outward current time below/above θ_o (ms).
    tau_so1, tau_so2, k_so, u_so : slow outward current time, tanh blend (ms, per u, u).
    tau_s1, tau_s2, k_s, u_s : gate s time below/above θ_w (ms); s_∞ steepness and centre.
    tau_si : slow inward current time (ms).
    tau_w_inf : slope scale of w_∞ below θ_o (dimensionless u).
    w_inf_star : w_∞ above θ_o.

    References
    ----------
    Bueno-Orovio, A., Cherry, E. M. & Fenton, F. H. (2008). Minimal model for human
    ventricular action potentials in tissue. Journal of Theoretical Biology 253(3), 544–560.
    doi:10.1016/j.jtbi.2008.03.029
    """

    u_o: float = 0.0
    u_u: float = 1.58
    theta_v: float = 0.3
    theta_w: float = 0.015
    theta_v_minus: float = 0.015
    theta_o: float = 0.006
    tau_v1_minus: float = 60.0
    tau_v2_minus: float = 1150.0
    tau_v_plus: float = 1.4506
    tau_w1_minus: float = 70.0
    tau_w2_minus: float = 20.0
    k_w_minus: float = 65.0
    u_w_minus: float = 0.03
    tau_w_plus: float = 280.0
    tau_fi: float = 0.11
    tau_o1: float = 6.0
    tau_o2: float = 6.0
    tau_so1: float = 43.0
    tau_so2: float = 0.2
    k_so: float = 2.0
    u_so: float = 0.65
    tau_s1: float = 2.7342
    tau_s2: float = 3.0
    k_s: float = 2.0994
    u_s: float = 0.9087
    tau_si: float = 2.8723
    tau_w_inf: float = 0.07
    w_inf_star: float = 0.94

    model: ClassVar[str] = "BOCF"
    positive: ClassVar[tuple[str, ...]] = (
        "tau_v1_minus",
        "tau_v2_minus",
        "tau_v_plus",
        "tau_w1_minus",
        "tau_w2_minus",
        "tau_w_plus",
        "tau_fi",
        "tau_o1",
        "tau_o2",
        "tau_so1",
        "tau_so2",
        "tau_s1",
        "tau_s2",
        "tau_si",
        "tau_w_inf",
    )

    def check(self) -> None:
        """u_o = 0 at rest (the stored voltage's origin) below every threshold; u_u > θ_v."""
        require(self.u_o == 0.0, f"BOCF parameter u_o must be 0 (got {self.u_o})")
        for name in ("theta_v", "theta_w", "theta_v_minus", "theta_o"):
            require(
                getattr(self, name) > 0.0,
                f"BOCF parameter {name} must be > 0 (got {getattr(self, name)})",
            )
        require(
            self.u_u > self.theta_v,
            f"BOCF parameter u_u must exceed theta_v (got {self.u_u})",
        )


@dataclass(frozen=True)
class BuenoOrovioCherryFenton(IonicModel[BOCFParams]):
    """BOCF minimal model; state (u, v, w, s).

    Rest: (0, 1, 1, s_∞(0)) with s_∞(0) = (1 + tanh(−k_s u_s))/2 ≈ 0.022 — s relaxes there
    from the customary 0 without affecting u (J_si is off below θ_w), so this is the exact
    fixed point. Time stepping: explicit Euler for u, Rush–Larsen for v, w and s (each linear
    in itself with u frozen over the step). ``gate_scale`` multiplies dv/dt, dw/dt, ds/dt.
    Voltage = u/u_peak, u_peak the peak of a resting cell under the default stimulus (≈ 1.49,
    computed once per parameter set): the upstroke stops where v inactivates, well below
    u_u = 1.58, so no root gives the peak. max_dt = 0.05 ms: the largest step that meets the
    single-cell criteria of ``IonicModel.max_dt`` (errors in docs/ionic.md) and stays below
    half the Euler limit on u, 2τ_fi/(u_u − θ_v) ≈ 0.17 ms. Equations and the k_w⁻ = 65 the
    paper's table omits: docs/models.md.

    References
    ----------
    Bueno-Orovio, A., Cherry, E. M. & Fenton, F. H. (2008). Minimal model for human
    ventricular action potentials in tissue. Journal of Theoretical Biology 253(3), 544–560.
    doi:10.1016/j.jtbi.2008.03.029
    """

    params: BOCFParams = field(default_factory=BOCFParams)
    name: ClassVar[str] = "BOCF"
    state_names: ClassVar[tuple[str, ...]] = ("u", "v", "w", "s")
    max_dt: ClassVar[float] = 0.05
    stimulus: ClassVar[tuple[float, float]] = (0.6, 1.0)

    def rest_state(self) -> FloatArray:
        """(0, 1, 1, s_∞(0))."""
        p = self.params
        return np.array([0.0, 1.0, 1.0, 1.0 / (1.0 + math.exp(2.0 * p.k_s * p.u_s))])

    @property
    def u_peak(self) -> float:
        """Peak u of a resting cell under the default stimulus, stepped at max_dt/4 (≈ 1.49)."""
        return _upstroke_peak(self)

    def _react(
        self, state: FloatArray, dt: float, stimulus: FloatArray, gate_scale: FloatArray
    ) -> None:
        p = self.params
        u, v, w, s = state[0].copy(), state[1].copy(), state[2].copy(), state[3]
        h_v = u >= p.theta_v
        h_w = u >= p.theta_w
        h_o = u >= p.theta_o
        below_vm = u < p.theta_v_minus
        tau_o = np.where(h_o, p.tau_o2, p.tau_o1)
        tau_so = p.tau_so1 + (p.tau_so2 - p.tau_so1) * logistic(p.k_so * (u - p.u_so))
        j_fi = np.where(h_v, -v * (u - p.theta_v) * (p.u_u - u) / p.tau_fi, 0.0)
        j_so = np.where(h_w, 1.0 / tau_so, (u - p.u_o) / tau_o)
        j_si = np.where(h_w, -w * s / p.tau_si, 0.0)
        # v: relaxes to v_∞ below θ_v at 1/τ_v⁻, closes to 0 above at 1/τ_v⁺
        tau_v_minus = np.where(below_vm, p.tau_v1_minus, p.tau_v2_minus)
        v_target = np.where(h_v, 0.0, np.where(below_vm, 1.0, 0.0))
        v_rate = np.where(h_v, 1.0 / p.tau_v_plus, 1.0 / tau_v_minus)
        # w: relaxes to w_∞ below θ_w at 1/τ_w⁻(u), closes to 0 above at 1/τ_w⁺
        tau_w_minus = p.tau_w1_minus + (p.tau_w2_minus - p.tau_w1_minus) * logistic(
            p.k_w_minus * (u - p.u_w_minus)
        )
        w_inf = np.where(h_o, p.w_inf_star, 1.0 - u / p.tau_w_inf)
        w_target = np.where(h_w, 0.0, w_inf)
        w_rate = np.where(h_w, 1.0 / p.tau_w_plus, 1.0 / tau_w_minus)
        # s: relaxes to s_∞(u) at 1/τ_s
        s_target = logistic(p.k_s * (u - p.u_s))
        s_rate = 1.0 / np.where(h_w, p.tau_s2, p.tau_s1)
        state[0] = u + dt * (stimulus - (j_fi + j_so + j_si))
        state[1] = rush_larsen(v, v_target, v_rate, dt, gate_scale)
        state[2] = rush_larsen(w, w_target, w_rate, dt, gate_scale)
        state[3] = rush_larsen(s, s_target, s_rate, dt, gate_scale)

    @staticmethod
    def warp_kernel() -> tuple[Any, Any]:
        return _build_warp()


@lru_cache(maxsize=16)
def _upstroke_peak(model: BuenoOrovioCherryFenton) -> float:
    """Peak of u after the default stimulus from rest (NumPy path, dt = max_dt/4)."""
    dt = model.max_dt / 4.0
    amplitude, duration = model.stimulus
    state = model.initial_state(1)
    on, off, one = np.full(1, amplitude), np.zeros(1), np.ones(1)
    peak = 0.0
    for step in range(round(50.0 / dt)):  # the peak comes within a few ms
        model.react(state, dt, on if (step + 0.5) * dt < duration else off, one)
        u = float(state[0, 0])
        if u < peak and peak > model.params.theta_v:
            return peak
        peak = max(peak, u)
    raise Mech2epError("BOCF parameters: a resting cell does not excite under the default stimulus")


@cache
def _build_warp() -> tuple[Any, Any]:
    from mech2ep.sim.ionic._wp import Array1, Array2, Float, wp

    @wp.struct
    class BOCFParamsWarp:
        u_o: Float
        u_u: Float
        theta_v: Float
        theta_w: Float
        theta_v_minus: Float
        theta_o: Float
        tau_v1_minus: Float
        tau_v2_minus: Float
        tau_v_plus: Float
        tau_w1_minus: Float
        tau_w2_minus: Float
        k_w_minus: Float
        u_w_minus: Float
        tau_w_plus: Float
        tau_fi: Float
        tau_o1: Float
        tau_o2: Float
        tau_so1: Float
        tau_so2: Float
        k_so: Float
        u_so: Float
        tau_s1: Float
        tau_s2: Float
        k_s: Float
        u_s: Float
        tau_si: Float
        tau_w_inf: Float
        w_inf_star: Float

    @wp.func
    def logistic(x: Float) -> Float:
        """(1 + tanh x)/2 = 1/(1 + e^(−2x))."""
        return 1.0 / (1.0 + wp.exp(-2.0 * x))

    @wp.func
    def relax(x: Float, target: Float, rate: Float, dt: Float) -> Float:
        """Rush–Larsen step of dx/dt = rate (target − x)."""
        return target + (x - target) * wp.exp(-rate * dt)

    @wp.kernel
    def bocf_react(
        state: Array2, dt: Float, stimulus: Array1, gate_scale: Array1, p: BOCFParamsWarp
    ) -> None:
        i = wp.tid()
        u = state[0, i]
        v = state[1, i]
        w = state[2, i]
        s = state[3, i]
        g = gate_scale[i]
        tau_so = p.tau_so1 + (p.tau_so2 - p.tau_so1) * logistic(p.k_so * (u - p.u_so))
        tau_w_minus = p.tau_w1_minus + (p.tau_w2_minus - p.tau_w1_minus) * logistic(
            p.k_w_minus * (u - p.u_w_minus)
        )
        tau_o = p.tau_o1
        if u >= p.theta_o:
            tau_o = p.tau_o2
        w_inf = 1.0 - u / p.tau_w_inf
        if u >= p.theta_o:
            w_inf = p.w_inf_star
        v_inf = wp.float32(1.0)
        tau_v_minus = p.tau_v1_minus
        if u >= p.theta_v_minus:
            v_inf = 0.0
            tau_v_minus = p.tau_v2_minus
        # below θ_w / θ_v: no fast or slow inward current, gates relax to their ∞ values
        j_fi = wp.float32(0.0)
        j_so = (u - p.u_o) / tau_o
        j_si = wp.float32(0.0)
        v_target = v_inf
        v_rate = 1.0 / tau_v_minus
        w_target = w_inf
        w_rate = 1.0 / tau_w_minus
        s_rate = 1.0 / p.tau_s1
        if u >= p.theta_w:
            j_so = 1.0 / tau_so
            j_si = -w * s / p.tau_si
            w_target = 0.0
            w_rate = 1.0 / p.tau_w_plus
            s_rate = 1.0 / p.tau_s2
        if u >= p.theta_v:
            j_fi = -v * (u - p.theta_v) * (p.u_u - u) / p.tau_fi
            v_target = 0.0
            v_rate = 1.0 / p.tau_v_plus
        state[0, i] = u + dt * (stimulus[i] - (j_fi + j_so + j_si))
        state[1, i] = relax(v, v_target, g * v_rate, dt)
        state[2, i] = relax(w, w_target, g * w_rate, dt)
        state[3, i] = relax(s, logistic(p.k_s * (u - p.u_s)), g * s_rate, dt)

    return bocf_react, BOCFParamsWarp

"""The monodomain electrophysiology time loop on particles (no mechanics).

One explicit loop — stimulate, react, diffuse, react, record — with Strang splitting:

    react ½dt → diffuse dt (Heun: u* = u + dt L u, u** = u* + dt L u*, u ← ½(u + u**)) → react ½dt

The reaction sub-steps never exceed the model's ``max_dt`` and the diffusion step never
exceeds the operator's stability bound. ``dt`` divides the save interval exactly, so frames
fall on multiples of ``dt_save``. Observers (callables) are the only way data leaves the
loop; :meth:`EPSimulation.run` writes no files.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError
from mech2ep.sim.diffusion import DiffusionOperator, diffusion_tensors
from mech2ep.sim.protocols import Protocol, make_protocol
from mech2ep.sim.schedule import FrameSchedule

Observer = Callable[[float, NDArray[np.float64]], None]


def every_step(observer: Any) -> bool:
    """Whether an observer asks to see every time step (``observer.every_step = True``, e.g.
    the mechanics, which advance with the voltage) rather than only the saved frames."""
    return bool(getattr(observer, "every_step", False))


#: Below this normalised voltage everywhere (and no pulse pending), excitation has ceased.
CEASED = 0.05


@dataclass(frozen=True)
class EPConfig:
    """Electrophysiology parameters of one simulation (units in brackets).

    Attributes
    ----------
    model : ionic model name: AP, FK, MS or BOCF
    protocol : "S1" (focal) or "S1S2" (reentry)
    d_iso : cross-fibre diffusivity [mm²/ms] (paper: 0.2–0.4 focal, 0.1 reentrant)
    d_ratio : fibre/cross-fibre diffusivity ratio (paper's D_ratio, 2–4)
    xi_h : heterogeneity strength (0–0.3)
    p_scar : scar volume fraction (0–0.2)
    duration : simulated time [ms]
    dt_save : interval between saved frames [ms]
    seed : seed of every random choice (heterogeneity, scar, stimulus sites, timing)
    stimulus_radius : S1 site radius [mm]
    s2_radius : S2 site radius [mm] (≥ 20 mm keeps the blocked S2 wave's ends apart)
    max_restarts : S1S2 restarts allowed when all excitation ceases early
    stimulus_scale : tissue pulses carry this many times the charge of the model's
        single-cell threshold pulse (amplitude and duration each × √scale), so that a small
        site still excites while diffusion drains it
    dt_max : cap on the time step [ms] (default: none; convergence studies fix it so that
        the time-step error does not change with dp)
    interval : S1 pacing interval [ms] (default: drawn from [500, 1300])
    n_s2 : number of S2 sites (default: 1 or 2, drawn)
    s2_repeats : pulses per S2 site, each in its own vulnerable window (several scroll waves)
    """

    model: str = "AP"
    protocol: str = "S1"
    d_iso: float = 0.2
    d_ratio: float = 3.0
    xi_h: float = 0.0
    p_scar: float = 0.0
    duration: float = 2600.0
    dt_save: float = 20.0
    seed: int = 0
    stimulus_radius: float = 3.0
    s2_radius: float = 20.0
    max_restarts: int = 20
    stimulus_scale: float = 3.0
    dt_max: float | None = None
    interval: float | None = None
    n_s2: int | None = None
    s2_repeats: int = 1

    def __post_init__(self) -> None:
        from mech2ep.sim.ionic import get_model

        get_model(self.model)  # an unknown name fails here, before any heavy work
        if self.protocol.upper().replace("-", "") not in ("S1", "S1S2"):
            raise Mech2epError(f"--protocol {self.protocol}: use S1 (focal) or S1S2 (reentry)")
        if not (np.isfinite(self.d_iso) and self.d_iso > 0):
            raise Mech2epError(f"--d-iso {self.d_iso}: D_iso must be a positive number of mm²/ms")
        if not (self.duration > 0 and self.dt_save > 0):
            raise Mech2epError("--duration and --dt-save must be positive (ms)")
        if not 0 <= self.p_scar <= 1:
            raise Mech2epError(f"--scar-fraction {self.p_scar}: must lie in [0, 1]")
        if self.xi_h < 0:
            raise Mech2epError(f"--heterogeneity {self.xi_h}: must be ≥ 0")


@dataclass
class EPResult:
    """What a run returns besides what its observers saw."""

    restarts: int
    steps: int
    dt: float
    protocol: dict[str, Any] = field(default_factory=dict)


class ActivationTimes:
    """Observer: the first time (ms) each particle's voltage rises through ``threshold``.

    Linear interpolation between observed frames; NaN where it never did. Resets when time
    restarts at 0.
    """

    def __init__(self, n: int, threshold: float = 0.5) -> None:
        self.threshold = threshold
        self.times = np.full(n, np.nan)
        self._t: float | None = None
        self._v: NDArray[np.float64] | None = None

    def __call__(self, t: float, v: NDArray[np.float64]) -> None:
        if t == 0.0:
            self.times[:] = np.nan
        elif self._v is not None and self._t is not None:
            up = np.isnan(self.times) & (self._v < self.threshold) & (v >= self.threshold)
            frac = (self.threshold - self._v[up]) / (v[up] - self._v[up])
            self.times[up] = self._t + frac * (t - self._t)
        self._t, self._v = t, v.copy()


class EPSimulation:
    """Monodomain EP on the particles of a heart, NumPy reference path (float64).

    Parameters
    ----------
    positions, volume, fiber : (N, 3) mm, (N,) mm³, (N, 3) unit — the reference configuration
    dp : particle spacing, mm
    config : the parameters
    protocol : a fixed stimulation protocol (e.g. a plane for conduction-velocity tests);
        default: drawn from ``config.protocol`` and the seed
    """

    def __init__(
        self,
        positions: NDArray[np.float64],
        volume: NDArray[np.float64],
        fiber: NDArray[np.float64],
        dp: float,
        config: EPConfig,
        protocol: Protocol | None = None,
    ) -> None:
        from mech2ep.sim.heterogeneity import make_heterogeneity
        from mech2ep.sim.ionic import get_model

        self.config = config
        self.model = get_model(config.model)
        self.rng = np.random.default_rng(config.seed)
        self.het = make_heterogeneity(
            positions, config.xi_h, config.p_scar, self.rng, volume=volume
        )
        self.excitable = ~self.het.scar
        tensors = diffusion_tensors(fiber, config.d_iso, config.d_ratio, self.het.diffusion_scale)
        self.operator = DiffusionOperator.build(positions, volume, dp, tensors, self.excitable)
        self.positions = positions
        cap = float("inf") if config.dt_max is None else config.dt_max
        limit = min(self.model.max_dt * 2, self.operator.stable_dt(), cap)
        self.dt = _step_size(config.dt_save, limit)
        amplitude, pulse = self.model.stimulus
        factor = math.sqrt(max(config.stimulus_scale, 1e-9))
        self.amplitude, self.pulse_ms = amplitude * factor, pulse * factor
        self.n = len(positions)
        self.fixed_protocol = protocol

    def _fresh(self) -> tuple[NDArray[np.float64], Protocol]:
        state = self.model.initial_state(self.n)
        if self.fixed_protocol is not None:
            return state, copy.deepcopy(self.fixed_protocol)
        protocol = make_protocol(
            self.config.protocol,
            self.positions,
            self.rng,
            max(self.pulse_ms, self.dt),
            excitable=self.excitable,
            radius=self.config.stimulus_radius,
            s2_radius=self.config.s2_radius,
            interval=self.config.interval,
            n_s2=self.config.n_s2,
            model=self.config.model,
            s2_repeats=self.config.s2_repeats,
        )
        return state, protocol

    def run(self, observers: list[Observer] | tuple[Observer, ...] = ()) -> EPResult:
        """Integrate to ``duration``; call each observer with (t, voltage) every ``dt_save``
        (every step for observers with ``every_step = True``), in the order given.

        For S1S2, if all excitation ceases before the end with no pulse pending, the run
        restarts from rest with fresh sites drawn from the rng (observers see time restart
        at 0; callers that record should reset on t = 0).
        """
        return run_with_restarts(self.config, self.dt, self._fresh, self._integrate, observers)

    def _integrate(
        self, state: NDArray[np.float64], protocol: Protocol, observers: Any
    ) -> int | None:
        """Steps taken, or None if excitation ceased early (S1S2 only)."""
        cfg = self.config
        schedule = FrameSchedule(cfg.duration, cfg.dt_save, self.dt)
        n_steps = schedule.n_steps
        stim = np.zeros(self.n)
        gate = self.het.gate_scale
        half = 0.5 * self.dt
        for step in range(n_steps + 1):
            t = step * self.dt
            v = self.model.voltage(state)
            v[~self.excitable] = 0.0
            frame = schedule.frame_at(step) is not None
            for observe in observers:
                if frame or every_step(observe):
                    observe(t, v)
            if step == n_steps:
                return n_steps
            if protocol.kind == "S1S2" and not protocol.pending() and v.max() < CEASED:
                return None
            stim[:] = 0.0
            stim[protocol.active(t, v)] = self.amplitude
            self.model.react(state, half, stim, gate)
            self._diffuse(state)
            self.model.react(state, half, stim, gate)
            state[:, ~self.excitable] = self.model.rest_state()[:, None]
        return n_steps

    def _diffuse(self, state: NDArray[np.float64]) -> None:
        """Heun step of du/dt = L u over dt (in place on row 0)."""
        u = state[0]
        first = u + self.dt * self.operator.apply(u)
        second = first + self.dt * self.operator.apply(first)
        state[0] = 0.5 * (u + second)


def run_with_restarts(
    config: EPConfig,
    dt: float,
    fresh: Callable[[], tuple[Any, Protocol]],
    integrate: Callable[[Any, Protocol, Any], int | None],
    observers: Any,
) -> EPResult:
    """Attempts from rest until one reaches the end; S1S2 restarts when excitation ceased.

    Shared by the NumPy and Warp loops: ``fresh()`` gives a resting state and a protocol
    (fresh draws from the rng), ``integrate`` returns the steps taken or None if excitation
    ceased early.
    """
    restarts = 0
    while True:
        state, protocol = fresh()
        result = integrate(state, protocol, observers)
        if result is not None:
            return EPResult(restarts, result, dt, protocol.firing_times())
        restarts += 1
        if restarts > config.max_restarts:
            raise Mech2epError(
                f"S1S2: excitation ceased before {config.duration} ms in {restarts} attempts; "
                "try a larger heart, a lower D_iso or another seed"
            )


def _step_size(dt_save: float, limit: float) -> float:
    """The largest dt ≤ limit that divides dt_save into a whole number of steps, ms."""
    return dt_save / math.ceil(dt_save / limit - 1e-12)

"""Monodomain electrophysiology on particles: its configuration and the NumPy solver.

The solver provides the steps of the coupled loop (:mod:`mech2ep.sim.coupled`), which
integrates them; one step is Strang splitting:

    react ½dt → diffuse dt (Heun: u* = u + dt L u, u** = u* + dt L u*, u ← ½(u + u**)) → react ½dt

The reaction sub-steps never exceed the model's ``max_dt`` and the diffusion step never
exceeds the operator's stability bound. ``dt`` divides the save interval exactly, so frames
fall on multiples of ``dt_save``. :meth:`EPSimulation.run` runs the loop without a solid and
writes no files.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator, model_validator

from mech2ep.config import Strict, canonical_name
from mech2ep.registry import (
    DEFAULT_MODEL,
    DEFAULT_PROTOCOL,
    PROTOCOLS,
    S2_RADIUS_MM,
    ModelName,
    ProtocolName,
    default_d_iso,
    default_duration,
)
from mech2ep.sim.coupled import CEASED, Frame, RunResult
from mech2ep.sim.diffusion import DiffusionOperator, diffusion_tensors
from mech2ep.sim.protocols import Protocol, make_protocol

Observer = Callable[[float, NDArray[np.float64]], None]

Finite = Annotated[float, Field(allow_inf_nan=False)]


def _protocol_of(data: dict[str, Any]) -> str:
    """The protocol a raw configuration mapping asks for, for its defaults (the default
    protocol if unknown: the field's own validation then reports a bad name)."""
    key = canonical_name(data.get("protocol", DEFAULT_PROTOCOL))
    return key if key in PROTOCOLS else DEFAULT_PROTOCOL


class EPParams(Strict):
    """The electrophysiology of one simulation (YAML section ``electrophysiology``).

    Units: mm, ms, mm²/ms. Defaults come from :mod:`mech2ep.registry`: ``d_iso`` left out
    (None) takes the protocol's (:func:`~mech2ep.registry.default_d_iso`); the validated value
    is always a number. ``calibrate_cv`` and ``cv_fraction`` left out (None) take the model's
    setting for the protocol and the heart's spacing
    (:func:`~mech2ep.registry.calibration`), which :class:`~mech2ep.sim.config.SimulationConfig`
    fills in from ``geometry.dp``; a solver configuration (:class:`EPConfig`) states them.
    """

    model: ModelName = Field(default=DEFAULT_MODEL, description="ionic model")
    protocol: ProtocolName = Field(default=DEFAULT_PROTOCOL, description="S1 focal, S1S2 reentry")
    d_iso: Finite = Field(default=None, gt=0, description="mm²/ms (0.2-0.4 S1, 0.1 S1S2)")  # type: ignore[assignment]
    d_ratio: Finite = Field(default=3.0, ge=1, description="fibre/cross-fibre ratio (2-4)")
    xi_h: Finite = Field(default=0.0, ge=0, description="heterogeneity strength (0-0.3)")
    p_scar: Finite = Field(default=0.0, ge=0, le=1, description="scar fraction (0-0.2)")
    stimulus_radius: Finite = Field(
        default=3.0, gt=0, description="S1 site radius, mm (at least 2 dp is used)"
    )
    s2_radius: Finite = Field(
        default=S2_RADIUS_MM,
        gt=0,
        description="S2 site radius, mm (large enough for the broken S2 front's ends to curl "
        "into rotors; at least 2 dp)",
    )
    interval: Finite | None = Field(
        default=None, gt=0, description="S1 pacing interval, ms (default drawn from 500-1300)"
    )
    n_s2: int | None = Field(default=None, ge=1, description="S2 sites (default 1 or 2, drawn)")
    s2_repeats: int = Field(default=1, ge=1, description="pulses per S2 site, one per window")
    max_restarts: int = Field(
        default=20,
        ge=0,
        description="fresh draws allowed when a stimulus does not capture or (S1S2) all "
        "excitation ceases early",
    )
    calibrate_cv: bool | None = Field(
        default=None,
        description="scale D_iso and D_ratio so that plane waves at this dp run at (a fraction "
        "of) the continuum model's speed along and across the fibres (sim.calibration; cached); "
        "default by model, protocol and dp (mech2ep.registry.calibration)",
    )
    cv_fraction: Finite | None = Field(
        default=None,
        gt=0,
        le=1,
        description="with calibrate_cv, the target speed as a fraction of the continuum "
        "model's along and across (its speed at cv_fraction² × D: the cable's speed scales as "
        "√D); default the model's measured fraction where it is calibrated by default, else 1",
    )
    stimulus_scale: Finite = Field(
        default=3.0,
        gt=0,
        description="pulse charge over the model's single-cell threshold pulse (amplitude and "
        "duration each × √scale), so that a small site still excites while diffusion drains it",
    )

    @field_validator("model", "protocol", mode="before")
    @classmethod
    def _upper(cls, value: Any) -> Any:
        return canonical_name(value)

    @model_validator(mode="before")
    @classmethod
    def _protocol_defaults(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("d_iso") is None:
            data = {**data, "d_iso": default_d_iso(_protocol_of(data))}
        return data

    @model_validator(mode="after")
    def _fraction_needs_calibration(self) -> EPParams:
        if self.cv_fraction not in (None, 1.0) and self.calibrate_cv is False:
            raise ValueError(
                f"cv_fraction {self.cv_fraction:g} is a target for the speed calibration; "
                "set calibrate_cv too (--calibrate-cv)"
            )
        return self


class EPConfig(EPParams):
    """What the EP solver takes: :class:`EPParams` and the run's timing and seed.

    ``duration`` left out takes the protocol's default
    (:func:`~mech2ep.registry.default_duration`). The solver does not know which spacing a
    default speed calibration is for, so ``calibrate_cv`` and ``cv_fraction`` are stated here:
    :meth:`SimulationConfig.ep_config <mech2ep.sim.config.SimulationConfig.ep_config>` passes
    the resolved ones, and a configuration built by hand (a slab, a verification case) runs the
    raw diffusivity unless it asks for calibration.
    """

    calibrate_cv: bool = Field(
        default=False,
        description="scale D_iso and D_ratio to (a fraction of) the continuum speed at this dp",
    )
    cv_fraction: Finite = Field(
        default=1.0, gt=0, le=1, description="with calibrate_cv, the target speed's fraction"
    )
    duration: Finite = Field(default=None, gt=0, description="simulated time, ms")  # type: ignore[assignment]
    dt_save: Finite = Field(default=20.0, gt=0, description="ms between saved frames (13-32)")
    seed: int = Field(default=0, description="seed of every random choice of the run")
    dt_max: Finite | None = Field(
        default=None,
        gt=0,
        description="cap on the time step, ms (convergence studies fix it across dp)",
    )

    @model_validator(mode="before")
    @classmethod
    def _default_duration(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("duration") is None:
            data = {**data, "duration": default_duration(_protocol_of(data))}
        return data

    @model_validator(mode="after")
    def _frames_fit(self) -> EPConfig:
        check_frames_fit(self.dt_save, self.duration)
        return self


def check_frames_fit(dt_save: float, duration: float) -> None:
    """A ValueError if a run of ``duration`` ms would save fewer than two frames."""
    if dt_save > duration:
        raise ValueError(
            f"dt_save {dt_save:g} ms is longer than the duration {duration:g} ms, so the run "
            "would save one frame; use a shorter dt_save (paper: 13-32 ms) or a longer duration"
        )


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
        self.diffusivity = (config.d_iso, config.d_ratio)  # as simulated: (mm²/ms, ratio)
        if config.calibrate_cv:
            from mech2ep.sim.calibration import calibrated_diffusivity

            self.diffusivity = calibrated_diffusivity(
                config.model, dp, config.cv_fraction**2 * config.d_iso, config.d_ratio
            )
        tensors = diffusion_tensors(fiber, *self.diffusivity, self.het.diffusion_scale)
        self.operator = DiffusionOperator.build(positions, volume, dp, tensors, self.excitable)
        self.positions = positions
        cap = float("inf") if config.dt_max is None else config.dt_max
        limit = min(self.model.max_dt * 2, self.operator.stable_dt(), cap)
        self.dt = _step_size(config.dt_save, limit)
        amplitude, pulse = self.model.stimulus
        factor = math.sqrt(max(config.stimulus_scale, 1e-9))
        self.amplitude, self.pulse_ms = amplitude * factor, pulse * factor
        self.n = len(positions)
        self.dp = dp
        self.fixed_protocol = protocol
        self.stop_cause = ""  # why the last attempt stopped early ("" while it runs)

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
            dp=self.dp,
        )
        return state, protocol

    def run(self, observers: Sequence[Observer] = ()) -> RunResult:
        """Integrate to ``duration`` through the coupled loop without a solid; each observer
        is called with (t ms, voltage) at every saved frame (t back at 0 after a restart)."""
        from mech2ep.sim.coupled import run

        return run(self, None, [frame_observer(observe) for observe in observers])

    # ---- the steps the coupled loop (mech2ep.sim.coupled) takes -----------------------------
    def start(self) -> None:
        """A fresh attempt: resting state and a protocol drawn from the rng."""
        self._state, self._protocol = self._fresh()
        self.stop_cause = ""
        self._stim = np.zeros(self.n)

    def observe_voltage(self, needed: bool = True) -> NDArray[np.float64]:
        """The normalised voltage now, 0 on scar (computed whether needed or not)."""
        v = self.model.voltage(self._state)
        v[~self.excitable] = 0.0
        return v

    def ceased_since_check(self, check: bool) -> bool:
        """Always False: this path checks at every step, in :meth:`ceased`."""
        return False

    def ceased(self, t: float, voltage: NDArray[np.float64], frame: bool) -> bool:
        """S1S2: all excitation below :data:`CEASED` with no pulse pending; at frames also
        an S1 stimulus that did not capture (:func:`capture_failure`)."""
        protocol = self._protocol
        cause = capture_failure(protocol, self.dp, t, voltage) if frame else None
        if cause is not None:
            self.stop_cause = cause
            return True
        if protocol.kind == "S1S2" and not protocol.pending() and voltage.max() < CEASED:
            self.stop_cause = ceased_cause(self.config.duration)
            return True
        return False

    def step(self, t: float, voltage: NDArray[np.float64]) -> None:
        """Stimulate, react ½dt, diffuse dt (Heun), react ½dt, scar back to rest."""
        state, stim, half = self._state, self._stim, 0.5 * self.dt
        stim[:] = 0.0
        stim[self._protocol.active(t, voltage)] = self.amplitude
        gate = self.het.gate_scale
        self.model.react(state, half, stim, gate)
        self._diffuse(state)
        self.model.react(state, half, stim, gate)
        state[:, ~self.excitable] = self.model.rest_state()[:, None]

    def firing_times(self) -> dict[str, Any]:
        """The stimuli of the current attempt."""
        return self._protocol.firing_times()

    def _diffuse(self, state: NDArray[np.float64]) -> None:
        """Heun step of du/dt = L u over dt (in place on row 0)."""
        u = state[0]
        first = u + self.dt * self.operator.apply(u)
        second = first + self.dt * self.operator.apply(first)
        state[0] = 0.5 * (u + second)


def ceased_cause(duration: float) -> str:
    """The stop cause of an S1S2 attempt whose excitation ceased (both EP paths)."""
    return f"S1S2: excitation ceased before {duration:g} ms"


def capture_failure(
    protocol: Protocol, dp: float, t: float, voltage: NDArray[np.float64]
) -> str | None:
    """At a frame at time t (ms): why an S1 stimulus of ``protocol`` did not take
    (:meth:`~mech2ep.sim.protocols.Protocol.uncaptured`), or None. Both EP paths call it at
    frames only, so they restart at the same frame."""
    protocol.observe_capture(voltage)
    site = protocol.uncaptured(t, voltage)
    if site is None:
        return None
    return (
        f"{protocol.kind}: the S1 stimulus at t = {site.start:g} ms did not capture (its wave "
        f"never left the site of {len(site.particles)} particles at dp {dp:g} mm)"
    )


def frame_observer(observe: Observer) -> Callable[[Frame], None]:
    """A recorder that calls a (t, voltage) observer."""

    def record(frame: Frame) -> None:
        observe(frame.time, frame.voltage)

    return record


def _step_size(dt_save: float, limit: float) -> float:
    """The largest dt ≤ limit that divides dt_save into a whole number of steps, ms."""
    return dt_save / math.ceil(dt_save / limit - 1e-12)

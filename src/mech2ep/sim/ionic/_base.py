"""What every ionic model shares: parameter checks, the state layout, the two step paths.

A model's state is one float64 array of shape ``(n_states, n)`` — one row per variable, one
column per cell (particle) — with row 0 the excitatory variable u. The same layout, in float32,
is the Warp path's ``wp.array2d``. ``react`` advances only the local kinetics: diffusion and
the simulator's time loop live elsewhere and add their terms per millisecond.
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError
from mech2ep.sim._warp import warp

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ModelParams:
    """Base of the parameter sets: every field a finite number, time constants positive.

    Subclasses list in ``positive`` the fields that must be > 0 (time constants in ms, rate
    constants) and may add model-specific checks in ``check``.
    """

    model: ClassVar[str] = "?"
    positive: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise Mech2epError(
                    f"{self.model} parameter {f.name} must be a number (got {value!r})"
                )
            if not math.isfinite(value):
                raise Mech2epError(f"{self.model} parameter {f.name} must be finite (got {value})")
        for name in self.positive:
            if getattr(self, name) <= 0.0:
                raise Mech2epError(
                    f"{self.model} parameter {name} must be positive (got {getattr(self, name)}):"
                    " time constants and rates are > 0"
                )
        self.check()

    def check(self) -> None:
        """Model-specific consistency checks (raise Mech2epError); none by default."""


P = TypeVar("P", bound=ModelParams)


def require(condition: bool, message: str) -> None:
    """Raise ``Mech2epError(message)`` unless ``condition`` holds."""
    if not condition:
        raise Mech2epError(message)


def rush_larsen(
    x: FloatArray, target: FloatArray, rate: FloatArray, dt: float, scale: FloatArray
) -> FloatArray:
    """Exact step of dx/dt = scale · rate · (target − x) with target and rate frozen (1/ms).

    ``x_new = target + (x − target) · exp(−scale · rate · dt)``: unconditionally stable and
    exact whenever the gate is linear in itself over the step (Rush & Larsen 1978).
    """
    return target + (x - target) * np.exp(-(scale * rate) * dt)


def logistic(x: FloatArray) -> FloatArray:
    """(1 + tanh x)/2 written as 1/(1 + e^(−2x)): the same function, accurate in float32."""
    return 1.0 / (1.0 + np.exp(-2.0 * x))


@dataclass(frozen=True)
class IonicModel(ABC, Generic[P]):
    """A two-to-four-variable ionic model on flat arrays (one column per cell).

    Attributes
    ----------
    params : the model's frozen parameter set.
    name : short name ("AP", "FK", "MS", "BOCF").
    state_names : names of the state rows; the first is the excitatory variable u.
    max_dt : largest reaction step (ms) on the ladder 0.4, 0.2, 0.1, … at which a resting
        cell under the default stimulus keeps its peak and APD90 within 1 % and its maximum
        upstroke velocity within 2 % of a converged reference (measured; docs/ionic.md), and
        at most half the explicit-Euler stability limit of u. A single-cell criterion:
        conduction in tissue needs its own resolution check.
    stimulus : default (amplitude in u/ms, duration in ms): a 1 ms pulse that raises a resting
        cell's u by 2–3 times its threshold.
    time_scale_ms : ms per model time unit (12.9 for AP, 1 for models written in ms).
    """

    params: P
    name: ClassVar[str]
    state_names: ClassVar[tuple[str, ...]]
    max_dt: ClassVar[float]
    stimulus: ClassVar[tuple[float, float]]
    time_scale_ms: ClassVar[float] = 1.0

    @property
    def n_states(self) -> int:
        """Number of state variables (rows of the state array)."""
        return len(self.state_names)

    @abstractmethod
    def rest_state(self) -> FloatArray:
        """The resting state, shape (n_states,): an exact fixed point of ``react``."""

    @property
    @abstractmethod
    def u_peak(self) -> float:
        """The u that ``voltage`` maps to 1 (the action potential's peak, see ``voltage``)."""

    @abstractmethod
    def _react(
        self, state: FloatArray, dt: float, stimulus: FloatArray, gate_scale: FloatArray
    ) -> None:
        """The model's equations on checked inputs (NumPy, in place)."""

    @staticmethod
    @abstractmethod
    def warp_kernel() -> tuple[Any, Any]:
        """The model's Warp kernel and the Warp struct type of its parameters (built once)."""

    def initial_state(self, n: int) -> FloatArray:
        """Every cell at rest: float64 array of shape (n_states, n)."""
        require(n >= 0, f"{self.name}: number of cells must be >= 0 (got {n})")
        return np.repeat(self.rest_state()[:, None], n, axis=1)

    def voltage(self, state: FloatArray) -> FloatArray:
        """Normalised voltage (u − u_rest)/(u_peak − u_rest): 0 at rest, ≈ 1 at the peak.

        u_peak is the upper fixed point of u under the fast inward current (1 for AP and FK, the
        upper root of u(1 − u) = τ_in/τ_out for MS) or, for BOCF, whose upstroke ends before
        any root, the simulated single-cell peak; see ``u_peak``. Row 0 of ``state`` is used.
        """
        u_rest = float(self.rest_state()[0])
        return (np.asarray(state)[0] - u_rest) / (self.u_peak - u_rest)

    def react(
        self, state: FloatArray, dt: float, stimulus: FloatArray, gate_scale: FloatArray
    ) -> None:
        """Advance the local kinetics of every cell in place by ``dt`` ms (NumPy, float64).

        Explicit Euler for u, Rush–Larsen for gates that are linear in themselves (all of them
        except AP's v, which takes an Euler step), every rate evaluated at the old state.

        Parameters
        ----------
        state : (n_states, n) float64, modified in place.
        dt : step in ms (> 0).
        stimulus : (n,) current added to du/dt, in u per ms.
        gate_scale : (n,) factor on the rate of every slow/gating variable (the paper's
            ∂ₜv → (1 + ξ_h ξ_i) ∂ₜv); 1 leaves the model unchanged.
        """
        self.check_step(state, dt)
        n = state.shape[1]
        stim = np.asarray(stimulus, dtype=np.float64)
        scale = np.asarray(gate_scale, dtype=np.float64)
        for label, arr in (("stimulus", stim), ("gate_scale", scale)):
            require(
                arr.shape in ((n,), ()),
                f"{self.name}: {label} must have shape ({n},) (got {arr.shape})",
            )
        self._react(state, float(dt), stim, scale)

    def react_warp(
        self,
        state: Any,
        dt: float,
        stimulus: Any,
        gate_scale: Any,
        device: str | None = None,
    ) -> None:
        """The same step as ``react`` with the model's Warp kernel (float32, in place).

        Parameters
        ----------
        state : ``wp.array2d`` of float32, shape (n_states, n).
        dt : step in ms (> 0).
        stimulus, gate_scale : ``wp.array`` of float32, shape (n,), on the state's device.
        device : Warp device; default (None) the state's device. Must match the arrays'.
        """
        wp = warp()
        self.check_step(state, dt)
        n = state.shape[1]
        where = str(state.device) if device is None else device
        for label, arr in (("state", state), ("stimulus", stimulus), ("gate_scale", gate_scale)):
            require(
                arr.dtype == wp.float32 and str(arr.device) == where,
                f"{self.name}: {label} must be a float32 Warp array on {where}",
            )
        for label, arr in (("stimulus", stimulus), ("gate_scale", gate_scale)):
            require(
                tuple(arr.shape) == (n,),
                f"{self.name}: {label} must have shape ({n},) (got {tuple(arr.shape)})",
            )
        kernel, struct = self.warp_kernel()
        wp.launch(
            kernel,
            dim=n,
            inputs=[state, float(dt), stimulus, gate_scale, warp_params(struct, self.params)],
            device=where,
        )

    def check_step(self, state: Any, dt: float) -> None:
        """Refuse a state of the wrong shape or a time step that is not a positive number."""
        shape = tuple(state.shape)
        require(
            len(shape) == 2 and shape[0] == self.n_states,
            f"{self.name}: state must have shape ({self.n_states}, n) (got {shape})",
        )
        require(
            math.isfinite(dt) and dt > 0.0, f"{self.name}: time step dt must be > 0 ms (got {dt})"
        )


@lru_cache(maxsize=64)
def warp_params(struct: Any, params: ModelParams) -> Any:
    """A Warp struct instance holding ``params`` (field names shared with the dataclass)."""
    names = [f.name for f in fields(params)]
    missing = set(names) ^ set(struct.vars)
    if missing:  # a programming error in a model file, not a user input problem
        raise RuntimeError(f"Warp struct and parameter set differ in {sorted(missing)}")
    instance = struct()
    for name in names:
        setattr(instance, name, float(getattr(params, name)))
    return instance

"""Monodomain electrophysiology on particles: the NumPy solver (float64).

The solver provides the steps of the coupled loop (:mod:`mech2ep.sim.loop`), which
integrates them; one step is Strang splitting:

    react ½dt → diffuse dt (Heun: u* = u + dt L u, u** = u* + dt L u*, u ← ½(u + u**)) → react ½dt

The reaction sub-steps never exceed the model's ``max_dt`` and the diffusion step never
exceeds the operator's stability bound. ``dt`` divides the save interval exactly, so frames
fall on multiples of ``dt_save``. The set-up (model, tissue, operator, time step, protocols)
is an :class:`~mech2ep.sim.ep_setup.EPSetup`, shared with the Warp path; the configuration
(:class:`EPConfig`, :class:`EPParams`) is in :mod:`mech2ep.sim.ep_config` and importable from
here. :meth:`EPSimulation.run` runs the loop without a solid and writes no files.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.activation import ActivationTimes as ActivationTimes  # sim.conduction uses it
from mech2ep.sim.ep_config import Diffusivity, EPConfig, EPParams, check_frames_fit
from mech2ep.sim.ep_setup import EPSetup
from mech2ep.sim.loop import CEASED, Frame, RunResult, run
from mech2ep.sim.protocols import Protocol

__all__ = [
    "ActivationTimes",
    "EPConfig",
    "EPParams",
    "EPSimulation",
    "EPSolver",
    "Observer",
    "capture_failure",
    "ceased_cause",
    "check_frames_fit",
    "frame_observer",
]

#: Called with (t ms, voltage (N,)) at every saved frame.
Observer = Callable[[float, NDArray[np.float64]], None]


class EPSolver(ABC):
    """What both EP solvers (NumPy here, Warp in :mod:`mech2ep.sim.ep_warp`) read from their
    :class:`~mech2ep.sim.ep_setup.EPSetup` (``self.setup``) and the current attempt's
    protocol (``self._protocol``, set by ``start``), and their run without a solid."""

    setup: EPSetup
    _protocol: Protocol

    @property
    def config(self) -> EPConfig:
        """The parameters."""
        return self.setup.config

    @property
    def dt(self) -> float:
        """Time step, ms (the set-up's: dividing ``dt_save``, within both stability bounds)."""
        return self.setup.dt

    @property
    def dp(self) -> float:
        """Particle spacing, mm."""
        return self.setup.dp

    @property
    def protocol(self) -> Protocol:
        """The stimulation protocol of the current attempt (after ``start``)."""
        return self._protocol

    @abstractmethod
    def start(self) -> None:
        """A fresh attempt: resting state and a protocol drawn from the rng."""

    @abstractmethod
    def voltage(self) -> NDArray[np.float64]:
        """The normalised voltage now (float64, 0 on scar)."""

    @abstractmethod
    def advance(self, t: float, frame: bool) -> str | None:
        """Why the attempt is lost at t (ms), else one step to t + dt and None."""

    def firing_times(self) -> dict[str, Any]:
        """The stimuli of the current attempt."""
        return self._protocol.firing_times()

    def run(self, observers: Sequence[Observer] = ()) -> RunResult:
        """Integrate to ``duration`` through the coupled loop without a solid; each observer
        is called with (t ms, float64 voltage) at every saved frame (t back at 0 after a
        restart)."""
        return run(self, None, [frame_observer(observe) for observe in observers])


class EPSimulation(EPSolver):
    """Monodomain EP on the particles of a heart, NumPy reference path (float64).

    Parameters
    ----------
    positions, volume, fiber : (N, 3) mm, (N,) mm³, (N, 3) unit — the reference configuration
    dp : particle spacing, mm
    config : the parameters
    protocol : a fixed stimulation protocol (e.g. a plane for conduction-velocity tests);
        default: drawn from ``config.protocol`` and the seed
    diffusivity : the diffusivity to simulate (default the configuration's; a calibrated
        configuration must be given it, :func:`mech2ep.sim.config.simulated_diffusivity`)

    Attributes
    ----------
    setup : the set-up (:class:`~mech2ep.sim.ep_setup.EPSetup`: model, heterogeneity and
        scar, diffusivity, operator, time step, stimulus, fixed protocol)
    """

    def __init__(
        self,
        positions: NDArray[np.float64],
        volume: NDArray[np.float64],
        fiber: NDArray[np.float64],
        dp: float,
        config: EPConfig,
        protocol: Protocol | None = None,
        *,
        diffusivity: Diffusivity | tuple[float, float] | None = None,
    ) -> None:
        self.setup = EPSetup(
            positions, volume, fiber, dp, config, protocol, diffusivity=diffusivity
        )

    # ---- the steps the coupled loop (mech2ep.sim.loop) takes --------------------------------
    def start(self) -> None:
        """A fresh attempt: resting state and a protocol drawn from the rng."""
        self._state, self._protocol = self.setup.fresh_attempt()
        self._stim = np.zeros(self.setup.n)
        self._v: NDArray[np.float64] | None = None

    def voltage(self) -> NDArray[np.float64]:
        """The normalised voltage now, 0 on scar (computed once per step)."""
        if self._v is None:
            v = self.setup.model.voltage(self._state)
            v[~self.setup.excitable] = 0.0
            self._v = v
        return self._v

    def advance(self, t: float, frame: bool) -> str | None:
        """Why the attempt is lost at t (ms), else one step to t + dt and None.

        Lost: at a frame, an S1 stimulus that did not capture (:func:`capture_failure`);
        S1S2, all excitation below :data:`CEASED` with no pulse pending (every step)."""
        voltage, protocol = self.voltage(), self._protocol
        cause = capture_failure(protocol, self.dp, t, voltage) if frame else None
        if cause is not None:
            return cause
        if protocol.kind == "S1S2" and not protocol.pending() and voltage.max() < CEASED:
            return ceased_cause(self.config.duration)
        self._step(t, voltage)
        return None

    def _step(self, t: float, voltage: NDArray[np.float64]) -> None:
        """Stimulate, react ½dt, diffuse dt (Heun), react ½dt, scar back to rest."""
        setup = self.setup
        state, stim, half = self._state, self._stim, 0.5 * setup.dt
        stim[:] = 0.0
        stim[self._protocol.active(t, voltage)] = setup.amplitude
        gate = setup.het.gate_scale
        setup.model.react(state, half, stim, gate)
        self._diffuse(state)
        setup.model.react(state, half, stim, gate)
        state[:, ~setup.excitable] = setup.model.rest_state()[:, None]
        self._v = None

    def _diffuse(self, state: NDArray[np.float64]) -> None:
        """Heun step of du/dt = L u over dt (in place on row 0)."""
        u, dt, operator = state[0], self.setup.dt, self.setup.operator
        first = u + dt * operator.apply(u)
        second = first + dt * operator.apply(first)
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

"""What both EP solvers set up from a configuration before the first step.

The ionic model, the heterogeneity and scar (drawn from the seed), the diffusion operator of
the diffusivity as simulated, the time step and the stimulus, and each attempt's protocol
(drawn from the same rng). The NumPy :class:`~mech2ep.sim.ep.EPSimulation` and the Warp
:class:`~mech2ep.sim.ep_warp.WarpEPSimulation` each hold one (``setup``), so one seed gives
the same tissue and the same protocols on both paths. Units: mm, mm³, ms, mm²/ms.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.sim.diffusion import DiffusionOperator, diffusion_tensors
from mech2ep.sim.ep_config import Diffusivity, EPConfig
from mech2ep.sim.heterogeneity import make_heterogeneity
from mech2ep.sim.ionic import IonicModel, get_model
from mech2ep.sim.protocols import Protocol, make_protocol

__all__ = ["EPSetup", "step_size"]


class EPSetup:
    """The set-up of monodomain EP on the particles of a heart.

    Parameters
    ----------
    positions, volume, fiber : (N, 3) mm, (N,) mm³, (N, 3) unit — the reference configuration
    dp : particle spacing, mm
    config : the parameters
    protocol : a fixed stimulation protocol (e.g. a plane for conduction-velocity tests);
        default: drawn from ``config.protocol`` and the seed at every attempt
    diffusivity : the diffusivity to simulate; default the configuration's ``d_iso`` and
        ``d_ratio``. A configuration with ``calibrate_cv`` must be given its calibrated one
        (:func:`mech2ep.sim.config.simulated_diffusivity`).

    Attributes
    ----------
    config, dp, positions : as given
    n : number of particles
    model : the ionic model
    rng : the run's random generator (heterogeneity first, then each attempt's protocol)
    het : the heterogeneity fields and scar
    excitable : (N,) bool, False on scar
    diffusivity : as simulated
    operator : the diffusion operator (scar excluded)
    dt : time step, ms: the largest that divides ``dt_save`` within the model's and the
        operator's stability bounds (and ``dt_max``)
    amplitude, pulse_ms : stimulus current (u per ms) and pulse duration (ms), each the
        model's threshold pulse × √``stimulus_scale``
    fixed_protocol : the fixed protocol, or None (settable)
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
        if diffusivity is None and config.calibrate_cv:
            raise ValueError(
                "calibrate_cv: give the solver its calibrated diffusivity "
                "(diffusivity=mech2ep.sim.config.simulated_diffusivity(config, dp))"
            )
        self.config = config
        self.model: IonicModel[Any] = get_model(config.model)
        self.rng = np.random.default_rng(config.seed)
        self.het = make_heterogeneity(
            positions, config.xi_h, config.p_scar, self.rng, volume=volume
        )
        self.excitable: NDArray[np.bool_] = ~self.het.scar
        given = (config.d_iso, config.d_ratio) if diffusivity is None else diffusivity
        self.diffusivity = Diffusivity(*given)
        tensors = diffusion_tensors(fiber, *self.diffusivity, self.het.diffusion_scale)
        self.operator = DiffusionOperator.build(positions, volume, dp, tensors, self.excitable)
        self.positions = positions
        cap = float("inf") if config.dt_max is None else config.dt_max
        limit = min(self.model.max_dt * 2, self.operator.stable_dt(), cap)
        self.dt = step_size(config.dt_save, limit)
        amplitude, pulse = self.model.stimulus
        factor = math.sqrt(max(config.stimulus_scale, 1e-9))
        self.amplitude, self.pulse_ms = amplitude * factor, pulse * factor
        self.n = len(positions)
        self.dp = dp
        self.fixed_protocol = protocol

    def fresh_attempt(self) -> tuple[NDArray[np.float64], Protocol]:
        """A new attempt's resting state (n_states, N) and protocol: a copy of the fixed one,
        or new sites drawn from the rng."""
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


def step_size(dt_save: float, limit: float) -> float:
    """The largest dt ≤ ``limit`` that divides ``dt_save`` into a whole number of steps, ms."""
    return dt_save / math.ceil(dt_save / limit - 1e-12)

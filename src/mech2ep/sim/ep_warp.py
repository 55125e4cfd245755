"""The monodomain EP time loop of :mod:`mech2ep.sim.ep` on a Warp device (float32).

Set-up is the NumPy path's: a :class:`~mech2ep.sim.ep.EPSimulation` is built for the
heterogeneity, scar, diffusion operator, time step and protocol (so one seed gives the same
tissue and the same protocol on both paths), and only the state is integrated on the device.
One step is the reference's, kernel by kernel:

    stimulus → react ½dt → Heun diffusion over dt → react ½dt → scar particles reset to rest

with ``react_warp`` of the ionic model, :class:`~mech2ep.sim.diffusion.WarpDiffusion` for L u
and the small kernels of :mod:`mech2ep.sim.kernels.ep` for the Heun combination and the scar
reset.

Host ↔ device traffic
---------------------
The state (n_states × N), stimulus (N), gate scale (N), scar indices, rest state and the
diffusion temporaries (rate and Heun predictor, N each) live on the device in float32; the
pair weights and indices are uploaded once by ``WarpDiffusion``. Per step:

- **stimulus**: the protocol is consulted every step on the host (it is host state), but the
  stimulus array is uploaded only when the set of stimulated particles changes, i.e. when a
  pulse starts or ends;
- **voltage** (N floats, device → host) is downloaded only at save frames (for the
  observers), at every step when an observer asks for every step (the mechanics), and at
  steps where an S2 site has neither fired nor given up (its firing time is read from the
  voltage, see :class:`~mech2ep.sim.protocols.Protocol`). Otherwise the
  protocol does not read the voltage, and it is passed the last downloaded one;
- **ceased check** (S1S2 only, once no pulse is pending): the reference tests
  ``v.max() < CEASED`` every step. Here a kernel sets a device flag per step if any particle
  is still excited, and the flags of all steps since the last frame (a few int32) are read
  at the next save frame (or the last step). If one step had ceased, the attempt is
  abandoned there, before that frame is observed: observers see the same frames as on the
  NumPy path, and the restart (fresh sites from the same rng) is the same.

On CPU the kernels run serially, so a run is bit-for-bit reproducible for a given seed. On
CUDA the launches are asynchronous; the downloads above are the only synchronisation points.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.sim.coupled import CEASED, RunResult
from mech2ep.sim.ep import (
    EPConfig,
    EPSimulation,
    Observer,
    capture_failure,
    ceased_cause,
    frame_observer,
)
from mech2ep.sim.protocols import Protocol

if TYPE_CHECKING:
    from mech2ep.sim.heterogeneity import Heterogeneity
    from mech2ep.sim.ionic import IonicModel


class WarpEPSimulation:
    """Monodomain EP on the particles of a heart, on a Warp device (float32).

    Same constructor semantics and :meth:`run` as :class:`~mech2ep.sim.ep.EPSimulation`
    (see the module docstring for what moves between host and device).

    Parameters
    ----------
    positions, volume, fiber : (N, 3) mm, (N,) mm³, (N, 3) unit — the reference configuration
    dp : particle spacing, mm
    config : the parameters
    protocol : a fixed stimulation protocol (e.g. a plane for conduction-velocity tests);
        default: drawn from ``config.protocol`` and the seed
    device : Warp device ("cpu", "cuda", "cuda:0", …; "auto" or None: CUDA when present)

    Attributes
    ----------
    reference : the NumPy simulation used for set-up (heterogeneity, operator, dt, protocol)
    device : the resolved Warp device name
    uploads, downloads, device_checks : host ↔ device traffic of the last attempt: stimulus
        uploads, voltage downloads and device-side ceased checks
    """

    def __init__(
        self,
        positions: NDArray[np.float64],
        volume: NDArray[np.float64],
        fiber: NDArray[np.float64],
        dp: float,
        config: EPConfig,
        protocol: Protocol | None = None,
        device: str | None = "cpu",
    ) -> None:
        from mech2ep.sim._warp import resolve_device, warp
        from mech2ep.sim.diffusion import WarpDiffusion

        self.device = resolve_device(device)
        self.reference = EPSimulation(positions, volume, fiber, dp, config, protocol)
        wp = warp()
        ref, n, where = self.reference, self.reference.n, self.device
        n_states = ref.model.n_states
        rest = ref.model.rest_state()
        self._u_rest = float(rest[0])
        self._scar_index = np.flatnonzero(~ref.excitable).astype(np.int32)
        self._state = wp.zeros((n_states, n), dtype=wp.float32, device=where)
        self._u = self._state[0]  # a 1-D view of row 0 (u), contiguous
        self._stim = wp.zeros(n, dtype=wp.float32, device=where)
        self._gate = wp.array(
            np.broadcast_to(ref.het.gate_scale, (n,)).astype(np.float32),
            dtype=wp.float32,
            device=where,
        )
        self._rest = wp.array(rest.astype(np.float32), dtype=wp.float32, device=where)
        self._scar = wp.array(self._scar_index, dtype=wp.int32, device=where)
        self._rate = wp.zeros(n, dtype=wp.float32, device=where)
        self._first = wp.zeros(n, dtype=wp.float32, device=where)
        steps_per_save = round(config.dt_save / ref.dt)
        self._flags = wp.zeros(max(steps_per_save, 1), dtype=wp.int32, device=where)
        self._diffusion = WarpDiffusion(ref.operator, where)
        self._launches: list[Any] | None = None  # the step's recorded launches, see _step
        self._s1s2 = config.protocol == "S1S2"
        self._inv_range = 1.0 / (ref.model.u_peak - self._u_rest)
        # Traffic of the last attempt (for tests and benchmarks): stimulus uploads, voltage
        # downloads and device-side ceased checks (each followed by a few bytes at a frame).
        self.uploads = self.downloads = self.device_checks = 0

    # The set-up lives in the reference; these read (and, for the protocol, write) it.
    @property
    def config(self) -> EPConfig:
        """The parameters."""
        return self.reference.config

    @property
    def n(self) -> int:
        """Number of particles."""
        return self.reference.n

    @property
    def dt(self) -> float:
        """Time step, ms (the reference's: dividing ``dt_save``, within both stability bounds)."""
        return self.reference.dt

    @property
    def dp(self) -> float:
        """Particle spacing, mm."""
        return self.reference.dp

    @property
    def model(self) -> IonicModel[Any]:
        """The ionic model."""
        return self.reference.model

    @property
    def diffusivity(self) -> tuple[float, float]:
        """(D_iso mm²/ms, D_ratio) as simulated (calibrated when ``calibrate_cv``)."""
        return self.reference.diffusivity

    @property
    def het(self) -> Heterogeneity:
        """The heterogeneity fields and scar of the run."""
        return self.reference.het

    @property
    def excitable(self) -> NDArray[np.bool_]:
        """(N,) bool, False on scar."""
        return self.reference.excitable

    @property
    def amplitude(self) -> float:
        """Stimulus current, u per ms."""
        return self.reference.amplitude

    @property
    def pulse_ms(self) -> float:
        """Stimulus pulse duration, ms."""
        return self.reference.pulse_ms

    @property
    def fixed_protocol(self) -> Protocol | None:
        """The fixed protocol, if any (settable, as on the NumPy path)."""
        return self.reference.fixed_protocol

    @fixed_protocol.setter
    def fixed_protocol(self, protocol: Protocol | None) -> None:
        self.reference.fixed_protocol = protocol

    def run(self, observers: Sequence[Observer] = ()) -> RunResult:
        """Integrate to ``duration`` through the coupled loop without a solid; each observer
        is called with (t ms, float64 voltage) at every saved frame (t back at 0 after a
        restart)."""
        from mech2ep.sim.coupled import run

        return run(self, None, [frame_observer(observe) for observe in observers])

    def voltage(self) -> NDArray[np.float64]:
        """The normalised voltage now (float64, 0 on scar): one device → host copy of u."""
        u = np.array(self._u.numpy(), dtype=np.float64)  # a copy, also on CPU
        v = self.model.voltage(u[None, :])
        v[~self.excitable] = 0.0
        self.downloads += 1
        return np.asarray(v, dtype=np.float64)

    # ---- the steps the coupled loop (mech2ep.sim.coupled) takes -----------------------------
    def start(self) -> None:
        """A fresh attempt: the reference's resting state and protocol, on the device."""
        state, self._protocol = self.reference._fresh()
        self.reference.stop_cause = ""
        self._state.assign(state.astype(np.float32))
        self._flags.zero_()
        self.uploads = self.downloads = self.device_checks = 0
        self._stim_host = np.zeros(self.n, dtype=np.float32)
        self._on: NDArray[np.int64] | None = None  # particles stimulated now (None: unset)
        self._checks = 0  # device ceased-checks since the last frame
        self._v = np.zeros(self.n)

    def observe_voltage(self, needed: bool) -> NDArray[np.float64]:
        """Downloaded if ``needed`` or the protocol reads it this step; else the last one."""
        if needed or _reads_voltage(self._protocol):
            self._v = self.voltage()
        return self._v

    def ceased_since_check(self, check: bool) -> bool:
        """Reads the device flags of the steps since the last frame (if ``check``)."""
        if not (self._checks and check):
            return False
        flags = self._flags.numpy()[: self._checks]
        if np.any(flags == 0):  # excitation ceased at a step since the last frame
            self.reference.stop_cause = ceased_cause(self.config.duration)
            return True
        self._flags.zero_()
        self._checks = 0
        return False

    @property
    def stop_cause(self) -> str:
        """Why the last attempt stopped early ("" while it runs)."""
        return self.reference.stop_cause

    def ceased(self, t: float, voltage: NDArray[np.float64], frame: bool) -> bool:
        """An S1 stimulus that did not capture, checked on the host at frames as on the NumPy
        path; S1S2 with no pulse pending: checked on the host at frames, and between frames a
        device flag is set, read by :meth:`ceased_since_check`."""
        ref = self.reference
        cause = capture_failure(self._protocol, ref.dp, t, voltage) if frame else None
        if cause is not None:
            ref.stop_cause = cause
            return True
        if not (self._s1s2 and not self._protocol.pending()):  # so no S2 site waits either
            return False
        if frame:
            if voltage.max() < CEASED:
                ref.stop_cause = ceased_cause(self.config.duration)
                return True
            return False
        from mech2ep.sim._warp import warp

        warp().launch(
            _kernels().flag_excited,
            dim=self.n,
            inputs=[self._u, self._u_rest, self._inv_range, CEASED, self._flags, self._checks],
            device=self.device,
        )
        self._checks += 1
        self.device_checks += 1
        return False

    def step(self, t: float, voltage: NDArray[np.float64]) -> None:
        """Stimulus (uploaded when the stimulated set changes), then one device step.

        ``voltage`` may be stale between frames; then no site reads it."""
        active = self._protocol.active(t, voltage)
        if self._on is None or not np.array_equal(active, self._on):
            self._stim_host[:] = 0.0
            self._stim_host[active] = self.reference.amplitude
            self._stim.assign(self._stim_host)
            self.uploads += 1
            self._on = active
        self._step()

    def firing_times(self) -> dict[str, Any]:
        """The stimuli of the current attempt."""
        return self._protocol.firing_times()

    def _step(self) -> None:
        """One step on the device: react ½dt, Heun diffusion over dt, react ½dt, scar reset."""
        if self._launches is None:
            self._launches = self._record_step()
        for command in self._launches:
            command.launch()

    def _record_step(self) -> list[Any]:
        """The launches of one step, recorded once (``wp.Launch``) and replayed every step.

        Launching through ``react_warp``, ``WarpDiffusion.apply`` and ``wp.launch`` packs and
        checks every argument on every launch, which costs more than a small body's kernels
        (docs/benchmarks.md, "EP step"); a recorded launch skips that. Every argument is fixed
        for the whole run (the arrays are updated in place), so the step's launches are recorded
        once: the launches of ``IonicModel.react_warp`` (after its checks) and of
        ``WarpDiffusion.apply``, with the same kernels and arguments.
        """
        from mech2ep.sim._warp import warp
        from mech2ep.sim.ionic._base import warp_params
        from mech2ep.sim.kernels.diffusion import diffuse

        wp = warp()
        k, where, dt, n = _kernels(), self.device, self.dt, self.n
        half = 0.5 * dt
        model = self.model
        model.check_step(self._state, half)
        react_kernel, struct = model.warp_kernel()
        params = warp_params(struct, model.params)
        op = self._diffusion

        def record(kernel: Any, dim: Any, inputs: list[Any]) -> Any:
            return wp.launch(kernel, dim=dim, inputs=inputs, device=where, record_cmd=True)

        react = record(react_kernel, n, [self._state, half, self._stim, self._gate, params])
        launches = [
            react,
            record(diffuse, n, [op.offsets, op.index, op.weights, self._u, self._rate]),
            record(k.heun_predict, n, [self._u, self._rate, dt, self._first]),
            record(diffuse, n, [op.offsets, op.index, op.weights, self._first, self._rate]),
            record(k.heun_correct, n, [self._u, self._first, self._rate, dt]),
            react,
        ]
        if len(self._scar_index):
            launches.append(
                record(
                    k.reset_particles,
                    (model.n_states, len(self._scar_index)),
                    [self._state, self._scar, self._rest],
                )
            )
        return launches


def _reads_voltage(protocol: Protocol) -> bool:
    """Whether ``protocol.active`` reads the voltage at this step (``Protocol.watching``)."""
    return protocol.watching()


def _kernels() -> Any:
    """The kernel module (imported late: importing it initialises Warp)."""
    from mech2ep.sim.kernels import ep

    return ep

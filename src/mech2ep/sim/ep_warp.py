"""The monodomain EP time loop of :mod:`mech2ep.sim.ep` on a Warp device (float32).

Set-up is the NumPy path's: an :class:`~mech2ep.sim.ep_setup.EPSetup` holds the
heterogeneity, scar, diffusion operator, time step and protocols (so one seed gives the same
tissue and the same protocol on both paths), and only the state is integrated on the device.
One step is the NumPy path's, kernel by kernel:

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
- **ceased check** (S1S2 only, once no pulse is pending): the NumPy path tests
  ``v.max() < CEASED`` every step. Here a kernel sets a device flag per step if any particle
  is still excited, and the flags of all steps since the last frame (a few int32) are read
  after the step before the next save frame (or the last step). If one step had ceased, the
  attempt is abandoned there, before that frame is observed: observers see the same frames
  as on the NumPy path, and the restart (fresh sites from the same rng) is the same.

On CPU the kernels run serially, so a run is bit-for-bit reproducible for a given seed. On
CUDA the launches are asynchronous; the downloads above are the only synchronisation points.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.sim._warp import resolve_device, warp
from mech2ep.sim.diffusion import WarpDiffusion
from mech2ep.sim.ep import EPSolver, capture_failure, ceased_cause
from mech2ep.sim.ep_config import Diffusivity, EPConfig
from mech2ep.sim.ep_setup import EPSetup
from mech2ep.sim.ionic._base import warp_params
from mech2ep.sim.loop import CEASED
from mech2ep.sim.protocols import Protocol
from mech2ep.sim.schedule import FrameSchedule

__all__ = ["WarpEPSimulation"]


class WarpEPSimulation(EPSolver):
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
    diffusivity : the diffusivity to simulate (default the configuration's; a calibrated
        configuration must be given it, :func:`mech2ep.sim.config.simulated_diffusivity`)

    Attributes
    ----------
    setup : the set-up (:class:`~mech2ep.sim.ep_setup.EPSetup`: model, heterogeneity,
        operator, dt, stimulus, fixed protocol), as on the NumPy path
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
        *,
        diffusivity: Diffusivity | tuple[float, float] | None = None,
    ) -> None:
        self.device = resolve_device(device)
        self.setup = setup = EPSetup(
            positions, volume, fiber, dp, config, protocol, diffusivity=diffusivity
        )
        wp = warp()
        n, where = setup.n, self.device
        n_states = setup.model.n_states
        rest = setup.model.rest_state()
        self._u_rest = float(rest[0])
        self._scar_index = np.flatnonzero(~setup.excitable).astype(np.int32)
        self._state = wp.zeros((n_states, n), dtype=wp.float32, device=where)
        self._u = self._state[0]  # a 1-D view of row 0 (u), contiguous
        self._stim = wp.zeros(n, dtype=wp.float32, device=where)
        self._gate = wp.array(
            np.broadcast_to(setup.het.gate_scale, (n,)).astype(np.float32),
            dtype=wp.float32,
            device=where,
        )
        self._rest = wp.array(rest.astype(np.float32), dtype=wp.float32, device=where)
        self._scar = wp.array(self._scar_index, dtype=wp.int32, device=where)
        self._rate = wp.zeros(n, dtype=wp.float32, device=where)
        self._first = wp.zeros(n, dtype=wp.float32, device=where)
        self._schedule = FrameSchedule(config.duration, config.dt_save, setup.dt)
        self._flags = wp.zeros(max(self._schedule.steps_per_frame, 1), dtype=wp.int32, device=where)
        self._diffusion = WarpDiffusion(setup.operator, where)
        self._launches: list[Any] | None = None  # the step's recorded launches, see _step
        self._s1s2 = config.protocol == "S1S2"
        self._inv_range = 1.0 / (setup.model.u_peak - self._u_rest)
        # Traffic of the last attempt (for tests and benchmarks): stimulus uploads, voltage
        # downloads and device-side ceased checks (each followed by a few bytes at a frame).
        self.uploads = self.downloads = self.device_checks = 0

    # ---- the steps the coupled loop (mech2ep.sim.loop) takes --------------------------------
    def start(self) -> None:
        """A fresh attempt: the set-up's resting state and protocol, on the device."""
        state, self._protocol = self.setup.fresh_attempt()
        n = self.setup.n
        self._state.assign(state.astype(np.float32))
        self._flags.zero_()
        self.uploads = self.downloads = self.device_checks = 0
        self._stim_host = np.zeros(n, dtype=np.float32)
        self._on: NDArray[np.int64] | None = None  # particles stimulated now (None: unset)
        self._checks = 0  # device ceased-checks since the last frame
        self._steps = 0  # steps taken in this attempt
        self._v = np.zeros(n)  # the last voltage downloaded
        self._v_now = False  # whether it is the voltage of the state now

    def voltage(self) -> NDArray[np.float64]:
        """The normalised voltage now (float64, 0 on scar): one device → host copy of u, at
        most once per step."""
        if not self._v_now:
            self._v, self._v_now = self._download(), True
        return self._v

    def advance(self, t: float, frame: bool) -> str | None:
        """Why the attempt is lost at t (ms), else one device step to t + dt and None.

        An S1 stimulus that did not capture, checked on the host at frames as on the NumPy
        path; S1S2 with no pulse pending: checked on the host at frames, between frames by a
        device flag per step, read after the step before the next frame or the end. The
        stimulus reads a downloaded voltage only while an S2 site watches it (else the last
        one: no site reads it)."""
        protocol = self._protocol
        if frame:
            cause = capture_failure(protocol, self.dp, t, self.voltage())
            if cause is not None:
                return cause
        if self._s1s2 and not protocol.pending():  # so no S2 site waits either
            if frame and self.voltage().max() < CEASED:
                return ceased_cause(self.config.duration)
            if not frame:
                self._flag_excited()
        self._stimulate(t, self.voltage() if protocol.watching() else self._v)
        self._step()
        self._v_now = False
        self._steps += 1
        steps, schedule = self._steps, self._schedule
        if schedule.frame_at(steps) is not None or steps == schedule.n_steps:
            return self._ceased_on_device()
        return None

    def _download(self) -> NDArray[np.float64]:
        """The normalised voltage of the device state (float64, 0 on scar)."""
        u = np.array(self._u.numpy(), dtype=np.float64)  # a copy, also on CPU
        v = self.setup.model.voltage(u[None, :])
        v[~self.setup.excitable] = 0.0
        self.downloads += 1
        return np.asarray(v, dtype=np.float64)

    def _flag_excited(self) -> None:
        """Launch this step's device check: its flag is set if any particle is excited."""
        warp().launch(
            _kernels().flag_excited,
            dim=self.setup.n,
            inputs=[self._u, self._u_rest, self._inv_range, CEASED, self._flags, self._checks],
            device=self.device,
        )
        self._checks += 1
        self.device_checks += 1

    def _ceased_on_device(self) -> str | None:
        """Why the attempt is lost if one device check since the last frame found no
        excitation (reads the flags), else None (and the flags start over)."""
        if not self._checks:
            return None
        flags = self._flags.numpy()[: self._checks]
        if np.any(flags == 0):  # excitation ceased at a step since the last frame
            return ceased_cause(self.config.duration)
        self._flags.zero_()
        self._checks = 0
        return None

    def _stimulate(self, t: float, voltage: NDArray[np.float64]) -> None:
        """The stimulus at t, uploaded when the set of stimulated particles changes."""
        active = self._protocol.active(t, voltage)
        if self._on is None or not np.array_equal(active, self._on):
            self._stim_host[:] = 0.0
            self._stim_host[active] = self.setup.amplitude
            self._stim.assign(self._stim_host)
            self.uploads += 1
            self._on = active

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
        from mech2ep.sim.kernels.diffusion import diffuse  # initialises Warp

        wp = warp()
        k, where, dt, n = _kernels(), self.device, self.dt, self.setup.n
        half = 0.5 * dt
        model = self.setup.model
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


def _kernels() -> Any:
    """The kernel module (imported late: importing it initialises Warp)."""
    from mech2ep.sim.kernels import ep

    return ep

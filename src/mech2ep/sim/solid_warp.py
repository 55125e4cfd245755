"""The SPH solid of :mod:`mech2ep.sim.solid` on a Warp device (float32).

Set-up (neighbours, correction matrices, time step) is the NumPy reference's; the state
(u, v), the stresses and the per-pair arrays live on the device. One sub-step is three
recorded launches: stress, then the forces by pair and the update (CPU), or the forces by
particle and the update (GPU; see :mod:`mech2ep.sim.kernels.solid`). Per call of
:meth:`WarpSolid.advance` the host uploads T_a (N floats) and reads two numbers (min det F,
max I₁) to check the state; the displacement comes back only when :attr:`positions` is read.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.sim._warp import resolve_device, warp
from mech2ep.sim.material import HolzapfelOgden, pk1_stress
from mech2ep.sim.neighbours import sum_by_row
from mech2ep.sim.solid import STRETCH_LIMIT, SolidConfig, SolidStepping, SPHSolid, check_state


class WarpSolid(SolidStepping):
    """The SPH solid of :class:`~mech2ep.sim.solid.SPHSolid` stepped by Warp kernels.

    The set-up is an :class:`~mech2ep.sim.solid.SPHSolid` (:attr:`host`: neighbours,
    corrections, masses, stable step), whose arrays are uploaded once; the state lives on the
    device only: read it with :meth:`displacement`, :meth:`velocity` and :attr:`positions`,
    write it with :meth:`set_state`, :meth:`set_tension` and :meth:`set_external`.

    ``by_pair``: sum the forces once per pair with atomic scatter (default on the CPU, where
    it is faster) instead of once per particle over all its pairs (default on a GPU: no
    atomics, deterministic).
    """

    def __init__(
        self,
        positions: NDArray[np.float64],
        volume: NDArray[np.float64],
        fiber: NDArray[np.float64],
        sheet: NDArray[np.float64],
        dp: float,
        config: SolidConfig,
        *,
        base: NDArray[np.bool_] | None = None,
        contractile: NDArray[np.bool_] | None = None,
        fixed: NDArray[np.bool_] | None = None,
        material: HolzapfelOgden | None = None,
        device: str | None = "cpu",
        by_pair: bool | None = None,
    ) -> None:
        self.device = resolve_device(device)
        self.by_pair = not self.device.startswith("cuda") if by_pair is None else by_pair
        host = SPHSolid(
            positions,
            volume,
            fiber,
            sheet,
            dp,
            config,
            base=base,
            contractile=contractile,
            fixed=fixed,
            material=material,
        )
        self.host = host
        # The set-up, shared with the host (read-only here).
        self.config, self.material, self.bulk, self.active = (
            host.config,
            host.material,
            host.bulk,
            host.active,
        )
        self.reference, self.volume, self.fiber, self.sheet = (
            host.reference,
            host.volume,
            host.fiber,
            host.sheet,
        )
        self.n, self.dp, self.neighbours, self.mass = host.n, host.dp, host.neighbours, host.mass
        self.base, self.contractile, self.fixed = host.base, host.contractile, host.fixed
        self.dt, self.omega_max = host.dt, host.omega_max
        self.external = np.zeros((self.n, 3))
        wp, where, nb = warp(), self.device, host.neighbours
        vj = host.volume[nb.index][:, None]

        def upload(data: NDArray[Any], dtype: Any) -> Any:
            host_type = np.int32 if dtype is wp.int32 else np.float32
            return wp.array(np.ascontiguousarray(data, dtype=host_type), dtype=dtype, device=where)

        g = vj * host.corrected
        offsets4, index4, g4 = pairs_in_fours(nb.offsets, nb.index, g)
        self._offsets4 = upload(offsets4, wp.int32)
        self._index4 = upload(index4, wp.vec4i)
        self._g4 = upload(g4, _k().mat43)
        self._g_sum = upload(sum_by_row(g, nb.offsets), wp.vec3)
        self._upload_force_pairs(upload, np.hstack([vj * host.gradient, host.visc_weight[:, None]]))
        self._fiber = upload(host.fiber, wp.vec3)
        self._sheet = upload(host.sheet, wp.vec3)
        self._bt = upload(host.correction.transpose(0, 2, 1), wp.mat33)
        self._volume = upload(host.volume, wp.float32)
        self._inv_mass = upload(1.0 / host.mass, wp.float32)
        self._spring = upload(host.spring, wp.float32)
        self._damping = upload(host.damping, wp.float32)
        self._free = upload(~host.fixed, wp.float32)
        self._external = upload(self.external, wp.vec3)
        self._params = upload(np.append(self.material.as_array(), self.bulk), wp.float32)
        n = self.n
        self._u = wp.zeros(n, dtype=wp.vec3, device=where)
        self._v = wp.zeros(n, dtype=wp.vec3, device=where)
        self._state = wp.zeros(n, dtype=_k().mat43, device=where)  # (P̃_i; v_i)
        self._jac = wp.zeros(n, dtype=wp.float32, device=where)
        self._inv1 = wp.zeros(n, dtype=wp.float32, device=where)
        self._bounds = wp.zeros(2, dtype=wp.float32, device=where)
        self._tension = wp.zeros(n, dtype=wp.float32, device=where)
        self._launches: dict[float, list[Any]] = {}
        self.reset()
        self._reset_bounds()

    def _upload_force_pairs(self, upload: Any, pair: NDArray[np.float64]) -> None:
        """The force kernels' pair arrays from pair = (V_j ∇_i W_ij, 2 V_j |W′_ij|/r_ij):
        pairs i < j times V_i (by pair), or every pair with Σ_k V_j ∇_i W_ij (by particle)."""
        wp, nb, n = warp(), self.neighbours, self.n
        if self.by_pair:
            up = nb.index > nb.row
            offsets_up = np.zeros(n + 1, dtype=np.int64)
            np.cumsum(np.bincount(nb.row[up], minlength=n), out=offsets_up[1:])
            self._offsets_up = upload(offsets_up, wp.int32)
            self._index_up = upload(nb.index[up], wp.int32)
            self._pair_up = upload(self.volume[nb.row[up], None] * pair[up], wp.vec4)
            self._force = wp.zeros(n, dtype=wp.vec3, device=self.device)
        else:
            self._offsets = upload(nb.offsets, wp.int32)
            self._index = upload(nb.index, wp.int32)
            self._pair = upload(pair, wp.vec4)
            self._gw_sum = upload(self.host.gradient_sum, wp.vec3)
            self._v_new = wp.zeros(n, dtype=wp.vec3, device=self.device)

    def reset(self) -> None:
        """Back to the reference configuration at rest, no tension."""
        self.tension = np.zeros(self.n)
        self.substeps = 0
        self.lag = 0.0  # ms the state trails the caller's clock (see advance(carry=True))
        self._u.zero_()
        self._v.zero_()
        self._tension.zero_()
        if self.by_pair:
            self._force.zero_()

    def set_state(self, u: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        """Put displacements and velocities (N, 3) on the device (tests, restarts)."""
        self._u.assign(np.asarray(u, dtype=np.float32))
        self._v.assign(np.asarray(v, dtype=np.float32))

    def set_external(self, force: NDArray[np.float64]) -> None:
        """Body force per reference volume (N, 3), kPa/mm, on the device."""
        self.external = np.asarray(force, dtype=np.float64)
        self._external.assign(self.external.astype(np.float32))

    def set_tension(self, tension: NDArray[np.float64]) -> None:
        """Put T_a (N,) kPa on the device."""
        self.tension = np.asarray(tension, dtype=np.float64)
        self._tension.assign(self.tension.astype(np.float32))

    @property
    def positions(self) -> NDArray[np.float64]:
        """Current positions, mm (one device → host copy of u)."""
        return self.reference + self.displacement()

    def deformation_gradient(self, u: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """F_i (N, 3, 3) for displacements u (default: the device's current state)."""
        return self.host.deformation_gradient(self.displacement() if u is None else u)

    def stress(self, f: NDArray[np.float64]) -> NDArray[np.float64]:
        """First Piola–Kirchhoff stress P_i (N, 3, 3) with the current T_a, kPa (host)."""
        return pk1_stress(f, self.fiber, self.sheet, self.material, self.bulk, self.tension)

    def displacement(self) -> NDArray[np.float64]:
        """Current u, (N, 3) mm."""
        return np.asarray(self._u.numpy(), dtype=np.float64)

    def velocity(self) -> NDArray[np.float64]:
        """Current v, (N, 3) mm/ms."""
        return np.asarray(self._v.numpy(), dtype=np.float64)

    def substep(self, dt: float) -> None:
        """One symplectic Euler step of dt ms on the device."""
        launches = self._launches.get(dt)
        if launches is None:
            launches = self._record(dt)
            # bounded: the first few step sizes (the stable step, equal sub-steps of a fixed
            # duration); later one-off sizes, such as most catch-up steps, are not kept
            if len(self._launches) < 4:
                self._launches[dt] = launches
        for command in launches:
            command.launch()
        self.substeps += 1

    def _check_after_advance(self) -> None:
        """One check per advance, from the bounds the stress kernel reduced on the device."""
        self.check_device()

    def check_device(self, t: float | None = None) -> None:
        """Raise MechanicsFailure if any sub-step since the last check went bad."""
        low, high = (float(b) for b in self._bounds.numpy())
        if not (low > 0 and high <= 3 * STRETCH_LIMIT**2):  # NaN fails both
            jac = self._jac.numpy().astype(np.float64)
            i1 = self._inv1.numpy().astype(np.float64)
            check_state(jac, i1, self.positions, t)
            check_state(np.array([low]), np.array([high]), self.reference[:1], t)
        self._reset_bounds()

    def _reset_bounds(self) -> None:
        warp().launch(_k().reset_bounds, dim=1, inputs=[self._bounds], device=self.device)

    def _record(self, dt: float) -> list[Any]:
        wp, k, n, where = warp(), _k(), self.n, self.device

        def record(kernel: Any, inputs: list[Any]) -> Any:
            return wp.launch(kernel, dim=n, inputs=inputs, device=where, record_cmd=True)

        stress = record(
            k.solid_stress,
            [
                self._offsets4,
                self._index4,
                self._g4,
                self._g_sum,
                self._u,
                self._fiber,
                self._sheet,
                self._bt,
                self._tension,
                self._params,
                self._v,
                self._state,
                self._jac,
                self._inv1,
                self._bounds,
            ],
        )
        eta = float(self.config.viscosity)
        local = [self._volume, self._inv_mass, self._spring, self._damping, self._external]
        if self.by_pair:
            return [
                stress,
                record(
                    k.solid_pair_forces,
                    [
                        self._offsets_up,
                        self._index_up,
                        self._pair_up,
                        self._state,
                        eta,
                        self._force,
                    ],
                ),
                record(
                    k.solid_finish,
                    [self._force, *local, self._free, float(dt), self._u, self._v],
                ),
            ]
        return [
            stress,
            record(
                k.solid_velocity,
                [
                    self._offsets,
                    self._index,
                    self._pair,
                    self._gw_sum,
                    self._state,
                    self._u,
                    *local,
                    self._free,
                    eta,
                    float(dt),
                    self._v_new,
                ],
            ),
            record(k.solid_move, [self._u, self._v, self._v_new, float(dt)]),
        ]


def pairs_in_fours(
    offsets: NDArray[np.int64], index: NDArray[np.int64], values: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """A CSR pair list regrouped four pairs at a time for kernels that read vec4 blocks.

    Row i's pairs fill ⌈n_i/4⌉ groups; the slots left over point at i itself with zero values
    (a zero value adds nothing). Returns the group offsets (N + 1,), the neighbour
    indices (G, 4) and the values (G, 4, …).
    """
    n = len(offsets) - 1
    counts = np.diff(offsets)
    groups = (counts + 3) // 4
    offsets4 = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(groups, out=offsets4[1:])
    slot = np.arange(len(index)) - np.repeat(offsets[:-1], counts)  # position within its row
    group = np.repeat(offsets4[:-1], counts) + slot // 4
    index4 = np.repeat(np.arange(n), 4 * groups).reshape(-1, 4)
    index4[group, slot % 4] = index
    values4 = np.zeros((len(index4), 4, *values.shape[1:]))
    values4[group, slot % 4] = values
    return offsets4, index4, values4


def _k() -> Any:
    from mech2ep.sim.kernels import solid

    return solid

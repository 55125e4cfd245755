"""Total-Lagrangian SPH solid: the heart's mechanics on particles (NumPy/SciPy reference).

Everything is measured in the reference configuration X (neighbours, kernel gradients and the
correction matrices B_i are built once, as SPHinXsys does). With the displacement u = x − X:

    F_i = I + Σ_j V_j (u_j − u_i) ⊗ g_ij,   g_ij = B_iᵀ ∇_i W_ij           (exact for affine u)
    f_i = Σ_j V_i V_j (P_i B_iᵀ + P_j B_jᵀ) ∇_i W_ij                        (= −∂Π/∂x_i)
        + η V_i Σ_j 2 V_j |W′_ij| / r_ij (v_j − v_i)                     (viscosity, η∇²v)
        − V_i (k_b u_i + c_b v_i)   on the base layer           (visco-elastic medium)
        − c_d V_i v_i                                              (drag of the surroundings)
    m_i v̇_i = f_i,  u̇_i = v_i     (symplectic Euler at a fraction of its stability limit)

The force is the exact gradient of the discrete strain energy Π = Σ_i V_i W(F_i), so it
conserves linear momentum and, without viscosity, energy. The viscous term is the only
damping: it vanishes at rest (it never moves an equilibrium) and for rigid translation, and it
is what damps the zero-energy (checkerboard) modes of the summation gradient — no hourglass
stiffness is added. The base medium's dashpot and the optional drag act on absolute velocity
and also vanish at rest. Units: mm, ms, kPa; density in kPa·ms²/mm².
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from numpy.typing import NDArray
from pydantic import Field, field_validator

from mech2ep.config import Strict
from mech2ep.errors import Mech2epError
from mech2ep.registry import DEFAULT_MATERIAL, MaterialName
from mech2ep.sim.active import ActiveTension
from mech2ep.sim.material import DENSITY, POISSON, HolzapfelOgden, bulk_modulus, get_material
from mech2ep.sim.material import pk1_stress as _pk1
from mech2ep.sim.neighbours import build_neighbours, clamped_correction

#: A deformation with a principal stretch above this (I₁ > 3 · STRETCH_LIMIT²) is runaway.
STRETCH_LIMIT = 4.0


Finite = Annotated[float, Field(allow_inf_nan=False)]


class SolidConfig(Strict):
    """The mechanics of one simulation (YAML section ``mechanics``). Units: mm, ms, kPa.

    The defaults of ``max_bulk_modulus``, ``tension_scale`` and ``mass_scaling`` are measured
    speed and scale choices, documented with their effect in docs/mechanics.md and
    docs/decisions.md.
    """

    material: MaterialName = Field(
        default=DEFAULT_MATERIAL, description="Table 2 passive parameter set"
    )
    k_a: Finite = Field(default=1.0, gt=0, description="scale of a, a_f, a_s, a_fs (0.8-1.2)")
    young: Finite = Field(default=10.0, gt=0, description="E, kPa (5-15): μ_k = E/(3(1 − 2ν))")
    poisson: Finite = Field(default=POISSON, gt=-1, lt=0.5, description="ν (paper: 0.4995)")
    max_bulk_modulus: Finite | None = Field(
        default=833.0,
        gt=0,
        description="kPa; a larger bulk modulus from E and ν is lowered to it (null: never)",
    )
    k_t: Finite = Field(default=100.0, ge=0, description="active tension parameter k_T (80-120)")
    tension_scale: Finite = Field(
        default=0.1, ge=0, description="kPa of T_a per unit of k_T u (the paper's simulator's)"
    )
    density: Finite = Field(default=DENSITY, gt=0, description="ρ, kPa·ms²/mm² (1.06)")
    viscosity: Finite = Field(default=10.0, ge=0, description="η of the damping η∇²v, kPa·ms")
    base_stiffness: Finite = Field(
        default=50.0, ge=0, description="k_b of the medium holding the base, kPa/mm"
    )
    base_damping: Finite | None = Field(
        default=None, ge=0, description="kPa·ms/mm (default: critical, 2√(k_b ρ))"
    )
    drag: Finite = Field(default=0.3, ge=0, description="drag of the surroundings, kPa·ms/mm")
    mass_scaling: Finite = Field(default=4.0, gt=0, description="factor on every mass (1 physical)")
    cfl: Finite = Field(default=0.9, gt=0, lt=1, description="fraction of the stable step 2/ω_max")
    correction_floor: Finite = Field(
        default=0.3, gt=0, le=1, description="lower bound on the correction's eigenvalues"
    )
    h_over_dp: Finite = Field(default=1.3, gt=0, description="smoothing length over dp")

    @field_validator("material", mode="before")
    @classmethod
    def _lower(cls, value: Any) -> Any:
        return value.lower() if isinstance(value, str) else value

    @property
    def base_dashpot(self) -> float:
        """Damping of the base medium, kPa·ms/mm."""
        if self.base_damping is not None:
            return self.base_damping
        return 2.0 * math.sqrt(self.base_stiffness * self.density)

    @property
    def passive(self) -> HolzapfelOgden:
        """The scaled Holzapfel–Ogden parameters."""
        return get_material(self.material).scaled(self.k_a)

    @property
    def bulk(self) -> float:
        """Bulk modulus μ_k the solver uses, kPa: E/(3(1 − 2ν)), at most max_bulk_modulus."""
        physical = bulk_modulus(self.young, self.poisson)
        cap = self.max_bulk_modulus
        return physical if cap is None else min(physical, cap)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready parameters."""
        return self.model_dump(mode="json")


class MechanicsFailure(Mech2epError):
    """The solid became invalid (NaN, inverted or runaway particle)."""


class SolidStepping:
    """The time stepping both solids share: T_a from the voltage, then sub-steps of the
    stable step, with the remainder carried (see :meth:`advance`).

    Subclasses provide ``dt``, ``active``, ``contractile``, :meth:`substep`,
    :meth:`set_tension` and :meth:`_check_after_advance`.
    """

    dt: float
    active: ActiveTension
    contractile: NDArray[np.bool_]
    base: NDArray[np.bool_]
    tension: NDArray[np.float64]
    substeps: int
    lag: float

    bulk: float
    reference: NDArray[np.float64]

    def deformation_gradient(self, u: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """F_i (N, 3, 3) for displacements u (default: the current state)."""
        raise NotImplementedError

    def reset(self) -> None:
        """Back to the reference configuration at rest, no tension."""
        raise NotImplementedError

    @property
    def positions(self) -> NDArray[np.float64]:
        """Current positions, mm."""
        raise NotImplementedError

    def substep(self, dt: float) -> None:
        """One step of dt ms."""
        raise NotImplementedError

    def set_tension(self, tension: NDArray[np.float64]) -> None:
        """Set T_a (N,), kPa."""
        raise NotImplementedError

    def _check_after_advance(self) -> None:
        raise NotImplementedError

    def advance(
        self,
        duration: float,
        voltage: NDArray[np.float64] | None = None,
        *,
        carry: bool = False,
    ) -> int:
        """Update T_a from the normalised voltage (held over ``duration``), then sub-cycle the
        mechanics over ``duration`` ms; returns the number of sub-steps.

        By default the steps are equal, ≤ the stable step, and end exactly at the end of
        ``duration``. With ``carry`` every step is the stable step itself and the remainder
        (< one step) is carried into the next call, so a sequence of short calls (the EP steps)
        costs ⌈total/dt⌉ steps instead of one rounded-up count per call; :attr:`lag` is then
        the time the state trails the caller's clock and :meth:`catch_up` integrates it.
        """
        if voltage is not None:
            u = np.where(self.contractile, voltage, 0.0)
            self.set_tension(self.active.step(self.tension, u, duration))
        if carry:
            self.lag += duration
            n = math.floor(self.lag / self.dt + 1e-9)
            for _ in range(n):
                self.substep(self.dt)
            self.lag = max(self.lag - n * self.dt, 0.0)
        else:
            total, self.lag = self.lag + duration, 0.0
            n = max(1, math.ceil(total / self.dt - 1e-9))
            for _ in range(n):
                self.substep(total / n)
        self._check_after_advance()
        return n

    def catch_up(self) -> int:
        """Integrate the time carried by :meth:`advance` (one short step); returns 0 or 1."""
        if self.lag <= 1e-9 * self.dt:
            self.lag = 0.0
            return 0
        self.substep(self.lag)
        self.lag = 0.0
        self._check_after_advance()
        return 1


class SPHSolid(SolidStepping):
    """The SPH solid of a heart or a test body; NumPy/SciPy float64 stepping.

    Parameters
    ----------
    positions, volume : (N, 3) reference positions, mm; (N,) volumes, mm³
    fiber, sheet : (N, 3) unit reference directions f₀, s₀
    dp : particle spacing, mm
    config : the parameters
    base : (N,) bool, particles held by the elastic medium (default: none)
    contractile : (N,) bool, particles that develop active tension (default: all; scar: no)
    fixed : (N,) bool, particles held at their reference position (Dirichlet; tests)
    material : a passive parameter set other than ``config.material`` (tests: an isotropic law)

    Attributes
    ----------
    external : (N, 3) body force per reference volume, kPa/mm (default 0; e.g. ρ g in tests)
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
    ) -> None:
        self.config = config
        self.material = config.passive if material is None else material
        self.bulk = config.bulk
        self.active = ActiveTension(k_t=config.k_t * config.tension_scale)
        self.reference = np.asarray(positions, dtype=np.float64)
        self.volume = np.asarray(volume, dtype=np.float64)
        self.fiber = np.asarray(fiber, dtype=np.float64)
        self.sheet = np.asarray(sheet, dtype=np.float64)
        self.n = n = len(self.reference)
        self.dp = dp
        self.base = np.zeros(n, bool) if base is None else np.asarray(base, bool)
        self.contractile = np.ones(n, bool) if contractile is None else np.asarray(contractile)
        self.fixed = np.zeros(n, bool) if fixed is None else np.asarray(fixed, bool)
        self.external = np.zeros((n, 3))
        nb = build_neighbours(self.reference, dp, h_over_dp=config.h_over_dp)
        self.neighbours = nb
        self.correction = clamped_correction(nb, self.volume, config.correction_floor)  # B_i
        self.gradient = nb.gradient_of_kernel()  # ∇_i W_ij, (P, 3)
        # g_ij = B_iᵀ ∇_i W_ij: the corrected gradient F is built from
        self.corrected = np.einsum("pba,pb->pa", self.correction[nb.row], self.gradient)
        self.visc_weight = 2.0 * self.volume[nb.index] * np.abs(nb.dwdr) / nb.distance
        self.mass = config.density * config.mass_scaling * self.volume
        self.spring = np.where(self.base, config.base_stiffness, 0.0)
        self.damping = config.drag + np.where(self.base, config.base_dashpot, 0.0)
        self._build_operators()
        self.dt = self.stable_dt()
        self.reset()

    # ---- state -------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the reference configuration at rest, no tension."""
        self.u = np.zeros((self.n, 3))
        self.v = np.zeros((self.n, 3))
        self.tension = np.zeros(self.n)
        self.substeps = 0
        self.lag = 0.0  # ms the state trails the caller's clock (see advance(carry=True))

    @property
    def positions(self) -> NDArray[np.float64]:
        """Current positions x = X + u, mm."""
        return self.reference + self.u

    # ---- time step ---------------------------------------------------------------------
    def stable_dt(self) -> float:
        """The step of the elastic, viscous and spring limits, ms.

        Elastic: cfl · 2/ω_max, with ω_max² the largest eigenvalue of M⁻¹K (K the stiffness
        of the discrete solid about the reference state, M the lumped masses), found by
        Lanczos iteration on the force operator itself — so the limit accounts for the
        correction matrices of thin walls, where the textbook h/c estimate is not safe.
        Symplectic Euler is stable for dt < 2/ω_max; cfl < 1 leaves room for the stiffening
        of the exponential law at finite strain. Viscous: half the explicit bound 2/λ_max of
        the damping operator (Gershgorin). Springs: an eighth of the period, π/(4ω). The
        local dashpots are implicit and set no limit.
        """
        cfg = self.config
        rho = cfg.density * cfg.mass_scaling
        self.omega_max = self._highest_frequency()
        limits = [cfg.cfl * 2.0 / self.omega_max]
        if cfg.viscosity > 0 and self.neighbours.n_pairs:
            row_sum = np.bincount(
                self.neighbours.row, weights=self.visc_weight, minlength=self.n
            ).max()
            limits.append(rho / (cfg.viscosity * 2.0 * row_sum))
        if cfg.base_stiffness > 0 and self.base.any():
            limits.append(0.25 * math.pi / math.sqrt(cfg.base_stiffness / rho))
        return min(limits)

    def _highest_frequency(self) -> float:
        """ω_max of the undamped solid about the reference state, rad/ms (Lanczos, 0.1 %)."""
        scale = 1.0 / np.sqrt(self.mass)[:, None]
        eps = 1e-6
        tension = np.zeros(self.n)

        def stiffness(x: NDArray[np.float64]) -> NDArray[np.float64]:
            u = eps * scale * x.reshape(-1, 3)
            f = self.deformation_gradient(u)
            p = _pk1(f, self.fiber, self.sheet, self.material, self.bulk, tension)
            return (-scale * self.internal_force(p) / eps).ravel()

        size = 3 * self.n
        op = sla.LinearOperator((size, size), matvec=stiffness, dtype=np.float64)
        start = np.random.default_rng(0).standard_normal(size)
        top = sla.eigsh(op, k=1, which="LA", tol=1e-3, v0=start, return_eigenvectors=False)
        return math.sqrt(max(float(top[0]), 1e-30))

    # ---- operators ---------------------------------------------------------------------
    def _build_operators(self) -> None:
        """Sparse matrices of the pair sums (float64 reference path)."""
        nb, n = self.neighbours, self.n
        vj = self.volume[nb.index]

        def pair_matrix(values: NDArray[np.float64]) -> sp.csr_matrix:
            """Σ_j values_ij (w_j − w_i) as a matrix."""
            a = sp.csr_matrix((values, (nb.row, nb.index)), shape=(n, n))
            return (a - sp.diags(np.asarray(a.sum(axis=1)).ravel())).tocsr()

        self._grad_f = [pair_matrix(vj * self.corrected[:, b]) for b in range(3)]
        self._grad_w = [
            sp.csr_matrix((vj * self.gradient[:, b], (nb.row, nb.index)), shape=(n, n))
            for b in range(3)
        ]
        self.gradient_sum = np.stack(
            [np.asarray(m.sum(axis=1)).ravel() for m in self._grad_w], axis=1
        )
        self._laplacian = pair_matrix(self.visc_weight)

    def deformation_gradient(self, u: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """F_i (N, 3, 3) for displacements u (default: the current state)."""
        u = self.u if u is None else u
        f = np.empty((self.n, 3, 3))
        for b in range(3):
            f[:, :, b] = self._grad_f[b] @ u
        f += np.eye(3)
        return f

    def stress(self, f: NDArray[np.float64]) -> NDArray[np.float64]:
        """First Piola–Kirchhoff stress P_i (N, 3, 3) incl. active tension, kPa."""
        return _pk1(f, self.fiber, self.sheet, self.material, self.bulk, self.tension)

    def internal_force(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """f_i = Σ_j V_i V_j (P̃_i + P̃_j) ∇_i W_ij with P̃ = P Bᵀ, (N, 3) kPa·mm²."""
        pt = np.einsum("nab,ncb->nac", p, self.correction)
        out = np.einsum("nab,nb->na", pt, self.gradient_sum)
        for b in range(3):
            out += self._grad_w[b] @ pt[:, :, b]
        return out * self.volume[:, None]

    def force(self) -> NDArray[np.float64]:
        """Force on every particle now, kPa·mm²: internal, viscous, springs, external (the
        local dashpots are applied implicitly in :meth:`substep`)."""
        f = self.deformation_gradient()
        self.check(f)
        total = self.internal_force(self.stress(f))
        if self.config.viscosity > 0:
            total += self.config.viscosity * self.volume[:, None] * (self._laplacian @ self.v)
        total -= (self.spring * self.volume)[:, None] * self.u
        total += self.volume[:, None] * self.external
        return total

    # ---- stepping ----------------------------------------------------------------------
    def substep(self, dt: float) -> None:
        """One symplectic Euler step of dt ms; the local dashpots (drag, base) implicitly:
        v ← (v + dt f/m) / (1 + dt c V/m), stable for any c."""
        relax = 1.0 + dt * self.damping * self.volume / self.mass
        self.v += dt * self.force() / self.mass[:, None]
        self.v /= relax[:, None]
        self.v[self.fixed] = 0.0
        self.u += dt * self.v
        self.substeps += 1

    def set_tension(self, tension: NDArray[np.float64]) -> None:
        """Set T_a (N,), kPa."""
        self.tension = np.asarray(tension, dtype=np.float64)

    def _check_after_advance(self) -> None:
        """Nothing here: this path checks the state at every force evaluation."""

    def check(self, f: NDArray[np.float64], t: float | None = None) -> None:
        """Raise :class:`MechanicsFailure` on NaN, det F ≤ 0 or runaway stretch."""
        j = np.linalg.det(f)
        i1 = np.einsum("nab,nab->n", f, f)
        check_state(j, i1, self.positions, t)


def check_state(
    j: NDArray[Any], i1: NDArray[Any], positions: NDArray[Any], t: float | None = None
) -> None:
    """The failure rules shared by both paths; names the first bad particle and the time."""
    when = "" if t is None else f" at t = {t:.2f} ms"
    bad = ~np.isfinite(j) | ~np.isfinite(i1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise MechanicsFailure(f"mechanics diverged{when}: NaN at particle {i}")
    if (j <= 0).any():
        i = int(np.argmin(j))
        raise MechanicsFailure(
            f"mechanics failed{when}: particle {i} inverted (det F = {j[i]:.3g}) near "
            f"{np.round(positions[i], 1).tolist()} mm; try a smaller --dp or a stiffer material"
        )
    if (i1 > 3 * STRETCH_LIMIT**2).any():
        i = int(np.argmax(i1))
        raise MechanicsFailure(
            f"mechanics failed{when}: runaway stretch at particle {i} (I1 = {i1[i]:.3g})"
        )

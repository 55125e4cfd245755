"""Quasi-static nonlinear solid mechanics of the FEM model: Holzapfel–Ogden passive law plus
Nash–Panfilov active stress on P1 tetrahedra, total Lagrangian, one quadrature point, without
volumetric locking.

Total potential energy (mm, kPa; kPa·mm³ = µJ)::

    Π(x) = Σ_e V_e [W_dev(F_e) + T_e (I₄f,e − 1)/2] + Σ_a V_a U(J_a) + Σ_base k_b V_a |u_a|²/2

* W_dev, U(J) = κ (ln J)²/2 and P_dev: :mod:`mech2ep.fem.material`; T_e the element mean of the
  nodal tension (zero at scar nodes); the last term only with ``boundary="elastic"``.
* Volumetric part: the average nodal pressure tetrahedron (Bonet & Burton 1998; Bonet, Marriott
  & Hassan 2001): J_a = v_a / V_a with v_a = Σ_{e∋a} v_e / 4 the current and V_a the reference
  nodal volume. Its gradient is Gᵀ U′(J_a) with the sparse G (N × 3N, row a = ∂v_a/∂x); the
  exact Hessian is Gᵀ diag(U″(J_a)/V_a) G + Σ_e (Σ_{a∈e} U′(J_a)/4) ∂²v_e/∂x², with
  ∂v_e/∂x_b = V_e cof(F_e) ∇N_b and ∂cof_ij/∂F_kl = ε_ikn ε_jlq F_nq. The linear system is
  solved in the equivalent augmented form [[K, Gᵀ], [G, −diag(V_a/U″)]] (the pressure
  increments as unknowns), which keeps the sparsity of K instead of GᵀDG's two-ring stencil.
  ``volumetric="element"`` is the plain P1 penalty (U of the element's own J), which locks:
  kept for the comparison in the tests.
* Element tangents: the exact ∂P/∂F of :func:`mech2ep.fem.material.pk1_tangent` (closed form;
  the complex-step derivative of :func:`~mech2ep.fem.material.pk1_tangent_complex` checks it).
* Newton–Raphson on displacements and nodal pressures together (the perturbed Lagrangian, full
  steps; :meth:`QuasiStaticSolid._newton_mixed`), falling back, and for the element penalty
  always, to Newton on displacements with a line search on the energy along the step (the full
  step where the directional derivative has dropped to half, else its root by Illinois secant
  steps); converged when the residual of Π is ≤ tol times the internal-force magnitude (norm
  of the assembled absolute element forces) and the last increment ≤ √tol · h. A step that
  fails (no convergence in ``max_iterations``, an inverted element) is retried as two half
  steps of the tension (and prescribed displacement) increment, down to 1/64; then a one-line
  Mech2epError.
* Linear solver: the augmented system is ordered by METIS's nested dissection of the mesh's
  node graph (the unknowns of a node together) and factorised by
  SuperLU without pivoting (the matrix is quasi-definite near equilibrium), or by PARDISO where
  MKL is installed (:mod:`mech2ep.fem.direct`); the factorisation is
  reused across Newton iterations and solves as the preconditioner of GMRES on the current
  tangent (Jacobian reuse) to a relative residual of ``krylov_rtol`` (inexact Newton), and
  refreshed when GMRES needs more than ``krylov_iterations``.
* Boundary conditions: ``"horizontal"`` (the paper's FEM): u_z = 0 on the base nodes, free in
  the horizontal plane; the three rigid horizontal motions (x, y translation and rotation about
  z) are removed exactly by the conditions Σ_base u_x = Σ_base u_y = 0 and
  Σ_base ((X−c) × (x−c))·e_z = 0 (c the base's reference centroid), i.e. the least-squares
  (Procrustes) rigid motion of the base's current positions onto the reference ones is the
  identity. The energy is invariant under these motions and no external load has a horizontal
  force or a moment about z, so their Lagrange multipliers vanish at equilibrium: the solver
  instead holds three "pin" components (u_x, u_y of the base node nearest the centroid, one
  component of the farthest base node) during Newton, which fixes the gauge without changing
  the equilibrium, and then applies the exact finite rigid motion (rotation about z and
  translation) that satisfies the three conditions. ``"elastic"`` (the SPH convention): a
  spring −k_b V_a u_a on every base node, which holds all rigid modes.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError
from mech2ep.fem import p1
from mech2ep.fem.box import box_mesh
from mech2ep.fem.direct import DirectSolver, resolve_solver
from mech2ep.fem.material import (
    bulk_modulus,
    cofactor,
    dcofactor,
    get_material,
    pk1,
    pk1_tangent,
    strain_energy,
    volumetric,
)

__all__ = ["BOUNDARIES", "MechanicsOptions", "QuasiStaticSolid", "active_bar"]

BOUNDARIES = ("horizontal", "elastic")
VOLUMETRIC = ("nodal", "element")
#: GMRES iterations on a stale factorisation before refactorising, by solver (measured).
_KRYLOV_ITERATIONS = {"superlu": 10, "pardiso": 1}
#: How many times a failing load step is halved before giving up (1/64 of the increment).
_MAX_SPLITS = 6


@dataclass(frozen=True)
class MechanicsOptions:
    """Options of :class:`QuasiStaticSolid` (kPa, kPa/mm).

    ``volumetric``: ``"nodal"`` (average nodal pressure, locking-free; default) or
    ``"element"`` (plain P1 penalty with each element's J: locks; for comparisons only).
    """

    material: str = "goktepe"
    k_a: float = 1.0
    young: float = 10.0
    poisson: float = 0.4995
    boundary: str = "horizontal"
    base_stiffness: float = 50.0
    tol: float = 1e-8
    max_iterations: int = 25
    #: GMRES, preconditioned by the last factorisation, stops at this relative residual
    #: (inexact Newton: the step needs only to be accurate enough for Newton's convergence,
    #: which is judged on the true residual) ...
    krylov_rtol: float = 1e-6
    #: ... or after this many iterations, when the tangent is refactorised (None: by the
    #: solver's cost of a factorisation against a solve: 10 for SuperLU, 1 for PARDISO;
    #: docs/benchmarks.md "FEM mechanics replayed")
    krylov_iterations: int | None = None
    volumetric: str = "nodal"
    #: sparse direct factorisation of the tangent (:mod:`mech2ep.fem.direct`): ``"auto"``
    #: (PARDISO where MKL is installed, else SuperLU), ``"superlu"`` or ``"pardiso"``
    linear_solver: str = "auto"
    #: damping of the motion between solves (0: the paper's quasi-static FEM), as the SPH
    #: solid's: drag of the surroundings c_d (kPa·ms/mm², force −c_d v per volume) and the
    #: viscosity η of η∇²v (kPa·ms), by backward Euler over each solve's ``interval``
    drag: float = 0.0
    viscosity: float = 0.0

    def __post_init__(self) -> None:
        get_material(self.material).scaled(self.k_a)
        bulk_modulus(self.young, self.poisson)
        if self.boundary not in BOUNDARIES:
            raise Mech2epError(
                f"boundary {self.boundary!r}: unknown; choose one of {', '.join(BOUNDARIES)}"
            )
        if not (math.isfinite(self.base_stiffness) and self.base_stiffness >= 0):
            raise Mech2epError(f"base_stiffness = {self.base_stiffness} kPa/mm must be ≥ 0")
        if not (math.isfinite(self.tol) and 0 < self.tol < 1):
            raise Mech2epError(f"tol = {self.tol} must be in (0, 1)")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise Mech2epError(f"max_iterations = {self.max_iterations} must be an integer ≥ 1")
        resolve_solver(self.linear_solver)
        for name in ("drag", "viscosity"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise Mech2epError(f"{name} = {value} must be ≥ 0")
        if self.volumetric not in VOLUMETRIC:
            raise Mech2epError(
                f"volumetric {self.volumetric!r}: unknown; choose one of {', '.join(VOLUMETRIC)}"
            )


@dataclass
class _Pattern:
    """A fixed CSR sparsity pattern and where every element entry lands in it."""

    shape: tuple[int, int]
    indptr: NDArray[np.int64]
    indices: NDArray[np.int64]
    where: NDArray[np.int64]
    rows: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))

    @classmethod
    def build(
        cls, rows: NDArray[np.int64], cols: NDArray[np.int64], shape: tuple[int, int]
    ) -> _Pattern:
        key = rows.astype(np.int64) * shape[1] + cols
        unique, where = np.unique(key, return_inverse=True)
        r, c = np.divmod(unique, shape[1])
        indptr = np.searchsorted(r, np.arange(shape[0] + 1)).astype(np.int64)
        return cls(shape, indptr, c.astype(np.int64), where.astype(np.int64), r.astype(np.int64))

    def matrix_pattern(self) -> sp.csc_matrix:
        """The pattern as a CSC matrix of ones (the CSR arrays of a symmetric pattern)."""
        return sp.csc_matrix(
            (np.ones(len(self.indices)), self.indices, self.indptr), shape=self.shape
        )

    def matrix(self, values: NDArray[np.float64]) -> sp.csr_matrix:
        data = np.bincount(self.where, weights=values.ravel(), minlength=len(self.indices))
        return sp.csr_matrix((data, self.indices, self.indptr), shape=self.shape)


def _unit(v: NDArray[np.float64], what: str) -> NDArray[np.float64]:
    norm = np.linalg.norm(v, axis=1)
    if np.any(~np.isfinite(norm)) or np.any(norm < 1e-8):
        raise Mech2epError(f"{what}: {int((~(norm >= 1e-8)).sum())} elements with no direction")
    return np.asarray(v / norm[:, None])


def _element_directions(
    values: NDArray[np.float64], tets: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Mean of the four nodal vectors, each sign-aligned with the first (a fibre and its
    negative are one fibre), not normalised."""
    v = values[tets]  # (M, 4, 3)
    sign = np.where(np.einsum("mak,mk->ma", v, v[:, 0]) < 0, -1.0, 1.0)
    return np.asarray((v * sign[:, :, None]).sum(axis=1))


class QuasiStaticSolid:
    """Quasi-static equilibrium of a P1 tetrahedral body under active fibre tension.

    nodes (N, 3) mm, tets (M, 4), fiber and sheet (N, 3) nodal directions, base (N,) bool,
    scar: (N,) bool nodes (tension zero there before the element average) or (M,) bool
    elements (tension zero on them), or None.

    Element fibres: the mean of the four nodal fibres (signs aligned to the first node's),
    normalised; element sheets the same, then made orthogonal to the fibre (Gram–Schmidt) and
    normalised.
    """

    def __init__(
        self,
        nodes: NDArray[np.float64],
        tets: NDArray[np.int64],
        fiber: NDArray[np.float64],
        sheet: NDArray[np.float64],
        base: NDArray[np.bool_],
        options: MechanicsOptions,
        scar: NDArray[np.bool_] | None = None,
    ) -> None:
        nodes = np.asarray(nodes, dtype=np.float64)
        tets = np.asarray(tets, dtype=np.int64)
        n = len(nodes)
        if nodes.ndim != 2 or nodes.shape[1] != 3 or not np.all(np.isfinite(nodes)):
            raise Mech2epError(f"nodes: shape {nodes.shape} must be (N, 3) and finite")
        if tets.ndim != 2 or tets.shape[1] != 4 or len(tets) == 0:
            raise Mech2epError(f"tets: shape {tets.shape} must be (M, 4), M > 0")
        if tets.min() < 0 or tets.max() >= n:
            raise Mech2epError(f"tets: node indices must be in [0, {n})")
        for name, arr in (("fiber", fiber), ("sheet", sheet)):
            if np.shape(arr) != (n, 3):
                raise Mech2epError(f"{name}: shape {np.shape(arr)} must be ({n}, 3)")
        base = np.asarray(base, dtype=bool)
        if base.shape != (n,):
            raise Mech2epError(f"base: shape {base.shape} must be ({n},)")
        self.options = options
        self.nodes = nodes
        self.tets = p1.oriented(nodes, tets)
        self.grad, self.volume = p1.gradients(nodes, self.tets)
        m = len(self.tets)
        self.material = get_material(options.material).scaled(options.k_a)
        self.kappa = bulk_modulus(options.young, options.poisson)
        self.nodal_volume = p1.nodal_volumes(n, self.tets, self.volume)
        self.base = base
        # element directions
        f0 = _unit(_element_directions(np.asarray(fiber, np.float64), self.tets), "fiber")
        s0 = _element_directions(np.asarray(sheet, np.float64), self.tets)
        s0 = _unit(s0 - np.einsum("mk,mk->m", s0, f0)[:, None] * f0, "sheet")
        self.f0, self.s0 = f0, s0
        # active tension weights: (M, 4) so that T_e = weights · T_nodes
        weight = np.full((m, 4), 0.25)
        if scar is not None:
            scar = np.asarray(scar, dtype=bool)
            if scar.shape == (n,):
                weight *= ~scar[self.tets]
            elif scar.shape == (m,):
                weight[scar] = 0.0
            else:
                raise Mech2epError(
                    f"scar: shape {scar.shape} must be ({n},) nodes or ({m},) elements"
                )
        self._weight = weight
        # degrees of freedom: 3a + i
        ndof = 3 * n
        self.fixed = np.zeros(ndof, bool)  # prescribed (target values)
        self.target = np.zeros(ndof)
        self.spring = np.zeros(ndof)
        self._pins = np.zeros(0, np.int64)
        if options.boundary == "horizontal":
            if not base.any():
                raise Mech2epError("base: no nodes marked; boundary 'horizontal' needs the base")
            self.fixed[3 * np.flatnonzero(base) + 2] = True
            if options.drag == 0:  # with drag the surroundings hold the horizontal rigid motions
                self._pins = _gauge_pins(nodes, base)
        else:
            self.spring = np.repeat(
                np.where(base, options.base_stiffness * self.nodal_volume, 0.0), 3
            )
        self.u = np.zeros((n, 3))
        self.tension = np.zeros(m)
        # damping: per-DOF drag c_d V_a/Δt, viscosity η/Δt, relative to the last solve's u
        self._u_last = np.zeros(3 * n)
        self._drag_dof = np.zeros(3 * n)
        self._viscous = 0.0
        self._viscous_block: NDArray[np.float64] | None = None
        if options.viscosity > 0:  # V_e ∇N_a·∇N_b δ_ik, (M, 12, 12)
            lap = np.einsum("m,maj,mbj->mab", self.volume, self.grad, self.grad)
            self._viscous_block = np.einsum("mab,ik->maibk", lap, np.eye(3)).reshape(m, 12, 12)
        self.h = float((6.0 * np.mean(self.volume)) ** (1.0 / 3.0))
        a_i = (3 * self.tets[:, :, None] + np.arange(3)).reshape(m, 12)
        self._dof_of = a_i
        self._strain_map = np.zeros((m, 9, 12))  # B of K_e = V Bᵀ A B (constant)
        for k in range(3):
            self._strain_map[:, 3 * k : 3 * k + 3, k::3] = self.grad.transpose(0, 2, 1)
        self._build_system()
        self._direct = DirectSolver(options.linear_solver, self._system.matrix_pattern())
        #: the factorisation in use, ``"auto"`` resolved (the store's provenance says it)
        self.linear_solver = self._direct.name
        self._krylov_iterations = (
            options.krylov_iterations or _KRYLOV_ITERATIONS[self.linear_solver]
        )
        self._mask: NDArray[np.float64] | None = None
        self._solves = 0
        self.stats: dict[str, Any] = {
            "newton_iterations": 0,
            "total_newton_iterations": 0,
            "linear_solves": 0,
            "factorizations": 0,
            "gmres_iterations": 0,
            "substeps": 0,
            "mixed_fallbacks": 0,
            "assembly_s": 0.0,
            "solve_s": 0.0,
            "volume_change": 0.0,
        }

    # ---------------------------------------------------------------- linear system layout
    def _build_system(self) -> None:
        """Nested-dissection order of the nodes and the sparsity pattern of the (augmented)
        tangent in that order: per node its 3 displacements (and its pressure increment)."""
        n = len(self.nodes)
        order = _nested_dissection(n, self.tets)
        rank = np.empty(n, np.int64)
        rank[order] = np.arange(n)
        nodal = self.options.volumetric == "nodal"
        bs = 4 if nodal else 3
        self._new_dof = (bs * rank[:, None] + np.arange(3)).reshape(-1)
        self._new_p = bs * rank + 3 if nodal else np.zeros(0, np.int64)
        size = bs * n
        dof = self._new_dof[self._dof_of]  # (M, 12)
        rows = [np.repeat(dof, 12, axis=1).ravel()]
        cols = [np.tile(dof, (1, 12)).ravel()]
        if nodal:
            p_of = np.repeat(self._new_p[self.tets], 12, axis=1).ravel()  # (M·48) a-major
            d_of = np.tile(dof, (1, 4)).ravel()
            rows += [p_of, d_of]
            cols += [d_of, p_of]
        diag = np.arange(size)
        rows.append(diag)
        cols.append(diag)
        self._system = _Pattern.build(np.concatenate(rows), np.concatenate(cols), (size, size))
        self._size = size

    def _entry_mask(self) -> NDArray[np.float64]:
        """1 for the system entries kept, 0 for those in a held row or column."""
        if self._mask is None:
            held = self.fixed.copy()
            held[self._pins] = True
            free = ~held
            dof_free = free[self._dof_of]  # (M, 12)
            parts = [(dof_free[:, :, None] & dof_free[:, None, :]).ravel()]
            if self.options.volumetric == "nodal":
                g = np.broadcast_to(dof_free[:, None, :], (len(self.tets), 4, 12)).ravel()
                parts += [g, g]
            self._mask = np.concatenate(parts).astype(np.float64)
            self._held = held
            self._scatter = self._scatter_matrices(self._mask)
        return self._mask

    def _scatter_matrices(
        self, mask: NDArray[np.float64]
    ) -> tuple[sp.csr_matrix, sp.csr_matrix, NDArray[np.int64]]:
        """Sparse maps from the element arrays to the system's stored entries, held rows and
        columns left out: ``ke`` (M·144) and ``dv`` (M·12, each value in its pressure row and
        column of the element's four nodes), and the positions of the diagonal."""
        s = self._system
        m, n_entries = len(self.tets), len(s.indices)
        n_ke = m * 144
        where = s.where
        scatter_ke = sp.csr_matrix(
            (mask[:n_ke], (where[:n_ke], np.arange(n_ke))), shape=(n_entries, n_ke)
        )
        scatter_dv = sp.csr_matrix((n_entries, m * 12))
        if self.options.volumetric == "nodal":
            n_g = m * 48
            # entry (e, a, j) of each of the two pressure blocks holds dv[e, j]
            source = np.broadcast_to(
                np.arange(m)[:, None, None] * 12 + np.arange(12)[None, None, :], (m, 4, 12)
            ).ravel()
            rows = np.concatenate([where[n_ke : n_ke + n_g], where[n_ke + n_g : n_ke + 2 * n_g]])
            values = np.concatenate([mask[n_ke : n_ke + n_g], mask[n_ke + n_g : n_ke + 2 * n_g]])
            scatter_dv = sp.csr_matrix(
                (values, (rows, np.concatenate([source, source]))), shape=(n_entries, m * 12)
            )
        diagonal = where[len(mask) :]
        return scatter_ke, scatter_dv, np.asarray(diagonal, np.int64)

    # ---------------------------------------------------------------- boundary data
    def prescribe(self, mask: NDArray[np.bool_], values: NDArray[np.float64] | None = None) -> None:
        """Hold the displacement components ``mask`` (N, 3) at ``values`` (N, 3) mm (default 0)
        from the next :meth:`solve` on (tests, bars; only with ``boundary="elastic"``, whose
        springs may be zero)."""
        if self.options.boundary != "elastic":
            raise Mech2epError(
                "prescribe: only with boundary 'elastic' (horizontal fixes its own gauge)"
            )
        mask = np.asarray(mask, dtype=bool).reshape(-1)
        if mask.shape != self.fixed.shape:
            raise Mech2epError(f"prescribe: mask must be ({len(self.nodes)}, 3)")
        self.fixed |= mask
        if values is not None:
            self.target[mask] = np.asarray(values, dtype=np.float64).reshape(-1)[mask]
        self._mask = None
        self._direct.discard()

    # ---------------------------------------------------------------- kinematics
    def _deformation(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        f = np.einsum("mai,maj->mij", u[self.tets], self.grad)
        f += np.eye(3)
        return np.asarray(f)

    def volume_change(self) -> float:
        """(v − V)/V of the whole body at the current displacement."""
        j = np.linalg.det(self._deformation(self.u))
        return float(np.dot(j - 1.0, self.volume) / self.volume.sum())

    def _nodal_j(self, j_e: NDArray[np.float64]) -> NDArray[np.float64]:
        v = np.bincount(
            self.tets.ravel(),
            weights=np.repeat(self.volume * j_e / 4.0, 4),
            minlength=len(self.nodes),
        )
        return np.asarray(v / self.nodal_volume)

    # ---------------------------------------------------------------- energy, forces
    def energy(
        self, u: NDArray[np.float64] | None = None, tension: NDArray[np.float64] | None = None
    ) -> float:
        """Π(u) in kPa·mm³ at the displacement ``u`` (default: current) and element tension."""
        u = self.u if u is None else np.asarray(u).reshape(-1, 3)
        t = self.tension if tension is None else tension
        f = self._deformation(u)
        j_e = np.linalg.det(f)
        if self.options.volumetric == "element":
            w = strain_energy(f, self.f0, self.s0, self.material, t, self.kappa)
            vol = 0.0
        else:
            w = strain_energy(f, self.f0, self.s0, self.material, t)
            vol = float(np.dot(self.nodal_volume, volumetric(self._nodal_j(j_e), self.kappa)[0]))
        spring = 0.5 * float(np.dot(self.spring, u.reshape(-1) ** 2))
        damping = 0.5 * float(np.dot(u.reshape(-1) - self._u_last, self._damping_force(u)))
        return float(np.dot(self.volume, w)) + vol + spring + damping

    def residual(
        self, u: NDArray[np.float64] | None = None, tension: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """∂Π/∂u (3N,) kPa·mm² (internal plus spring forces) at ``u`` and element tension."""
        u = self.u if u is None else np.asarray(u).reshape(-1, 3)
        got = self._assemble(u, self.tension if tension is None else tension, tangent=False)
        if got is None:
            raise Mech2epError("mechanics: an element is inverted")
        return got[0]

    def tangent_product(
        self,
        v: NDArray[np.float64],
        u: NDArray[np.float64] | None = None,
        tension: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """The exact tangent ∂²Π/∂u² (no boundary rows removed) times v (3N,)."""
        u = self.u if u is None else np.asarray(u).reshape(-1, 3)
        got = self._assemble(u, self.tension if tension is None else tension, tangent=True)
        if got is None:
            raise Mech2epError("mechanics: an element is inverted")
        return self._matvec(got[2], v)

    def _assemble(
        self,
        u: NDArray[np.float64],
        tension: NDArray[np.float64],
        tangent: bool,
        pressure: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], dict[str, Any]] | None:
        """A trial state of a line search may overflow the exponentials: that is an
        inadmissible state (None), not a warning."""
        with np.errstate(over="ignore", invalid="ignore"):
            return self._assemble_unguarded(u, tension, tangent, pressure)

    def _assemble_unguarded(
        self,
        u: NDArray[np.float64],
        tension: NDArray[np.float64],
        tangent: bool,
        pressure: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], dict[str, Any]] | None:
        """``(residual (3N,), |forces| (3N,), element tangent parts)`` at ``u``, or None where
        an element or a nodal volume is inverted.

        With ``pressure`` (N,) kPa, the mixed form's: the volumetric stress of node a is
        p_a/J_a instead of U′(J_a), the tangent's pressure weight (κ − p_a)/J_a² instead of
        U″(J_a), and the parts carry ``primal`` (the residual of Π itself, p_a = κ ln J_a),
        ``constraint`` (ln J_a − p_a/κ) and ``j`` (J_a)."""
        start = time.perf_counter()
        n, m = len(self.nodes), len(self.tets)
        f = self._deformation(u)
        j_e = np.linalg.det(f)
        if not np.all(j_e > 0):
            return None
        element = self.options.volumetric == "element"
        kappa = self.kappa if element else None
        if tangent:
            p, a = pk1_tangent(f, self.f0, self.s0, self.material, tension, kappa)
        else:
            p, a = pk1(f, self.f0, self.s0, self.material, tension, kappa), None
        parts: dict[str, Any] = {}
        if not element:
            j_a = self._nodal_j(j_e)
            if not np.all(j_a > 0):
                return None
            cof = cofactor(f)
            _, du, ddu = volumetric(j_a, self.kappa)
            if pressure is not None:
                stress = pressure / j_a
                ddu = (self.kappa - pressure) / j_a**2
                parts["constraint"] = np.log(j_a) - pressure / self.kappa
                parts["j"] = j_a
                extra = (du - stress)[self.tets].mean(axis=1)  # primal minus mixed
                fx = np.einsum("m,mij,maj->mai", self.volume * extra, cof, self.grad).reshape(m, 12)
                du = stress
            s_e = du[self.tets].mean(axis=1)
            p = p + s_e[:, None, None] * cof
        fe = np.einsum("m,mij,maj->mai", self.volume, p, self.grad).reshape(m, 12)
        residual: NDArray[np.float64] = np.bincount(  # type: ignore[assignment]
            self._dof_of.ravel(), weights=fe.ravel(), minlength=3 * n
        )
        external = self.spring * u.reshape(-1) + self._damping_force(u)
        if pressure is not None:
            parts["primal"] = (
                residual
                + np.bincount(self._dof_of.ravel(), weights=fx.ravel(), minlength=3 * n)
                + external
            )
        # force magnitude for the convergence test: passive and active parts apart (they
        # cancel where the body contracts freely)
        gf = np.einsum("maj,mj->ma", self.grad, self.f0) * (self.volume * tension)[:, None]
        fa = (gf[:, :, None] * np.einsum("mij,mj->mi", f, self.f0)[:, None, :]).reshape(m, 12)
        magnitude = np.bincount(
            self._dof_of.ravel(), weights=(np.abs(fe - fa) + np.abs(fa)).ravel(), minlength=3 * n
        )
        magnitude = magnitude + np.abs(external)
        residual = residual + external
        if not np.all(np.isfinite(residual)):
            return None
        if tangent:
            assert a is not None
            if not element:
                a = a + s_e[:, None, None, None, None] * dcofactor(f)
                dv = np.einsum("m,mij,mbj->mbi", self.volume / 4.0, cof, self.grad).reshape(m, 12)
                parts["dv"] = dv
                parts["d"] = ddu / self.nodal_volume
            # K_e = V Bᵀ A B with B (9 × 12): B[kl, (b,k')] = δ_kk' ∂N_b/∂X_l
            b = self._strain_map
            ke = np.matmul(np.matmul(b.transpose(0, 2, 1), a.reshape(m, 9, 9)), b)
            ke *= self.volume[:, None, None]
            if self._viscous > 0:
                assert self._viscous_block is not None
                ke = ke + self._viscous * self._viscous_block
            parts["ke"] = ke
        self.stats["assembly_s"] += time.perf_counter() - start
        return np.asarray(residual, np.float64), np.asarray(magnitude, np.float64), parts

    def _damping_force(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """The damping's nodal forces at ``u`` (3N,): drag and viscosity on the displacement
        since the last solve over its interval (zero without damping)."""
        w = u.reshape(-1) - self._u_last
        out = self._drag_dof * w
        if self._viscous > 0:
            assert self._viscous_block is not None
            fv = np.einsum("mab,mb->ma", self._viscous_block, w[self._dof_of])
            out = out + self._viscous * np.bincount(
                self._dof_of.ravel(), weights=fv.ravel(), minlength=len(w)
            )
        return np.asarray(out)

    def _matvec(self, parts: dict[str, Any], v: NDArray[np.float64]) -> NDArray[np.float64]:
        """The full tangent (no rows removed) times v (3N,)."""
        n = len(self.nodes)
        ve = v[self._dof_of]  # (M, 12)
        out: NDArray[np.float64] = np.bincount(  # type: ignore[assignment]
            self._dof_of.ravel(),
            weights=np.einsum("mab,mb->ma", parts["ke"], ve).ravel(),
            minlength=3 * n,
        )
        out = out + (self.spring + self._drag_dof) * v
        if "dv" in parts:  # the volumetric part Gᵀ D G v
            out += self._apply_gt(parts, parts["d"] * self._apply_g(parts, v))
        return np.asarray(out)

    def forces(self) -> dict[str, NDArray[np.float64]]:
        """At the current state: ``internal`` (N, 3) the nodal forces the body exerts on its
        supports, i.e. the reactions with reversed sign (kPa·mm² = mN; zero at free nodes at
        equilibrium), ``spring`` (N, 3) the base springs' forces on the body (−k_b V_a u_a)."""
        got = self._assemble(self.u, self.tension, tangent=False)
        if got is None:
            raise Mech2epError("mechanics: the current state has an inverted element")
        spring = -(self.spring * self.u.reshape(-1)).reshape(-1, 3)
        return {"internal": got[0].reshape(-1, 3) + spring, "spring": spring}

    # ---------------------------------------------------------------- Newton
    def _system_matrix(self, parts: dict[str, Any]) -> sp.csc_matrix:
        self._entry_mask()
        free = ~self._held
        scatter_ke, scatter_dv, diagonal = self._scatter
        out = scatter_ke @ parts["ke"].ravel()
        if "dv" in parts:
            out += scatter_dv @ parts["dv"].ravel()
        diag = np.zeros(self._size)
        diag[self._new_dof] = (self.spring + self._drag_dof) * free + self._held
        if "d" in parts:
            diag[self._new_p] = -1.0 / parts["d"]
        out[diagonal] += diag
        # symmetric: the CSR arrays are the CSC arrays of the same matrix
        s = self._system
        return sp.csc_matrix((out, s.indices, s.indptr), shape=s.shape)

    def _factorize(self, system: sp.csc_matrix) -> None:
        self.stats["factorizations"] += 1
        self._direct.factorize(system)

    def _linear_solve(self, parts: dict[str, Any], rhs: NDArray[np.float64]) -> NDArray[np.float64]:
        """Solve the tangent system for the increment (3N,), held components zero."""
        start = time.perf_counter()
        system = self._system_matrix(parts)
        b = np.zeros(self._size)
        b[self._new_dof] = np.where(self._held, 0.0, rhs)
        norm_b = float(np.linalg.norm(b))
        x = np.zeros(self._size)
        if norm_b > 0:
            for attempt in range(2):
                if not self._direct.ready:
                    self._factorize(system)
                count = [0]

                def tick(_: Any, count: list[int] = count) -> None:
                    count[0] += 1

                prec = spla.LinearOperator(system.shape, matvec=self._direct.solve)
                x, info = spla.gmres(
                    system,
                    b,
                    M=prec,
                    rtol=self.options.krylov_rtol,
                    atol=0.0,
                    restart=self._krylov_iterations,
                    maxiter=1,
                    callback=tick,
                    callback_type="pr_norm",
                )
                self.stats["gmres_iterations"] += count[0]
                if info == 0 and np.all(np.isfinite(x)):
                    break
                self._direct.discard()  # stale: refactorise
                if attempt == 1:
                    x = self._lu_direct(system, b)
        self.stats["linear_solves"] += 1
        self.stats["solve_s"] += time.perf_counter() - start
        return np.asarray(x[self._new_dof])

    def _lu_direct(self, system: sp.csc_matrix, b: NDArray[np.float64]) -> NDArray[np.float64]:
        """The last resort where GMRES fails on a fresh factorisation: SuperLU with partial
        pivoting, used once."""
        self.stats["factorizations"] += 1
        return np.asarray(spla.splu(system).solve(b))

    def _newton(
        self, u0: NDArray[np.float64], tension: NDArray[np.float64], target: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], int] | None:
        """Equilibrium at ``tension`` with the prescribed DOFs at ``target``, from ``u0``; None
        on failure. The nodal (locking-free) volumetric form iterates on displacements and
        nodal pressures together (:meth:`_newton_mixed`), and where that diverges, as the
        element penalty always does, on displacements with an energy line search
        (:meth:`_newton_energy`)."""
        if self.options.volumetric == "nodal":
            got = self._newton_mixed(u0, tension, target)
            if got is not None:
                return got
            self.stats["mixed_fallbacks"] += 1  # diverged: the energy-descent path instead
        return self._newton_energy(u0, tension, target)

    def _apply_g(self, parts: dict[str, Any], v: NDArray[np.float64]) -> NDArray[np.float64]:
        """G v (N,): the nodal volume change ∂v_a/∂x · v, mm³."""
        ve = v[self._dof_of]
        return np.asarray(
            np.bincount(
                self.tets.ravel(),
                weights=np.repeat((parts["dv"] * ve).sum(axis=1), 4),
                minlength=len(self.nodes),
            ),
            np.float64,
        )

    def _apply_gt(self, parts: dict[str, Any], y: NDArray[np.float64]) -> NDArray[np.float64]:
        """Gᵀ y (3N,): the nodal forces of the nodal pressures y (N,)."""
        return np.asarray(
            np.bincount(
                self._dof_of.ravel(),
                weights=(parts["dv"] * y[self.tets].sum(axis=1)[:, None]).ravel(),
                minlength=3 * len(self.nodes),
            ),
            np.float64,
        )

    def _newton_mixed(
        self, u0: NDArray[np.float64], tension: NDArray[np.float64], target: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], int] | None:
        """Newton on the perturbed Lagrangian L(u, p) = Π_dev(u) + Σ_a V_a (p_a ln J_a −
        p_a²/2κ), whose stationary points are Π's (p_a = κ ln J_a eliminates p and gives
        U(J_a)): the pressures are unknowns beside the displacements, so a step's second-order
        volume error (a rotation of the wall) is not charged at once at κ, as the penalty
        form's p = κ ln J(u) charges it (which had its line search cut 5 of ~10 steps a frame).
        Eliminating the pressure increments, S du = −R_u − Gᵀ(κ c/J) with
        S = K + Gᵀ diag((κ − p)/(V J²)) G and c = ln J − p/κ, then dp = κ (G du/(V J) + c).
        Full steps, halved only where the trial state is inadmissible; converged on the
        residual of Π itself (p = κ ln J), so that the equilibrium is the penalty form's;
        None (diverged) where that residual grows past 10⁶ times its first value."""
        opts = self.options
        self._entry_mask()
        free = ~self._held
        x = u0.reshape(-1).copy()
        floor = 1e-3 * self.material.a * self.h**2 * math.sqrt(len(self.nodes))
        j0 = self._nodal_j(np.linalg.det(self._deformation(u0.reshape(-1, 3))))
        pressure = self.kappa * np.log(j0)
        out = self._assemble(x.reshape(-1, 3), tension, True, pressure)
        if out is None:
            return None
        first = max(float(np.linalg.norm(out[2]["primal"][free])), floor)
        step_p = np.where(self.fixed, target - x, 0.0)
        for it in range(1, opts.max_iterations + 1):
            residual, _, parts = out
            rhs = -residual - self._apply_gt(parts, self.kappa * parts["constraint"] / parts["j"])
            if np.any(step_p):  # the prescribed increment enters through the tangent
                rhs = rhs - self._matvec(parts, step_p)
            du = self._linear_solve(parts, rhs) + step_p
            dp = self.kappa * (
                self._apply_g(parts, du) / (self.nodal_volume * parts["j"]) + parts["constraint"]
            )
            alpha, got = 1.0, None
            for _ in range(_MAX_SPLITS + 1):
                got = self._assemble(
                    (x + alpha * du).reshape(-1, 3), tension, True, pressure + alpha * dp
                )
                if got is not None:
                    break
                alpha *= 0.5
            if got is None:
                return None
            x = x + alpha * du
            pressure = pressure + alpha * dp
            step_p = (1.0 - alpha) * step_p
            out = got
            with np.errstate(over="ignore"):
                norm = float(np.linalg.norm(got[2]["primal"][free]))
                scale = max(float(np.linalg.norm(got[1][free])), floor)
            if not (math.isfinite(norm) and math.isfinite(scale)) or norm > 1e6 * first:
                return None
            increment = float(np.max(np.abs(alpha * du)))
            if (
                norm <= opts.tol * scale
                and increment <= math.sqrt(opts.tol) * self.h
                and not np.any(step_p)
            ):
                return x.reshape(-1, 3), it
        return None

    def _newton_energy(
        self, u0: NDArray[np.float64], tension: NDArray[np.float64], target: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], int] | None:
        """Newton on Π(u) with the energy line search (the element penalty form)."""
        opts = self.options
        self._entry_mask()
        free = ~self._held
        x = u0.reshape(-1).copy()
        floor = 1e-3 * self.material.a * self.h**2 * math.sqrt(len(self.nodes))
        out = self._assemble(x.reshape(-1, 3), tension, tangent=True)
        if out is None:
            return None
        step_p = np.where(self.fixed, target - x, 0.0)
        for it in range(1, opts.max_iterations + 1):
            residual, _, parts = out
            predictor = bool(np.any(step_p))
            rhs = -residual
            if predictor:  # the prescribed increment enters through the tangent
                rhs = rhs - self._matvec(parts, step_p)
            du = self._linear_solve(parts, rhs) + step_p
            alpha, got = self._line_search(x, du, residual, tension, free, predictor)
            best = None if got is None else (float(np.linalg.norm(got[0][free])), alpha, got)
            if best is None:
                return None
            norm, alpha, got = best
            x = x + alpha * du
            step_p = np.zeros_like(step_p)
            if "ke" not in got[2]:
                got = self._assemble(x.reshape(-1, 3), tension, tangent=True)
                if got is None:
                    return None
            out = got
            scale = max(float(np.linalg.norm(got[1][free])), floor)
            increment = float(np.max(np.abs(alpha * du)))
            if norm <= opts.tol * scale and increment <= math.sqrt(opts.tol) * self.h:
                return x.reshape(-1, 3), it
        return None

    def _line_search(
        self,
        x: NDArray[np.float64],
        du: NDArray[np.float64],
        residual: NDArray[np.float64],
        tension: NDArray[np.float64],
        free: NDArray[np.bool_],
        predictor: bool,
    ) -> tuple[float, Any]:
        """Step length along du: the full step where it is admissible and the directional
        derivative of the energy, g(α) = du·R(x + α du), has dropped to ≤ ½ |g(0)|; otherwise
        the root of g in (0, 1] by safeguarded secant (Illinois) steps, i.e. the energy minimum
        along du (an inverted trial counts as overshooting). A predictor step (prescribed
        increments) is taken whole or fails."""
        g0 = float(np.dot(du[free], residual[free]))
        full = self._assemble((x + du).reshape(-1, 3), tension, tangent=True)
        if predictor or g0 >= 0:  # prescribed increments, or not a descent direction
            return 1.0, full
        lo, g_lo, hi, g_hi = 0.0, g0, 1.0, math.inf
        if full is not None:
            g_hi = float(np.dot(du[free], full[0][free]))
            if g_hi <= 0.5 * abs(g0):
                return 1.0, full
        best: tuple[float, Any] = (0.0, None)
        side = 0
        for _ in range(10):
            if math.isfinite(g_hi):  # Illinois: secant with the stale end halved
                alpha = hi - g_hi * (hi - lo) / (g_hi - g_lo)
                alpha = min(max(alpha, lo + 0.05 * (hi - lo)), hi - 0.05 * (hi - lo))
            else:
                alpha = 0.5 * (lo + hi)
            trial = self._assemble((x + alpha * du).reshape(-1, 3), tension, tangent=False)
            if trial is None:
                hi, g_hi, side = alpha, math.inf, 0
                continue
            g = float(np.dot(du[free], trial[0][free]))
            best = (alpha, trial)
            if abs(g) <= 0.5 * abs(g0):
                break
            if g < 0:
                lo, g_lo = alpha, g
                if side == -1 and math.isfinite(g_hi):
                    g_hi *= 0.5
                side = -1
            else:
                hi, g_hi = alpha, g
                if side == 1:
                    g_lo *= 0.5
                side = 1
        return best

    def _regauge(self) -> None:
        """Apply the rigid horizontal motion that makes the base's mean displacement and mean
        rotation about z zero (boundary 'horizontal'; exact, see the module docstring)."""
        idx = np.flatnonzero(self.base)
        ref = self.nodes[idx, :2]
        centre = ref.mean(axis=0)
        x = self.nodes[:, :2] + self.u[:, :2]
        mean = x[idx].mean(axis=0)
        r0, r1 = ref - centre, x[idx] - mean
        theta = math.atan2(
            float(np.sum(r0[:, 0] * r1[:, 1] - r0[:, 1] * r1[:, 0])), float(np.sum(r0 * r1))
        )
        c, s = math.cos(theta), math.sin(theta)
        rot = np.array([[c, s], [-s, c]])  # rotation by −θ
        self.u[:, :2] = (x - mean) @ rot.T + centre - self.nodes[:, :2]

    def solve(
        self,
        tension_nodes: NDArray[np.float64],
        label: str | None = None,
        interval: float | None = None,
    ) -> NDArray[np.float64]:
        """Equilibrium under the nodal active tension (N,) kPa, from the last solution;
        returns the current node positions (N, 3) mm. ``label`` names the time or frame in
        the error of a Newton failure; ``interval`` (ms) is the time since the last solve,
        needed with damping (one backward-Euler step of it)."""
        self._solves += 1
        damped = self.options.drag > 0 or self.options.viscosity > 0
        if damped:
            if interval is None or not (math.isfinite(interval) and interval > 0):
                raise Mech2epError(
                    f"interval = {interval} ms: damping needs the time since the last solve > 0"
                )
            self._u_last = self.u.reshape(-1).copy()
            self._drag_dof = np.repeat(self.options.drag * self.nodal_volume / interval, 3)
            self._viscous = self.options.viscosity / interval
        t_nodes = np.asarray(tension_nodes, dtype=np.float64)
        if t_nodes.shape != (len(self.nodes),) or not np.all(np.isfinite(t_nodes)):
            raise Mech2epError(
                f"tension: shape {t_nodes.shape} must be ({len(self.nodes)},) and finite"
            )
        if not self.fixed.any() and not self.spring.any() and not self._drag_dof.any():
            raise Mech2epError(
                "base: no base nodes held and nothing prescribed: rigid motions are free"
            )
        t1 = np.einsum("ma,ma->m", self._weight, t_nodes[self.tets])
        t0 = self.tension.copy()
        target0 = np.where(self.fixed, self.u.reshape(-1), 0.0)
        target1 = np.where(self.fixed, self.target, 0.0)
        iterations = 0
        s, ds, splits = 0.0, 1.0, 0
        while s < 1.0 - 1e-12:
            ds = min(ds, 1.0 - s)
            s1 = s + ds
            got = self._newton(self.u, t0 + s1 * (t1 - t0), target0 + s1 * (target1 - target0))
            if got is None:
                splits += 1
                self.stats["substeps"] += 1
                if splits > _MAX_SPLITS:
                    where = label if label is not None else f"solve {self._solves}"
                    raise Mech2epError(
                        f"mechanics: Newton did not converge at {where} (tension up to "
                        f"{t_nodes.max():.3g} kPa) after {_MAX_SPLITS} halvings of the step"
                    )
                ds *= 0.5
                continue
            self.u, it = got
            iterations += it
            s = s1
            self.tension = t0 + s * (t1 - t0)
        self.tension = t1
        if self.options.boundary == "horizontal":
            self._regauge()
        self.stats["newton_iterations"] = iterations
        self.stats["total_newton_iterations"] += iterations
        self.stats["volume_change"] = self.volume_change()
        return np.asarray(self.nodes + self.u)


def _gauge_pins(nodes: NDArray[np.float64], base: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Three DOFs that fix the horizontal gauge of the ``horizontal`` base: u_x and u_y of the
    base node nearest the base centroid, and one component of the farthest base node."""
    idx = np.flatnonzero(base)
    xy = nodes[idx, :2]
    if len(idx) < 2 or np.ptp(xy, axis=0).max() <= 1e-9 * _extent(nodes):
        raise Mech2epError("base: boundary 'horizontal' needs two or more base nodes apart")
    pin = idx[np.argmin(np.linalg.norm(xy - xy.mean(axis=0), axis=1))]
    far = idx[np.argmax(np.linalg.norm(xy - nodes[pin, :2], axis=1))]
    d = nodes[far, :2] - nodes[pin, :2]
    return np.array([3 * pin, 3 * pin + 1, 3 * far + (0 if abs(d[1]) >= abs(d[0]) else 1)])


def _extent(nodes: NDArray[np.float64]) -> float:
    """The bounding-box diagonal of the nodes, mm."""
    return float(np.linalg.norm(np.ptp(nodes, axis=0)))


def _nested_dissection(n: int, tets: NDArray[np.int64]) -> NDArray[np.int64]:
    """A fill-reducing node order (position → node): METIS's multilevel nested dissection
    (METIS_NodeND through pymetis) of the mesh's node graph, seeded so that it repeats."""
    import pymetis

    rows = np.repeat(tets, 4, axis=1).ravel()
    cols = np.tile(tets, (1, 4)).ravel()
    graph = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    graph.setdiag(0)
    graph.eliminate_zeros()
    graph.sort_indices()
    adjacency = pymetis.CSRAdjacency(graph.indptr.astype(np.int32), graph.indices.astype(np.int32))
    order, _ = pymetis.nested_dissection(adjacency, options=pymetis.Options(seed=0))
    return np.asarray(order, dtype=np.int64)


# -------------------------------------------------------------------- meshes and bars
def active_bar(
    element_size: float,
    tension: float,
    boundary: str = "minimal",
    *,
    length: float = 40.0,
    width: float = 8.0,
    options: MechanicsOptions | None = None,
    steps: int | None = None,
) -> dict[str, Any]:
    """A fibre-aligned bar, ``length`` × ``width`` × ``width`` mm (x ∈ [0, L], y, z centred
    on 0), fibres along x, sheets along y, under a uniform active tension (kPa), applied in
    ``steps`` equal increments (default one per 10 kPa).

    ``boundary`` holds the end x = 0: ``"minimal"``: u_x = 0 on that face, u_y = u_z = 0 at
    the node nearest its centre and u_z = 0 at the face node nearest (0, W/2, 0) (the minimal
    constraints against rigid motion: the bar contracts freely and homogeneously);
    ``"clamped"``: u = 0 on the face; ``"elastic"``: the SPH convention, the face nodes are the
    base of ``options.boundary = "elastic"`` (springs k_b V_a). Returns the free end's mean
    u_x (``end_ux``, mm), ``stretch`` = 1 + end_ux / L, ``volume_change``, the mesh size and
    Newton statistics.
    """
    if not (math.isfinite(element_size) and 0 < element_size <= width):
        raise Mech2epError(f"element_size = {element_size} mm must be in (0, {width}]")
    if boundary not in ("minimal", "clamped", "elastic"):
        raise Mech2epError(
            f"boundary {boundary!r}: unknown; choose one of minimal, clamped, elastic"
        )
    counts = (
        max(1, round(length / element_size)),
        max(1, round(width / element_size)),
        max(1, round(width / element_size)),
    )
    nodes, tets = box_mesh((length, width, width), counts, (0.0, -width / 2, -width / 2))
    n = len(nodes)
    end0 = np.isclose(nodes[:, 0], 0.0)
    end1 = np.isclose(nodes[:, 0], length)
    base_opts = options or MechanicsOptions()
    if boundary == "elastic":
        opts = dataclasses.replace(base_opts, boundary="elastic")
        base = end0
    else:
        opts = dataclasses.replace(base_opts, boundary="elastic")
        base = np.zeros(n, bool)
    fiber = np.tile([1.0, 0.0, 0.0], (n, 1))
    sheet = np.tile([0.0, 1.0, 0.0], (n, 1))
    solid = QuasiStaticSolid(nodes, tets, fiber, sheet, base, opts)
    mask = np.zeros((n, 3), bool)
    if boundary == "clamped":
        mask[end0] = True
    elif boundary == "minimal":
        mask[end0, 0] = True
        face = np.flatnonzero(end0)
        centre = face[np.argmin(np.linalg.norm(nodes[face, 1:], axis=1))]
        side = face[np.argmin(np.linalg.norm(nodes[face, 1:] - [width / 2, 0.0], axis=1))]
        mask[centre, 1:] = True
        mask[side, 2] = True
    solid.prescribe(mask)
    steps = steps or max(1, math.ceil(abs(tension) / 10.0))
    start = time.perf_counter()
    iterations = []
    for s in range(1, steps + 1):
        solid.solve(np.full(n, tension * s / steps), label=f"bar step {s}/{steps}")
        iterations.append(solid.stats["newton_iterations"])
    end_ux = float(solid.u[end1, 0].mean())
    return {
        "end_ux": end_ux,
        "stretch": 1.0 + end_ux / length,
        "volume_change": solid.volume_change(),
        "nodes": n,
        "elements": len(solid.tets),
        "newton_iterations": iterations,
        "seconds": time.perf_counter() - start,
        "solid": solid,
    }

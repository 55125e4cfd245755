"""Anisotropic monodomain diffusion ∇·(D ∇u) on particles (reference configuration).

Per particle, D_i = c_i (D_iso I + D_aniso f₀⊗f₀) in mm²/ms, with c_i the heterogeneity scale.
The paper's ``D_ratio`` is read as the fibre/cross-fibre ratio (D_iso + D_aniso)/D_iso (its
literal formula would make the along-fibre diffusivity negative; see docs/decisions.md).

Operator (Español & Revenga 2003, with the kernel-gradient correction of SPHinXsys):

    L_i = Σ_j w_ij (u_j − u_i),
    w_ij = −V_j (e_ij · g_ij)/r_ij · [(d + 2) e_ij·D̄_ij e_ij − tr D̄_ij],   d = 3,
    g_ij = ½ (B_i + B_j) ∇_i W_ij,   D̄_ij = ½ (D_i + D_j).

The bracket makes the pair sum consistent with ∇·(D∇u) for any constant tensor D (for
isotropic D = κI it is 2κ, the usual SPH Laplacian); B corrects the truncated kernel at the
surface. V_i w_ij is symmetric, so Σ_i V_i L_i = 0 exactly: no flux leaves the tissue, and
scar particles, which have no pairs, receive none. For fibre/cross-fibre ratios above 3 some
cross-fibre pair weights are negative (the bracket is 3 D_c − D_f there); the operator stays
symmetric and its stability is checked through its spectrum (see the tests). The
measurements behind these choices are in docs/electrophysiology.md and docs/decisions.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError
from mech2ep.sim._warp import warp
from mech2ep.sim.neighbours import (
    Neighbours,
    build_neighbours,
    correction_matrices,
    moment_matrices,
    sum_by_row,
)

_SYM = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
#: Particles whose moment matrix has an eigenvalue below this are not moment-fitted.
FIT_FLOOR = 0.2
#: The operator counts as stable when its largest eigenvalue is below this, 1/ms (growth
#: by less than 0.3 % over 2600 ms).
STABLE_RATE = 1e-6


def _angular_tensors(
    nb: Neighbours,
    radial: NDArray[np.float64],
    tensors: NDArray[np.float64],
    fit: NDArray[np.bool_] | None = None,
) -> NDArray[np.float64]:
    """Per particle the symmetric A_i with ½ Σ_j radial_ij r_ij² (e·A_i e) e⊗e = D_i.

    With pair weights radial_ij (e·A_i e) the sum Σ_j w_ij (u_j − u_i) is then exact for
    every quadratic u at particle i: its second moment equals D_i. In the continuum
    A = (5/2)(D − tr D/5 · I)/(moment) — the Español–Revenga bracket — and on a lattice or a
    truncated support it absorbs the discrete kernel's moment errors, which the continuum
    form leaves in every conduction velocity. A 6 × 6 solve per particle; particles outside
    ``fit`` or with too few pairs keep the continuum form.
    """
    e = nb.direction
    s = 0.5 * radial * nb.distance**2
    psi = np.stack([e[:, p] * e[:, q] for p, q in _SYM], axis=1)  # components of e⊗e
    weight = np.array([1.0, 1.0, 1.0, 2.0, 2.0, 2.0])  # e·A e = (psi * weight) · a
    n = len(tensors)
    k = np.empty((n, 6, 6))  # Σ_j s psi ⊗ psi, one (P,) product at a time, not a (P, 6, 6)
    for m1 in range(6):
        for m2 in range(m1, 6):
            k[:, m1, m2] = k[:, m2, m1] = np.bincount(
                nb.row, s * psi[:, m1] * psi[:, m2], minlength=n
            )
    k *= weight[None, None, :]
    d = np.stack([tensors[:, p, q] for p, q in _SYM], axis=1)
    a_vec = np.zeros((n, 6))
    ok = np.linalg.cond(k) < 1e8
    if fit is not None:
        ok &= fit
    a_vec[ok] = np.linalg.solve(k[ok], d[ok][:, :, None])[:, :, 0]
    a = np.zeros((n, 3, 3))
    for m, (p, q) in enumerate(_SYM):
        a[:, p, q] = a[:, q, p] = a_vec[:, m]
    if not ok.all():  # continuum Español–Revenga form with the discrete isotropic moment
        bad = ~ok
        moment = np.maximum(sum_by_row(s, nb.offsets)[bad], 1e-300) / 3.0
        dt = tensors[bad]
        a[bad] = 2.5 * (dt - np.trace(dt, axis1=1, axis2=2)[:, None, None] / 5 * np.eye(3))
        a[bad] /= 3.0 * moment[:, None, None] * 5.0 / 3.0
    return a


def _stabilise(
    nb: Neighbours,
    volume: NDArray[np.float64],
    weights: NDArray[np.float64],
    clip: NDArray[np.bool_],
) -> NDArray[np.float64]:
    """Weights whose operator has no growing mode: negative weights removed where needed.

    The fitted weights are consistent but, where the kernel support is cut on several sides
    (thin walls at coarse dp) and some weights are negative (fibre ratio > 3), the operator
    can have positive eigenvalues — a mode that grows from round-off until the run blows up
    (docs/electrophysiology.md, "Thin walls"). Pairs touching ``clip`` (particles too poorly
    supported to be fitted) lose their negative weights first; then, while the largest
    eigenvalue of the symmetrised operator V^½ L V^−½ exceeds :data:`STABLE_RATE`, the pairs
    touching the particles its eigenvector lives on lose theirs too. With only non-negative
    weights left the operator is a weighted graph Laplacian, negative semi-definite, so the
    loop ends; away from the growing modes the weights stay consistent.
    """
    i, j = nb.row, nb.index
    n = len(nb.offsets) - 1
    w = np.where(clip[i] | clip[j], np.maximum(weights, 0.0), weights)
    root = np.sqrt(volume)
    for _ in range(50):
        if not (w < 0).any():
            return w
        sym = sp.csr_matrix((root[i] * w / root[j], (i, j)), shape=(n, n))
        sym = 0.5 * (sym + sym.T) - sp.diags(np.bincount(i, weights=w, minlength=n))
        start = np.random.default_rng(0).standard_normal(n)
        top, vec = sla.eigsh(sym, k=1, which="LA", tol=1e-4, v0=start)
        if top[0] <= STABLE_RATE:
            return w
        hot = np.abs(vec[:, 0]) > 0.05 * np.abs(vec[:, 0]).max()
        w = np.where(hot[i] | hot[j], np.maximum(w, 0.0), w)
    return np.maximum(w, 0.0)


def diffusion_tensors(
    fiber: NDArray[np.float64],
    d_iso: float,
    d_ratio: float,
    scale: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """D_i = c_i (D_iso I + (D_ratio − 1) D_iso f⊗f), (N, 3, 3), mm²/ms.

    Parameters
    ----------
    fiber : (N, 3) unit fibre directions
    d_iso : cross-fibre diffusivity D_iso, mm²/ms
    d_ratio : fibre/cross-fibre diffusivity ratio, ≥ 1
    scale : (N,) heterogeneity factors c_i > 0 (default 1)
    """
    if not (np.isfinite(d_iso) and d_iso > 0):
        raise Mech2epError(f"D_iso = {d_iso}: the diffusivity must be a positive number of mm²/ms")
    if not (np.isfinite(d_ratio) and d_ratio >= 1):
        raise Mech2epError(f"D_ratio = {d_ratio}: the fibre/cross-fibre ratio must be ≥ 1")
    fiber = np.asarray(fiber, dtype=np.float64)
    if fiber.ndim != 2 or fiber.shape[1] != 3 or not np.isfinite(fiber).all():
        raise Mech2epError(
            "fibres: need finite (N, 3) fibre directions (does the heart have fibres?)"
        )
    norm = np.linalg.norm(fiber, axis=1)
    if np.any(np.abs(norm - 1.0) > 1e-3):
        raise Mech2epError("fibres: fibre directions must be unit vectors")
    c = np.ones(len(fiber)) if scale is None else np.asarray(scale, dtype=np.float64)
    if c.shape != (len(fiber),) or np.any(c <= 0):
        raise Mech2epError("diffusion scale: need one positive factor per particle")
    d_aniso = (d_ratio - 1.0) * d_iso
    tensor = d_iso * np.eye(3) + d_aniso * np.einsum("ni,nj->nij", fiber, fiber)
    return c[:, None, None] * tensor


@dataclass(frozen=True)
class DiffusionOperator:
    """The discrete ∇·(D∇u) as pair weights over fixed neighbours.

    Attributes
    ----------
    neighbours : the CSR pairs (among active particles)
    weights : (P,) w_ij, 1/ms
    """

    neighbours: Neighbours
    weights: NDArray[np.float64]

    @classmethod
    def build(
        cls,
        positions: NDArray[np.float64],
        volume: NDArray[np.float64],
        dp: float,
        tensors: NDArray[np.float64],
        active: NDArray[np.bool_] | None = None,
    ) -> DiffusionOperator:
        """Pairs within 2h (h = 1.3 dp) among active (non-scar) particles, and their weights."""
        nb = build_neighbours(positions, dp, active)
        b = correction_matrices(nb, volume)
        i, j = nb.row, nb.index
        g = 0.5 * np.einsum("pab,pb->pa", b[i] + b[j], nb.gradient_of_kernel())
        e = nb.direction
        radial = -volume[j] * np.einsum("pa,pa->p", e, g) / nb.distance  # ≥ 0
        supported = np.linalg.eigvalsh(moment_matrices(nb, volume))[:, 0] >= FIT_FLOOR
        a = _angular_tensors(nb, radial, tensors, fit=supported)
        a_pair = 0.5 * (a[i] + a[j])  # symmetric pair weights: conservative
        weights = radial * np.einsum("pa,pab,pb->p", e, a_pair, e)
        weights = _stabilise(nb, volume, weights, ~supported)
        return cls(nb, weights)

    def apply(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """L u (per ms), float64, with SciPy's CSR mat-vec of :meth:`matrix` (cached).

        The compiled mat-vec is much faster than summing the pairs in NumPy
        (docs/benchmarks.md); :meth:`apply_pairs` is that literal sum, kept as the reference
        it is tested against.
        """
        return np.asarray(self._csr @ u)

    def apply_pairs(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """L u summed pair by pair over the CSR segments (the literal formula)."""
        nb = self.neighbours
        return sum_by_row(self.weights * (u[nb.index] - u[nb.row]), nb.offsets)

    @cached_property
    def _csr(self) -> sp.csr_matrix:
        return self.matrix()

    def matrix(self) -> sp.csr_matrix:
        """L as a sparse matrix (N × N), so that L u = matrix @ u."""
        nb = self.neighbours
        n = len(nb.offsets) - 1
        off = sp.csr_matrix((self.weights, nb.index, nb.offsets), shape=(n, n))
        return (off - sp.diags(np.asarray(off.sum(axis=1)).ravel())).tocsr()

    def stable_dt(self, safety: float = 0.9) -> float:
        """Largest explicit (Euler or Heun) step, ms: 2/λ_max with λ_max ≤ 2 max_i Σ_j |w_ij|.

        The Gershgorin bound on the spectrum of L; ``safety`` < 1 keeps a margin.
        """
        row_sum = sum_by_row(np.abs(self.weights), self.neighbours.offsets)
        lam = 2.0 * float(row_sum.max())
        return safety * 2.0 / lam if lam > 0 else float("inf")


class WarpDiffusion:
    """L u with a Warp kernel on one device: a CSR loop, one thread per particle (float32).

    The pair weights and neighbour indices are uploaded once; ``apply`` reads u and writes
    the rate into ``out`` (both Warp arrays of length N on the same device).
    """

    def __init__(self, operator: DiffusionOperator, device: str) -> None:
        wp = warp()
        nb = operator.neighbours
        self.device = device
        self.n = len(nb.offsets) - 1
        self.offsets = wp.array(nb.offsets.astype(np.int32), dtype=wp.int32, device=device)
        self.index = wp.array(nb.index.astype(np.int32), dtype=wp.int32, device=device)
        self.weights = wp.array(
            operator.weights.astype(np.float32), dtype=wp.float32, device=device
        )
        from mech2ep.sim.kernels.diffusion import diffuse  # initialises Warp

        self._kernel = diffuse

    def apply(self, u: object, out: object) -> None:
        """out ← L u (per ms)."""
        warp().launch(
            self._kernel,
            dim=self.n,
            inputs=[self.offsets, self.index, self.weights, u],
            outputs=[out],
            device=self.device,
        )

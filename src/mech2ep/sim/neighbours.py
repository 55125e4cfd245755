"""SPH kernel, neighbour lists and kernel-gradient correction in the reference configuration.

Electrophysiology is solved on the undeformed tissue (total Lagrangian), so neighbours, kernel
values and correction matrices are built once. Conventions follow SPHinXsys (docs/sph.md):
e_ij = (x_i − x_j)/r_ij points from j to i, dW/dr < 0, and ∇_i W_ij = (dW/dr) e_ij.

Kernel: Wendland C2 in 3-D with smoothing length h = 1.3 dp and support 2h,
W(q) = 21/(16π h³) (1 − q/2)⁴ (1 + 2q), dW/dr = −21/(16π h⁴) · 5q (1 − q/2)³, q = r/h.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

#: Smoothing length over particle spacing (SPHinXsys's default ``h_spacing_ratio``).
H_OVER_DP = 1.3


def wendland_c2(r: NDArray[np.float64], h: float) -> NDArray[np.float64]:
    """W(r) of the 3-D Wendland C2 kernel, 1/mm³."""
    q = r / h
    return np.where(q < 2.0, 21.0 / (16.0 * np.pi * h**3) * (1 - q / 2) ** 4 * (1 + 2 * q), 0.0)


def wendland_c2_derivative(r: NDArray[np.float64], h: float) -> NDArray[np.float64]:
    """dW/dr of the 3-D Wendland C2 kernel (≤ 0), 1/mm⁴."""
    q = r / h
    return np.where(q < 2.0, -21.0 / (16.0 * np.pi * h**4) * 5.0 * q * (1 - q / 2) ** 3, 0.0)


@dataclass(frozen=True)
class Neighbours:
    """Directed neighbour pairs in CSR order (pair k belongs to particle ``row[k]``).

    Attributes
    ----------
    offsets : (N + 1,) int64, pairs of particle i are ``offsets[i]:offsets[i+1]``
    index : (P,) int64, neighbour j of each pair
    row : (P,) int64, particle i of each pair
    distance : (P,) float64, r_ij, mm
    direction : (P, 3) float64, e_ij = (x_i − x_j)/r_ij
    dwdr : (P,) float64, dW/dr at r_ij, 1/mm⁴
    h : smoothing length, mm
    """

    offsets: NDArray[np.int64]
    index: NDArray[np.int64]
    row: NDArray[np.int64]
    distance: NDArray[np.float64]
    direction: NDArray[np.float64]
    dwdr: NDArray[np.float64]
    h: float

    @property
    def n_pairs(self) -> int:
        """Number of directed pairs (each neighbour relation counted from both sides)."""
        return len(self.index)

    def gradient_of_kernel(self) -> NDArray[np.float64]:
        """∇_i W_ij for every pair, (P, 3), 1/mm⁴."""
        return self.dwdr[:, None] * self.direction


def build_neighbours(
    positions: NDArray[np.float64],
    dp: float,
    active: NDArray[np.bool_] | None = None,
    h_over_dp: float = H_OVER_DP,
) -> Neighbours:
    """All pairs closer than the kernel support 2h (h = 1.3 dp by default) among active
    particles.

    Inactive particles (scar, for electrophysiology) get no pairs at all, so nothing flows
    into or out of them.
    """
    h = h_over_dp * dp
    n = len(positions)
    pairs = cKDTree(positions).query_pairs(2.0 * h * (1 - 1e-12), output_type="ndarray")
    if active is not None and len(pairs):
        pairs = pairs[active[pairs[:, 0]] & active[pairs[:, 1]]]
    i = np.concatenate([pairs[:, 0], pairs[:, 1]]).astype(np.int64)
    j = np.concatenate([pairs[:, 1], pairs[:, 0]]).astype(np.int64)
    order = np.lexsort((j, i))
    i, j = i[order], j[order]
    diff = positions[i] - positions[j]
    r = np.linalg.norm(diff, axis=1)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(i, minlength=n), out=offsets[1:])
    return Neighbours(offsets, j, i, r, diff / r[:, None], wendland_c2_derivative(r, h), h)


def moment_matrices(neighbours: Neighbours, volume: NDArray[np.float64]) -> NDArray[np.float64]:
    """M_i = −Σ_j (x_i − x_j) ⊗ ∇_i W_ij V_j = Σ_j r_ij |W′_ij| V_j e_ij ⊗ e_ij, (N, 3, 3).

    Symmetric positive semi-definite; ≈ 0.98 I inside a lattice, eigenvalues ≈ 0.5 across a
    flat free surface, → 0 where the support is cut on several sides (thin walls, edges).
    """
    x_ij = neighbours.distance[:, None] * neighbours.direction
    contrib = -np.einsum("pa,pb->pab", x_ij, neighbours.gradient_of_kernel())
    contrib *= volume[neighbours.index][:, None, None]
    return sum_by_row(contrib, neighbours.offsets)


def correction_matrices(neighbours: Neighbours, volume: NDArray[np.float64]) -> NDArray[np.float64]:
    """Kernel-gradient correction B_i = M_i⁻¹ with M_i = −Σ_j (x_i − x_j) ⊗ ∇_i W_ij V_j.

    With B the corrected gradient Σ_j (u_j − u_i) B_i ∇_i W_ij V_j is exact for linear fields
    at every particle, including those whose kernel support is cut by the surface. Particles
    with too few neighbours to invert M (isolated, or on a line) get B = I. (N, 3, 3).
    """
    n = len(neighbours.offsets) - 1
    m = moment_matrices(neighbours, volume)
    b = np.tile(np.eye(3), (n, 1, 1))
    good = np.abs(np.linalg.det(m)) > 1e-6
    b[good] = np.linalg.inv(m[good])
    return b


def sum_by_row(values: NDArray[np.float64], offsets: NDArray[np.int64]) -> NDArray[np.float64]:
    """Sum per-pair values over each particle's CSR segment; particles without pairs get 0."""
    n = len(offsets) - 1
    out = np.zeros((n, *values.shape[1:]))
    nonempty = offsets[1:] > offsets[:-1]
    if nonempty.any():
        out[nonempty] = np.add.reduceat(values, offsets[:-1][nonempty], axis=0)
    return out


def clamped_correction(
    neighbours: Neighbours, volume: NDArray[np.float64], floor: float
) -> NDArray[np.float64]:
    """B_i = M_i⁻¹ with the eigenvalues of the (symmetric) moment matrix M_i raised to ≥ floor.

    M_i = Σ_j r_ij |W′_ij| V_j e_ij ⊗ e_ij is symmetric positive semi-definite; in the interior
    of a lattice its eigenvalues are ≈ 0.98, at a flat free surface ≈ 0.5 across it and at a
    cube's corner ≥ 0.22. Where the support is cut on several sides (edges of thin walls, a
    particle with few neighbours) an eigenvalue falls towards 0 and M⁻¹ amplifies the gradient
    along it without bound — the stiffness, and with it the stable explicit step, follow.
    Raising the small eigenvalues keeps the correction exact for linear fields wherever they
    are ≥ floor and bounds ‖B‖ by 1/floor elsewhere. (N, 3, 3)
    """
    m = moment_matrices(neighbours, volume)
    m = 0.5 * (m + m.transpose(0, 2, 1))
    eig, vec = np.linalg.eigh(m)
    inv = 1.0 / np.maximum(eig, floor)
    return np.einsum("nab,nb,ncb->nac", vec, inv, vec)

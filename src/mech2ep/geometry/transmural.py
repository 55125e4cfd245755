"""Transmural coordinate φ ∈ [0, 1] from a Laplace problem on the particle lattice.

Δφ = 0 in the tissue, φ = 0 on endocardial particles, φ = 1 on epicardial ones, and no flux
elsewhere (the base). On the lattice the Laplacian is the 7-point finite-difference stencil
with missing neighbour links dropped, which is the no-flux condition on the staircase
boundary; it is second-order accurate in the interior.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from mech2ep.geometry.particles import FACE_OFFSETS, Lattice


def graph_laplacian(lattice: Lattice) -> sp.csr_matrix:
    """L = D − A over face-neighbour links (positive semi-definite, unit link weights)."""
    n = len(lattice.index)
    rows, cols = [], []
    for offset in FACE_OFFSETS[::2]:  # +x, +y, +z: each link once
        j = lattice.neighbour(offset)
        has = j >= 0
        rows.append(np.flatnonzero(has))
        cols.append(j[has])
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    adjacency = sp.coo_matrix((np.ones(len(r)), (r, c)), shape=(n, n)).tocsr()
    adjacency = adjacency + adjacency.T
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    return (sp.diags(degree) - adjacency).tocsr()


def solve_laplace(
    laplacian: sp.csr_matrix, fixed: NDArray[np.bool_], values: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Solve L u = 0 with u = values where fixed (Dirichlet), no flux elsewhere.

    Every connected part of the lattice must hold at least one fixed particle.
    """
    u = np.where(fixed, values, 0.0).astype(np.float64)
    free = ~fixed
    if not free.any():
        return u
    a = laplacian[free][:, free].tocsr()
    rhs = -laplacian[free][:, fixed] @ u[fixed]
    # Symmetric positive definite (every part touches a fixed particle): conjugate gradients
    # with a Jacobi preconditioner. Sparse LU fills in badly in 3-D (docs/decisions.md).
    jacobi = sp.diags(1.0 / a.diagonal())
    solution, status = spla.cg(a, rhs, rtol=1e-10, atol=0.0, maxiter=20 * a.shape[0], M=jacobi)
    if status != 0:
        raise RuntimeError(f"Laplace solve did not converge (CG status {status})")
    u[free] = solution
    return u


def transmural_coordinate(
    lattice: Lattice, endo: NDArray[np.bool_], epi: NDArray[np.bool_]
) -> NDArray[np.float64]:
    """φ: 0 on endocardial particles, 1 on epicardial ones, harmonic in between.

    A particle flagged both (a wall one particle thick) is fixed at ½.
    """
    fixed = endo | epi
    values = np.where(endo & epi, 0.5, np.where(epi, 1.0, 0.0))
    phi = solve_laplace(graph_laplacian(lattice), fixed, values)
    return np.clip(phi, 0.0, 1.0)


def distance_coordinate(lattice: Lattice) -> NDArray[np.float64]:
    """φ from the distance d to the outer surface: 1 at the surface, 0 deepest inside.

    φ = 1 − (d − d_min)/(d_max − d_min), for shapes whose endocardium cannot be told apart
    from the epicardium.
    """
    d = lattice.distance_to_outside()
    span = max(float(d.max() - d.min()), 1e-12)
    return 1.0 - (d - d.min()) / span

"""Linear tetrahedra (P1): shape-function gradients, volumes and lumped nodal volumes.

One quadrature point per element is exact for every P1 quantity here (gradients are
constant on a tetrahedron). Units: mm, mm³.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError

__all__ = ["gradients", "nodal_volumes", "oriented", "volumes"]


def _edges(nodes: NDArray[np.float64], tets: NDArray[np.int64]) -> NDArray[np.float64]:
    x = nodes[tets]  # (M, 4, 3)
    return np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]], axis=2)


def volumes(nodes: NDArray[np.float64], tets: NDArray[np.int64]) -> NDArray[np.float64]:
    """Signed volume of every tetrahedron, mm³ (positive when ``oriented``)."""
    return np.linalg.det(_edges(nodes, tets)) / 6.0


def oriented(nodes: NDArray[np.float64], tets: NDArray[np.int64]) -> NDArray[np.int64]:
    """The tetrahedra with two nodes swapped where needed, so every volume is positive;
    a degenerate element (volume ≤ 1e-12 of the mean) is a one-line error."""
    tets = np.array(tets, dtype=np.int64, copy=True)
    v = volumes(nodes, tets)
    flip = v < 0
    tets[flip, 2], tets[flip, 3] = tets[flip, 3].copy(), tets[flip, 2].copy()
    size = np.abs(v)
    if len(size) and size.min() <= 1e-12 * size.mean():
        raise Mech2epError(f"mesh: {int((size <= 1e-12 * size.mean()).sum())} flat tetrahedra")
    return tets


def gradients(
    nodes: NDArray[np.float64], tets: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(grad, volume)``: ∇N_a of the four shape functions of every element, (M, 4, 3)
    1/mm, and the element volumes (M,) mm³ (the tetrahedra must be ``oriented``)."""
    edges = _edges(nodes, tets)  # columns x1-x0, x2-x0, x3-x0
    inverse = np.linalg.inv(edges)  # rows: ∇ of the barycentric coordinates 1, 2, 3
    grad = np.empty((len(tets), 4, 3))
    grad[:, 1:] = inverse
    grad[:, 0] = -inverse.sum(axis=1)
    return grad, np.linalg.det(edges) / 6.0


def nodal_volumes(
    n_nodes: int, tets: NDArray[np.int64], volume: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Lumped volume of every node: a quarter of each element it belongs to, mm³."""
    out = np.zeros(n_nodes)
    np.add.at(out, tets.ravel(), np.repeat(volume / 4.0, 4))
    return out

"""Fixtures of the solid-mechanics tests: lattice blocks of particles and affine motions,
written for the tests (not taken from ``mech2ep.verify``). Units: mm, kPa."""

from __future__ import annotations

import numpy as np

from mech2ep.sim.solid import SolidConfig, SPHSolid


def lattice_box(counts: tuple[int, int, int], dp: float) -> np.ndarray:
    """Centres (k + ½) dp of a cubic lattice of ``counts`` particles along x, y, z, (N, 3) mm."""
    axes = [(np.arange(n) + 0.5) * dp for n in counts]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def box_solid(
    x: np.ndarray, dp: float, config: SolidConfig, fixed: np.ndarray | None = None
) -> SPHSolid:
    """An SPH solid of particles of volume dp³ at ``x``, fibres along e₁, sheets along e₂."""
    n = len(x)
    return SPHSolid(
        x,
        np.full(n, dp**3),
        np.tile([1.0, 0.0, 0.0], (n, 1)),
        np.tile([0.0, 1.0, 0.0], (n, 1)),
        dp,
        config,
        fixed=fixed,
    )


def affine(x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Displacements u = (A − I) X of the affine motion x = A X, (N, 3) mm."""
    return x @ (a - np.eye(3)).T

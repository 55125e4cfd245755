"""Free-form deformation (Sederberg & Parry 1986) with a Bernstein-polynomial lattice.

A box with corner ``origin`` and edge lengths ``lengths`` holds an N×N×N lattice of control
points, stored in the box's normalised coordinates s ∈ [0, 1]³. A point with normalised
coordinates s maps to

    x' = origin + lengths ⊙ Σ_ijk B_i(s₁) B_j(s₂) B_k(s₃) P_ijk,

with B the Bernstein polynomials of degree N − 1. At the regular lattice P_ijk = (i, j, k)/(N−1)
the map is the identity (Bernstein polynomials reproduce linear functions), and because the map
is linear in P, an affine map of the control points maps every point affinely. Random shapes
perturb P by Gaussian noise in normalised coordinates, as PyGeM does (its ``array_mu_*``).

References
----------
Sederberg, T. W. & Parry, S. R. (1986). Free-form deformation of solid geometric models.
SIGGRAPH Comput. Graph. 20(4), 151–160.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import comb

_CHUNK = 4096  # points per evaluation block: keeps the (chunk, N, N, 3) temporary small


def bernstein(s: NDArray[np.float64], degree: int) -> NDArray[np.float64]:
    """Bernstein basis B_{i,degree}(s), shape (len(s), degree + 1)."""
    i = np.arange(degree + 1)
    s = s[:, None]
    return comb(degree, i) * s**i * (1.0 - s) ** (degree - i)


def bernstein_derivative(s: NDArray[np.float64], degree: int) -> NDArray[np.float64]:
    """d/ds of the Bernstein basis, shape (len(s), degree + 1)."""
    if degree == 0:
        return np.zeros((len(s), 1))
    lower = bernstein(s, degree - 1)
    out = np.zeros((len(s), degree + 1))
    out[:, 1:] += lower
    out[:, :-1] -= lower
    return degree * out


def regular_lattice(n: int) -> NDArray[np.float64]:
    """Control points (n, n, n, 3) of the identity map, in normalised coordinates."""
    g = np.linspace(0.0, 1.0, n)
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1)


@dataclass(frozen=True)
class FreeFormDeformation:
    """A Bernstein lattice deformation of the box [origin, origin + lengths] (mm).

    Attributes
    ----------
    origin : (3,) lower box corner, mm
    lengths : (3,) box edge lengths, mm
    control : (N, N, N, 3) control points in normalised box coordinates
    """

    origin: NDArray[np.float64]
    lengths: NDArray[np.float64]
    control: NDArray[np.float64]

    @classmethod
    def identity(
        cls, lower: NDArray[np.float64], upper: NDArray[np.float64], n: int
    ) -> FreeFormDeformation:
        """The identity deformation of box [lower, upper] with n³ control points."""
        if n < 2:
            raise ValueError(f"an FFD lattice needs at least 2 control points per axis, got {n}")
        lower = np.asarray(lower, dtype=np.float64)
        return cls(lower, np.asarray(upper, dtype=np.float64) - lower, regular_lattice(n))

    @classmethod
    def random(
        cls,
        lower: NDArray[np.float64],
        upper: NDArray[np.float64],
        n: int,
        sigma: float,
        rng: np.random.Generator,
    ) -> FreeFormDeformation:
        """Control points perturbed by N(0, sigma²) in normalised coordinates."""
        ffd = cls.identity(lower, upper, n)
        return ffd.with_control(ffd.control + rng.normal(0.0, sigma, ffd.control.shape))

    def with_control(self, control: NDArray[np.float64]) -> FreeFormDeformation:
        """The same box with other control points."""
        return FreeFormDeformation(self.origin, self.lengths, np.asarray(control, np.float64))

    @property
    def n(self) -> int:
        """Control points per axis."""
        return int(self.control.shape[0])

    def normalise(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Box coordinates s ∈ [0, 1]³ of points (P, 3); raises if any lies outside the box."""
        s = (np.asarray(points, dtype=np.float64) - self.origin) / self.lengths
        if (s < -1e-12).any() or (s > 1.0 + 1e-12).any():
            raise ValueError("points lie outside the FFD box")
        return np.clip(s, 0.0, 1.0)

    def __call__(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Deformed positions of points (P, 3), mm."""
        s = self.normalise(points)
        out = np.empty_like(s)
        for a in range(0, len(s), _CHUNK):
            b = [bernstein(s[a : a + _CHUNK, k], self.n - 1) for k in range(3)]
            out[a : a + _CHUNK] = _contract(b, self.control)
        return self.origin + self.lengths * out

    def jacobian_determinant(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """det(∂x'/∂x) at points (P, 3); ≤ 0 where the deformation folds space."""
        s = self.normalise(points)
        det = np.empty(len(s))
        for a in range(0, len(s), _CHUNK):
            blk = s[a : a + _CHUNK]
            b = [bernstein(blk[:, k], self.n - 1) for k in range(3)]
            db = [bernstein_derivative(blk[:, k], self.n - 1) for k in range(3)]
            # Column k of the Jacobian in normalised coordinates: ∂(Σ B P)/∂s_k.
            cols = [
                _contract([db[k] if m == k else b[m] for m in range(3)], self.control)
                for k in range(3)
            ]
            # det(diag(L) J_s diag(1/L)) = det(J_s)
            det[a : a + _CHUNK] = np.linalg.det(np.stack(cols, axis=-1))
        return det


def _contract(
    basis: list[NDArray[np.float64]], control: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Σ_ijk basis0[p,i] basis1[p,j] basis2[p,k] control[i,j,k,:] for each point p."""
    n = control.shape[0]
    # One GEMM over k, then two batched mat-vecs over j and i (einsum does not use BLAS here).
    t = np.tensordot(basis[2], control, axes=([1], [2]))  # (p, i, j, c)
    t = np.matmul(t.transpose(0, 1, 3, 2).reshape(len(t), n * 3, n), basis[1][:, :, None])
    t = t.reshape(-1, n, 3)  # (p, i, c)
    return np.matmul(t.transpose(0, 2, 1), basis[0][:, :, None])[:, :, 0]

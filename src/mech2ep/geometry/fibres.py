"""Rule-based muscle fibres and sheets (after Quarteroni et al. 2017 / Bayer et al. 2012).

At each particle, with ê_t the transmural direction (∇φ, endocardium → epicardium) and ê_L
the apex → base axis:

    ê_c = ê_L × ê_t / |ê_L × ê_t|        circumferential
    ê_l = ê_t × ê_c                      longitudinal (ê_L projected orthogonal to ê_t)
    θ = (θ_epi − θ_endo) φ + θ_endo      helix angle
    f = cos θ ê_c + sin θ ê_l,  s = ê_t  fibre and sheet

θ is measured from ê_c toward the base, so on the LV free wall (ê_t outward, ê_L up) a
negative θ_epi is a left-handed epicardial helix and a positive θ_endo a right-handed
endocardial one. Fibres and sheets are axial: f and −f describe the same tissue.

References
----------
Bayer, J. D. et al. (2012). A novel rule-based algorithm for assigning myocardial fiber
orientation to computational heart models. Ann. Biomed. Eng. 40, 2243–2254.
Quarteroni, A. et al. (2017). Integrated heart—coupling multiscale and multiphysics models
for the simulation of the cardiac function. CMAME 314, 345–407.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from mech2ep.geometry.particles import Lattice

# Lattice offsets of the 26-neighbourhood, used for least-squares gradients.
_OFFSETS = np.array([o for o in itertools.product((-1, 0, 1), repeat=3) if any(o)], dtype=np.int64)
# Below this |ê_L × ê_t| the circumferential direction is undefined (apex, flat base).
_DEGENERATE = 0.1


def lattice_gradient(lattice: Lattice, u: NDArray[np.float64]) -> NDArray[np.float64]:
    """Least-squares gradient of a particle field over each particle's 26 lattice neighbours.

    Exact for linear fields wherever a particle has three non-coplanar neighbours; units of
    u per mm.
    """
    n = len(u)
    a = np.zeros((n, 3, 3))
    b = np.zeros((n, 3))
    for offset in _OFFSETS:
        j = lattice.neighbour(offset)
        has = j >= 0
        d = offset * lattice.dp
        w = 1.0 / float(d @ d)
        a[has] += w * np.outer(d, d)
        b[has] += w * d * (u[j[has]] - u[has])[:, None]
    return np.einsum("nij,nj->ni", np.linalg.pinv(a), b)


def unit(
    v: NDArray[np.float64], fallback: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """Rows of v normalised to unit length; zero rows become ``fallback`` (default ê_x)."""
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    out = v / np.where(norm > 0, norm, 1.0)
    if fallback is None:
        fallback = np.array([1.0, 0.0, 0.0])
    out[norm[:, 0] == 0] = fallback
    return out


def local_frames(
    transmural: NDArray[np.float64], long_axis: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Orthonormal (ê_c, ê_l, ê_t) per particle from transmural directions and the long axis.

    Where ê_t is nearly parallel to the long axis (the apex), ê_c is taken about a fixed axis
    perpendicular to it instead, so the frame stays defined.
    """
    e_t = unit(transmural)
    axis = long_axis / np.linalg.norm(long_axis)
    cross = np.cross(axis, e_t)
    small = np.linalg.norm(cross, axis=1) < _DEGENERATE
    if small.any():
        helper = np.eye(3)[np.argmin(np.abs(axis))]
        other = np.cross(axis, helper)
        cross[small] = np.cross(other / np.linalg.norm(other), e_t[small])
    e_c = unit(cross)
    e_l = np.cross(e_t, e_c)
    return e_c, e_l, e_t


def fibres_and_sheets(
    phi: NDArray[np.float64],
    transmural: NDArray[np.float64],
    long_axis: NDArray[np.float64],
    theta_epi: float,
    theta_endo: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Unit fibre and sheet directions (N, 3); angles in degrees.

    Parameters
    ----------
    phi : (N,) transmural coordinate, 0 endocardium, 1 epicardium
    transmural : (N, 3) transmural directions (need not be normalised)
    long_axis : (3,) apex → base direction
    theta_epi, theta_endo : helix angles at the epicardium and endocardium, degrees
    """
    e_c, e_l, e_t = local_frames(transmural, long_axis)
    theta = np.deg2rad((theta_epi - theta_endo) * phi + theta_endo)[:, None]
    fibre = np.cos(theta) * e_c + np.sin(theta) * e_l
    return fibre, e_t


def helix_angle(
    fibre: NDArray[np.float64], e_c: NDArray[np.float64], e_l: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Helix angle (degrees, in [−90, 90)) of axial fibres in the frame (ê_c, ê_l)."""
    along_l = np.einsum("ij,ij->i", fibre, e_l)
    along_c = np.einsum("ij,ij->i", fibre, e_c)
    return (np.rad2deg(np.arctan2(along_l, along_c)) + 90.0) % 180.0 - 90.0

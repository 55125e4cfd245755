"""The long-axis cut: the plane y = y₀ through the middle of the reference heart.

The cut follows the tissue: it is made in reference coordinates, so the same particles lie
on it in every frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from mech2ep.analysis.particle_mesh import ParticleMesh

__all__ = ["cut_heart", "cut_plane"]


def cut_plane(reference: ArrayLike) -> float:
    """y₀ of the long-axis cut, mm: the middle of the reference heart's extent along y."""
    y = np.asarray(reference, dtype=np.float64)[:, 1]
    return float(0.5 * (y.min() + y.max()))


def cut_heart(
    mesh: ParticleMesh,
    positions: ArrayLike,
    values: ArrayLike,
    reference: ArrayLike,
    y0: float | None = None,
) -> tuple[Any, Any]:
    """The half of the heart at reference y ≥ ``y0``: (its outer surface, the cut face).

    The solid mesh at ``positions`` ((N, 3), mm) is clipped where the reference y coordinate
    (``reference`` (N, 3), mm) equals ``y0`` (default :func:`cut_plane`), a plane that
    contains the long axis (z): the same tissue lies on the cut in every frame. Both parts
    are ``PolyData`` with the point array ``v`` (``values`` interpolated) and ``cut`` (the
    reference y, mm); the cut face's points have ``cut == y0``.
    """
    ref = mesh.check_positions(reference)
    reference_y = ref[:, 1]
    plane = cut_plane(ref) if y0 is None else float(y0)
    grid = mesh.grid(positions, {"v": values, "cut": reference_y})
    half = grid.clip_scalar(scalars="cut", value=plane, invert=False)
    surface = half.extract_surface(algorithm="dataset_surface").triangulate()
    if surface.n_cells == 0:
        return surface, surface
    tolerance = 1e-4 * mesh.dp
    on_plane = np.abs(np.asarray(surface.point_data["cut"]) - plane) <= tolerance
    faces = surface.faces.reshape(-1, 4)[:, 1:]
    flat = on_plane[faces].all(axis=1)
    outer = surface.extract_cells(~flat).extract_surface(algorithm="dataset_surface")
    face = surface.extract_cells(flat).extract_surface(algorithm="dataset_surface")
    return outer, face

"""Structured tetrahedral meshes of boxes, for the verification cases (slabs, bars, blocks).

Each cube of a regular grid is split into six tetrahedra around its main diagonal (the Kuhn
split), so neighbouring cubes share their face diagonals and the mesh is conforming.
Units: mm.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError
from mech2ep.fem.p1 import oriented

__all__ = ["box_mesh", "cube_mesh"]

#: The six tetrahedra of a unit cube by corner index (bit 0: +x, bit 1: +y, bit 2: +z), each a
#: path 0 → ... → 7 that raises one coordinate at a time.
_KUHN = np.array(
    [[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7], [0, 4, 6, 7]]
)


def box_mesh(
    lengths: tuple[float, float, float],
    counts: tuple[int, int, int],
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """``(nodes (N, 3), tets (M, 4))`` of the box ``origin + [0, L_x] × [0, L_y] × [0, L_z]``
    (mm) cut into ``counts`` cuboids along x, y, z, six tetrahedra each."""
    if not all(length > 0 for length in lengths) or min(counts) < 1:
        raise Mech2epError(f"box mesh: lengths {lengths} mm and counts {counts} must be positive")
    axes = [
        np.linspace(o, o + length, n + 1)
        for o, length, n in zip(origin, lengths, counts, strict=True)
    ]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    nx, ny, nz = (int(c) for c in counts)
    index = np.arange(len(grid)).reshape(nx + 1, ny + 1, nz + 1)
    i, j, k = (a.ravel() for a in np.meshgrid(range(nx), range(ny), range(nz), indexing="ij"))
    corners = np.stack(
        [index[i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1)] for c in range(8)], axis=1
    )
    return grid, oriented(grid, corners[:, _KUHN].reshape(-1, 4))


def cube_mesh(
    cells: tuple[int, int, int], h: float, origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A box of ``cells`` cubes of edge ``h`` mm (:func:`box_mesh`)."""
    if not h > 0:
        raise Mech2epError(f"box mesh: element size h = {h} must be > 0 mm")
    lengths = (cells[0] * h, cells[1] * h, cells[2] * h)
    return box_mesh(lengths, cells, origin)

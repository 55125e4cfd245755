"""Particles on a cubic lattice inside a closed surface, their surface flags and regions.

Lattice sites sit at ((i, j, k) + ½) dp in the surface's own coordinates, so the same surface
gives the same particles. Particles keep their integer lattice index, which makes the six
face neighbours of every particle a table look-up (used for surface flags and the Laplace
problems of :mod:`mech2ep.geometry.transmural`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from mech2ep.errors import Mech2epError
from mech2ep.geometry.labels import LABEL_TO_FLAG, Region, SurfaceFlag, SurfaceLabel
from mech2ep.geometry.surface import LabelledSurface

FACE_OFFSETS = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.int64
)


@dataclass(frozen=True)
class Lattice:
    """Particles on a cubic lattice.

    Attributes
    ----------
    dp : lattice spacing, mm
    index : (N, 3) int64 lattice indices; position = (index + ½) dp
    lookup : 3-D int64 array, particle number at a (shifted) lattice index or −1
    shift : (3,) index offset of ``lookup`` (lookup[index − shift] is the particle)
    """

    dp: float
    index: NDArray[np.int64]
    lookup: NDArray[np.int64]
    shift: NDArray[np.int64]

    @property
    def positions(self) -> NDArray[np.float64]:
        """(N, 3) particle positions, mm."""
        return np.asarray((self.index + 0.5) * self.dp, dtype=np.float64)

    def neighbour(self, offset: NDArray[np.int64]) -> NDArray[np.int64]:
        """Particle number of each particle's neighbour at a lattice offset, or −1."""
        idx = self.index + offset - self.shift
        inside = np.all((idx >= 0) & (idx < np.array(self.lookup.shape)), axis=1)
        out = np.full(len(self.index), -1, dtype=np.int64)
        i = idx[inside]
        out[inside] = self.lookup[i[:, 0], i[:, 1], i[:, 2]]
        return out

    def distance_to_outside(self) -> NDArray[np.float64]:
        """Euclidean distance (mm) from each particle to the nearest empty lattice site, − dp/2.

        Approximates the distance to the bounding surface, which lies about half a
        spacing beyond the last particle.
        """
        occupied = np.pad(self.lookup >= 0, 1)
        edt = ndimage.distance_transform_edt(occupied)
        i = self.index - self.shift + 1
        return (edt[i[:, 0], i[:, 1], i[:, 2]] - 0.5) * self.dp


#: Bytes the fill needs per lattice cell of the surface's bounding box (the cell indices, the
#: inside test's points and flags, labels and lookup; measured peak ≈ 100 B/cell).
BYTES_PER_CELL = 128
#: The fill may use at most this fraction of the memory available when it starts.
MEMORY_FRACTION = 0.5


def _available_memory() -> int:
    """Bytes of physical memory available now (the total if the OS does not say)."""
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return 8 * 2**30


def _check_lattice_size(shape: NDArray[np.int64], dp: float) -> None:
    """Refuse, before allocating, a lattice whose fill would not fit in memory."""
    cells = int(np.prod(shape.astype(np.float64)))
    available = _available_memory()
    need, have = cells * BYTES_PER_CELL, MEMORY_FRACTION * available
    if need > have:
        smallest = dp * (need / have) ** (1 / 3)
        raise Mech2epError(
            f"--dp {dp:g}: the heart's bounding box holds {cells:.3g} lattice cells, about "
            f"{need / 2**30:.0f} GiB to fill, more than half the {available / 2**30:.0f} GiB "
            f"available; use --dp {smallest:.2g} or more"
        )


def fill(surface: LabelledSurface, dp: float) -> tuple[Lattice, int]:
    """Lattice particles inside a closed surface, keeping the largest face-connected body.

    Returns
    -------
    lattice, number of particles dropped as islands not face-connected to the main body
    """
    import trimesh

    lo = np.floor(surface.vertices.min(axis=0) / dp).astype(np.int64) - 1
    hi = np.ceil(surface.vertices.max(axis=0) / dp).astype(np.int64) + 1
    _check_lattice_size(hi - lo, dp)
    axes = [np.arange(lo[k], hi[k]) for k in range(3)]
    index = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    mesh = trimesh.Trimesh(surface.vertices, surface.faces, process=False)
    inside = mesh.contains((index + 0.5) * dp)
    occupied = np.zeros(hi - lo, dtype=bool)
    occupied.reshape(-1)[inside] = True
    labels, n_bodies = ndimage.label(occupied)  # face (6-) connectivity
    if n_bodies == 0:
        raise Mech2epError(
            f"no particles fit inside the surface at dp = {dp} mm (surface extent "
            f"{np.ptp(surface.vertices, axis=0).round(1).tolist()} mm): use a smaller --dp"
        )
    sizes = np.bincount(labels.ravel())[1:]
    main = labels == (np.argmax(sizes) + 1)
    dropped = int(sizes.sum() - sizes.max())
    cells = np.argwhere(main)
    lookup = np.full(main.shape, -1, dtype=np.int64)
    lookup[main] = np.arange(len(cells))  # argwhere and boolean indexing share C order
    return Lattice(dp, cells + lo, lookup, lo), dropped


def surface_flags(lattice: Lattice, surface: LabelledSurface) -> NDArray[np.uint8]:
    """Bitmask of :class:`SurfaceFlag` per particle: which labelled surfaces it touches.

    A particle touches a surface across each missing face neighbour; the label there is the
    label of the surface triangle nearest to the midpoint between particle and missing site.
    """
    tree = cKDTree(surface.face_centres)
    flag_of_label = np.zeros(256, dtype=np.uint8)
    for label, flag in LABEL_TO_FLAG.items():
        flag_of_label[int(label)] = int(flag)
    flags = np.zeros(len(lattice.index), dtype=np.uint8)
    x = lattice.positions
    for offset in FACE_OFFSETS:
        missing = lattice.neighbour(offset) < 0
        if missing.any():
            probe = x[missing] + 0.5 * lattice.dp * offset
            _, face = tree.query(probe)
            flags[missing] |= flag_of_label[surface.labels[face]]
    return flags


def wall_regions(positions: NDArray[np.float64], surface: LabelledSurface) -> NDArray[np.uint8]:
    """LV free wall, RV free wall or septum per particle, from distances to labelled surfaces.

    A particle lies between the two nearest of {LV endocardium, RV endocardium, epicardium}:
    LV endo + RV endo is septum, LV endo + epi is LV free wall, RV endo + epi is RV free wall.
    Surfaces without LV and RV endocardia give :attr:`Region.UNKNOWN`.
    """
    d_lv, d_rv, d_epi = (
        _distance_to(surface, k, positions)
        for k in (SurfaceLabel.LV_ENDO, SurfaceLabel.RV_ENDO, SurfaceLabel.EPI)
    )
    if d_lv is None or d_rv is None or d_epi is None:
        return np.full(len(positions), int(Region.UNKNOWN), dtype=np.uint8)
    farthest = np.argmax(np.stack([d_lv, d_rv, d_epi]), axis=0)
    code = np.array([Region.RV_FREE_WALL, Region.LV_FREE_WALL, Region.SEPTUM], dtype=np.uint8)
    return code[farthest]


def with_base_layer(
    wall: NDArray[np.uint8],
    positions: NDArray[np.float64],
    surface: LabelledSurface,
    base_depth: float,
) -> NDArray[np.uint8]:
    """Wall regions, with particles within ``base_depth`` mm of the base as :attr:`Region.BASE`."""
    out = wall.copy()
    d_base = _distance_to(surface, SurfaceLabel.BASE, positions)
    if d_base is not None:
        out[d_base <= base_depth] = int(Region.BASE)
    return out


def _distance_to(
    surface: LabelledSurface, label: SurfaceLabel, positions: NDArray[np.float64]
) -> NDArray[np.float64] | None:
    """Distance (mm) from each position to the nearest centroid of one label's triangles."""
    mask = surface.labels == label
    if not mask.any():
        return None
    return np.asarray(cKDTree(surface.face_centres[mask]).query(positions)[0])


def has_flag(flags: NDArray[np.uint8], flag: SurfaceFlag) -> NDArray[np.bool_]:
    """Which particles carry a flag (any of its bits)."""
    return (flags & int(flag)) != 0

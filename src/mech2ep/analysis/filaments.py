"""Phase singularities and scroll-wave filaments of a voltage sequence on lattice particles.

A rotor's tip is a point around which the phase of the tissue's oscillation takes every value;
in 3-D these points form filaments. With voltage alone, the phase comes from a time-delay
embedding (Gray, Pertsov & Jalife 1998, Nature 392:75; the same construction as Clayton et al.
2006, Prog Biophys Mol Biol 90:378, for 3-D filaments):

    theta(t) = atan2(v(t - tau) - v*, v(t) - v*)

with ``v*`` inside the loop that an action potential traces in the (v(t), v(t - tau)) plane
(0.5 for the normalised models here) and ``tau`` about a quarter of a rotation period. The
winding number of theta around each lattice plaquette (the square of four neighbouring
particles) is the topological charge it encloses: ±1 where a filament pierces it, 0 elsewhere.
Pierced plaquettes that share a lattice cube belong to one filament, so the filaments of a
frame are the connected components of that graph; a filament's length is its number of
pierced plaquettes times the spacing (to within a factor √2 for oblique filaments).

The particles must sit on a cubic lattice (as every heart of :mod:`mech2ep.geometry.particles`
does in its reference configuration): the reference positions of a store, not deformed ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from mech2ep.errors import Mech2epError

__all__ = [
    "DEFAULT_DELAY_MS",
    "FrameFilaments",
    "LatticePlaquettes",
    "delay_phase",
    "filaments",
    "lattice_plaquettes",
]

#: Embedding delay, ms: about a quarter of the 150-250 ms rotation periods of reentry here.
DEFAULT_DELAY_MS = 50.0
#: The voltage the embedding turns around (the normalised models' mid-upstroke value).
PHASE_CENTRE = 0.5
#: Positions this far from lattice sites (in spacings) are not a lattice.
LATTICE_TOLERANCE = 0.05

# the two in-plane offsets of a plaquette whose normal is axis 0, 1, 2 (corners in cyclic order)
_PLANE = {0: ((0, 1, 0), (0, 0, 1)), 1: ((0, 0, 1), (1, 0, 0)), 2: ((1, 0, 0), (0, 1, 0))}


@dataclass(frozen=True)
class LatticePlaquettes:
    """The plaquettes of a particle lattice and the cubes that join them.

    Attributes
    ----------
    corners : (P, 4) particle numbers of each plaquette, in cyclic order (right-handed about
        the plaquette's normal axis)
    axis : (P,) the normal axis (0, 1, 2) of each plaquette
    centre : (P, 3) plaquette centres, in the units of the positions given
    links : (L, 2) pairs of plaquettes that are faces of one lattice cube of 8 particles
    spacing : lattice spacing, in the units of the positions given
    """

    corners: NDArray[np.int64]
    axis: NDArray[np.int64]
    centre: NDArray[np.float64]
    links: NDArray[np.int64]
    spacing: float


@dataclass(frozen=True)
class FrameFilaments:
    """The filaments of one frame.

    Attributes
    ----------
    count : number of filaments (connected sets of pierced plaquettes)
    length : total filament length, units of the positions (pierced plaquettes × spacing)
    charge : (P,) winding number of every plaquette (−1, 0, +1; rarely ±2)
    label : (P,) filament number of each pierced plaquette, −1 for the others
    """

    count: int
    length: float
    charge: NDArray[np.int64]
    label: NDArray[np.int64]


def lattice_plaquettes(positions: NDArray[np.floating]) -> LatticePlaquettes:
    """Plaquettes and cube links of particles on a cubic lattice (reference positions).

    Raises
    ------
    Mech2epError
        if the positions are not on one cubic lattice (e.g. deformed positions).
    """
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or len(x) < 4:
        raise Mech2epError(f"positions of shape {x.shape}: need (N >= 4, 3)")
    spacing = _spacing(x)
    rel = (x - x.min(axis=0)) / spacing
    index = np.rint(rel).astype(np.int64)
    if np.abs(rel - index).max() > LATTICE_TOLERANCE:
        raise Mech2epError(
            "phase singularities need particles on a cubic lattice (reference positions of a "
            f"store); these are up to {np.abs(rel - index).max():.2f} spacings off one"
        )
    lookup = np.full(index.max(axis=0) + 2, -1, dtype=np.int64)  # +2: a cell of padding
    lookup[tuple(index.T)] = np.arange(len(x))

    def at(offset: tuple[int, int, int]) -> NDArray[np.int64]:
        shifted = index + np.asarray(offset)
        return lookup[tuple(shifted.T)]

    corners, axes, keys = [], [], []
    for axis, (u, v) in _PLANE.items():
        uv = tuple(a + b for a, b in zip(u, v, strict=True))
        quad = np.stack([np.arange(len(x)), at(u), at(uv), at(v)], axis=1)  # type: ignore[arg-type]
        whole = np.all(quad >= 0, axis=1)
        corners.append(quad[whole])
        axes.append(np.full(int(whole.sum()), axis))
        keys.append(np.concatenate([index[whole], np.full((int(whole.sum()), 1), axis)], axis=1))
    corner = np.concatenate(corners)
    axis_of = np.concatenate(axes)
    key = np.concatenate(keys)  # (i, j, k, axis): the plaquette's lowest corner and normal
    centre = x[corner].mean(axis=1)
    links = _cube_links(key, lookup.shape)
    return LatticePlaquettes(corner, axis_of, centre, links, spacing)


def _spacing(x: NDArray[np.float64]) -> float:
    from scipy.spatial import cKDTree

    distance = cKDTree(x).query(x, k=2)[0][:, 1]
    return float(np.median(distance))


def _cube_links(key: NDArray[np.int64], shape: tuple[int, ...]) -> NDArray[np.int64]:
    """Pairs of plaquettes that bound the same lattice cube (all six faces present)."""
    dims = np.asarray(shape, dtype=np.int64) + 1
    code = ((key[:, 0] * dims[1] + key[:, 1]) * dims[2] + key[:, 2]) * 3 + key[:, 3]
    order = np.argsort(code)
    sorted_code = code[order]

    def find(
        i: NDArray[np.int64], j: NDArray[np.int64], k: NDArray[np.int64], a: int
    ) -> NDArray[np.int64]:
        c = ((i * dims[1] + j) * dims[2] + k) * 3 + a
        pos = np.searchsorted(sorted_code, c)
        pos = np.minimum(pos, len(sorted_code) - 1)
        return np.where(sorted_code[pos] == c, order[pos], -1)

    # a cube with lowest corner (i, j, k): faces x at i and i+1, y at j and j+1, z at k and k+1
    low = key[key[:, 3] == 0][:, :3]  # every cube has its low-x face among the x-plaquettes
    i, j, k = low.T
    faces = np.stack(
        [
            find(i, j, k, 0),
            find(i + 1, j, k, 0),
            find(i, j, k, 1),
            find(i, j + 1, k, 1),
            find(i, j, k, 2),
            find(i, j, k + 1, 2),
        ],
        axis=1,
    )
    faces = faces[np.all(faces >= 0, axis=1)]
    a, b = np.triu_indices(6, k=1)
    return np.stack([faces[:, a].ravel(), faces[:, b].ravel()], axis=1).astype(np.int64)


def delay_phase(
    voltage: NDArray[np.floating], delay_frames: int, centre: float = PHASE_CENTRE
) -> NDArray[np.float64]:
    """(T − d, N) phase, rad, of frames d … T−1 of ``voltage`` (T, N) by a delay of d frames."""
    v = np.asarray(voltage, dtype=np.float64)
    if delay_frames < 1 or delay_frames >= len(v):
        raise Mech2epError(
            f"phase delay of {delay_frames} frames: need 1 to {len(v) - 1} for {len(v)} frames"
        )
    return np.arctan2(v[:-delay_frames] - centre, v[delay_frames:] - centre)


def winding(phase: NDArray[np.float64], corners: NDArray[np.int64]) -> NDArray[np.int64]:
    """Winding number of ``phase`` (N,) around each plaquette (P, 4 corners in cyclic order)."""
    theta = phase[corners]
    step = np.diff(np.concatenate([theta, theta[:, :1]], axis=1), axis=1)
    step = (step + np.pi) % (2 * np.pi) - np.pi  # each step taken the short way round
    return np.rint(step.sum(axis=1) / (2 * np.pi)).astype(np.int64)


def frame_filaments(phase: NDArray[np.float64], lattice: LatticePlaquettes) -> FrameFilaments:
    """The filaments of one phase field (N,) on ``lattice``."""
    charge = winding(phase, lattice.corners)
    pierced = charge != 0
    label = np.full(len(charge), -1, dtype=np.int64)
    if not pierced.any():
        return FrameFilaments(0, 0.0, charge, label)
    ids = np.flatnonzero(pierced)
    renumber = np.full(len(charge), -1, dtype=np.int64)
    renumber[ids] = np.arange(len(ids))
    keep = pierced[lattice.links[:, 0]] & pierced[lattice.links[:, 1]]
    a, b = renumber[lattice.links[keep, 0]], renumber[lattice.links[keep, 1]]
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(ids), len(ids)))
    count, component = connected_components(graph, directed=False)
    label[ids] = component
    return FrameFilaments(int(count), float(len(ids) * lattice.spacing), charge, label)


def filaments(
    positions: NDArray[np.floating],
    voltage: NDArray[np.floating],
    dt_save: float,
    delay_ms: float = DEFAULT_DELAY_MS,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Filaments of every frame of a voltage sequence.

    Parameters
    ----------
    positions : (N, 3) reference (lattice) positions, mm
    voltage : (T, N) normalised voltage
    dt_save : time between frames, ms
    delay_ms : embedding delay, ms (rounded to whole frames, at least one)

    Returns
    -------
    (frames, count, length): the frame numbers that have a phase (d … T−1), the number of
    filaments in each and their total length, mm.
    """
    if dt_save <= 0:
        raise Mech2epError(f"dt_save {dt_save}: must be positive")
    delay = max(1, round(delay_ms / dt_save))
    lattice = lattice_plaquettes(positions)
    phases = delay_phase(voltage, delay)
    counts = np.zeros(len(phases), dtype=np.int64)
    lengths = np.zeros(len(phases))
    for k, phase in enumerate(phases):
        found = frame_filaments(phase, lattice)
        counts[k], lengths[k] = found.count, found.length
    return np.arange(delay, len(voltage), dtype=np.int64), counts, lengths

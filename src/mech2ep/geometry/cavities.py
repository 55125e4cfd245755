"""Endocardium of a single unlabelled surface: the faces that look into a cavity.

A bi-ventricular heart cut at the base is one closed surface: epicardium, the base ring and
both endocardia in one piece, so the nested-component rule of :func:`Heart.from_surface`
labels all of it epicardium, and φ and fibres come from the distance to it — symmetric through
the wall, with a fibre field that flips at mid-wall, which inverted particles in paced runs
with mechanics (issue 15.3). Here a face is endocardial when the ray along its outward normal
enters the tissue again: it looks across a cavity. Epicardial faces look away from the heart.

Measured on template hearts written as STL (labels dropped; dp 3 mm): 94–98 % of the
endocardial area found, no epicardial or base face taken for one. The cavities' opening gives
the long axis: the endocardial faces' area vectors sum to the opening's, which points from
apex to base (within 0.6–6° of the labelled base's normal on templates 1, 3 and 7).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mech2ep.geometry.labels import SurfaceLabel
from mech2ep.geometry.particles import fill
from mech2ep.geometry.surface import LabelledSurface

#: An endocardium counts as a cup open at the base when its area vectors sum to at least this
#: fraction of its area (an LV-like cup ≈ 0.1–0.2); a torus's hole-facing side sums to ≈ 0.
MIN_OPENING = 0.05


def face_geometry(
    surface: LabelledSurface,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Per face: centre (F, 3) mm, outward unit normal (F, 3) and area (F,) mm²."""
    v = surface.vertices[surface.faces]
    cross = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    twice = np.linalg.norm(cross, axis=1)
    outward = 1.0 if surface.volume > 0 else -1.0
    normal = outward * cross / np.maximum(twice, 1e-300)[:, None]
    return v.mean(axis=1), normal, 0.5 * twice


def faces_facing_tissue(surface: LabelledSurface, spacing: float) -> NDArray[np.bool_]:
    """Faces whose outward normal ray enters the tissue again (within the surface's extent).

    The tissue is the surface's fill on a lattice of ``spacing`` mm; the ray is sampled every
    ½ spacing from 1.5 spacings outside the face, so the face's own wall is never hit.
    """
    lattice, _ = fill(surface, spacing)
    occupied = lattice.lookup >= 0
    shape = np.array(occupied.shape)
    centre, normal, _ = face_geometry(surface)
    reach = float(np.linalg.norm(np.ptp(surface.vertices, axis=0)))
    hit = np.zeros(len(centre), dtype=bool)
    for distance in np.arange(1.5 * spacing, reach, 0.5 * spacing):
        cell = np.floor((centre + distance * normal) / spacing).astype(np.int64) - lattice.shift
        open_ = np.flatnonzero(~hit & np.all((cell >= 0) & (cell < shape), axis=1))
        c = cell[open_]
        hit[open_] = occupied[c[:, 0], c[:, 1], c[:, 2]]
    return hit


def opening_axis(surface: LabelledSurface, endo: NDArray[np.bool_]) -> NDArray[np.float64] | None:
    """Unit apex → base direction from the endocardial faces' summed area vectors, or None
    if they sum to less than :data:`MIN_OPENING` of their area (no cup-shaped cavity)."""
    _, normal, area = face_geometry(surface)
    total = float(area[endo].sum())
    summed = (normal[endo] * area[endo, None]).sum(axis=0)
    if total == 0 or np.linalg.norm(summed) < MIN_OPENING * total:
        return None
    return np.asarray(summed / np.linalg.norm(summed), dtype=np.float64)


def label_endocardium(surface: LabelledSurface, spacing: float) -> LabelledSurface:
    """``surface`` with its cavity-facing faces labelled ENDO, when they form a cup open at the
    base (:func:`opening_axis`); otherwise unchanged."""
    endo = faces_facing_tissue(surface, spacing)
    if not endo.any() or opening_axis(surface, endo) is None:
        return surface
    labels = surface.labels.copy()
    labels[endo] = SurfaceLabel.ENDO
    return surface.replace(labels=labels)

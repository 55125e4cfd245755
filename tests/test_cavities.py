"""Endocardium and long axis of a one-piece unlabelled heart surface, against the labels the
template generator gave the same surface."""

from __future__ import annotations

import numpy as np

from mech2ep.geometry import make_heart
from mech2ep.geometry.cavities import face_geometry, label_endocardium, opening_axis
from mech2ep.geometry.labels import SurfaceLabel
from mech2ep.geometry.surface import LabelledSurface
from shapes import torus


def test_cavity_faces_are_the_labelled_endocardia() -> None:
    """Template 1, seed 3: ≥ 90 % of the LV and RV endocardial area found (measured 98 %), at
    most 1 % of the rest taken (measured 0); the opening within 5° of the base's normal."""
    truth = make_heart(1, 3, 3.0).boundary
    bare = truth.replace(labels=np.full(len(truth.faces), SurfaceLabel.EPI, np.uint8))
    found = label_endocardium(bare, 3.0).labels == SurfaceLabel.ENDO
    _, normal, area = face_geometry(truth)
    endo = np.isin(truth.labels, [SurfaceLabel.LV_ENDO, SurfaceLabel.RV_ENDO])
    assert area[found & endo].sum() / area[endo].sum() >= 0.9
    assert area[found & ~endo].sum() / area[~endo].sum() <= 0.01
    base = truth.labels == SurfaceLabel.BASE
    base_normal = (normal[base] * area[base, None]).sum(axis=0)
    axis = opening_axis(truth, found)
    assert axis is not None
    cosine = float(axis @ base_normal / np.linalg.norm(base_normal))
    assert cosine >= np.cos(np.radians(5.0)), np.degrees(np.arccos(cosine))


def test_a_torus_has_no_cavity(tmp_path) -> None:
    """Its hole-facing side sees tissue across the hole, but the area vectors cancel: no cup,
    the surface stays as it was (distance-based φ, tests/test_heart.py)."""
    import pyvista as pv

    mesh = pv.read(torus(tmp_path / "torus.stl"))
    surface = LabelledSurface.from_pyvista(mesh)
    surface = surface.replace(labels=np.full(len(surface.faces), SurfaceLabel.EPI, np.uint8))
    assert np.array_equal(label_endocardium(surface, 3.0).labels, surface.labels)

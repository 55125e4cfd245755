"""Simple closed test shapes with known answers, written as surface files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyvista as pv


def _merge(outer: pv.PolyData, inner: pv.PolyData) -> pv.PolyData:
    inner = inner.copy()
    inner.flip_faces(inplace=True)  # cavity triangles face into the cavity
    return (outer.triangulate() + inner.triangulate()).clean()


def spherical_shell(path: Path, r_inner: float, r_outer: float) -> Path:
    """Two concentric spheres (mm) as one surface file."""
    outer = pv.Icosphere(radius=r_outer, nsub=5)
    inner = pv.Icosphere(radius=r_inner, nsub=5)
    _merge(outer, inner).save(path)
    return path


def capped_tube(path: Path, r_inner: float, r_outer: float, length: float) -> Path:
    """A thick-walled cylinder along z, closed at both ends by walls as thick as its side.

    Marching cubes (0.5 mm) of max(solid, −cavity) for two capped cylinders.
    """
    wall = r_outer - r_inner
    h = 0.5
    n = np.ceil(np.array([2 * r_outer + 4, 2 * r_outer + 4, length + 4]) / h).astype(int) + 1
    grid = pv.ImageData(dimensions=tuple(n), spacing=(h, h, h), origin=tuple(-(n - 1) * h / 2))
    x = np.asarray(grid.points)
    r = np.hypot(x[:, 0], x[:, 1])
    solid = np.maximum(r - r_outer, np.abs(x[:, 2]) - length / 2)
    cavity = np.maximum(r - r_inner, np.abs(x[:, 2]) - (length / 2 - wall))
    grid.point_data["f"] = np.maximum(solid, -cavity)
    grid.contour([0.0], scalars="f").triangulate().clean().save(path)
    return path


def torus(path: Path) -> Path:
    """A solid torus (ring radius 30 mm, tube radius 12 mm): one surface, no cavity."""
    pv.ParametricTorus(
        ringradius=30.0, crosssectionradius=12.0, u_res=120, v_res=60
    ).triangulate().clean().save(path)
    return path


def open_hemisphere(path: Path) -> Path:
    """A sphere with its top cut off: not closed."""
    sphere = pv.Sphere(radius=20.0, theta_resolution=40, phi_resolution=40)
    sphere.clip(normal="z", origin=(0, 0, 5.0), inplace=True)
    sphere.extract_surface(algorithm=None).triangulate().save(path)
    return path


def radial_frame(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cylindrical (ê_θ, ê_z, ê_r) about the z axis at points x."""
    e_r = x * np.array([1.0, 1.0, 0.0])
    e_r /= np.linalg.norm(e_r, axis=1, keepdims=True)
    e_z = np.tile([0.0, 0.0, 1.0], (len(x), 1))
    return np.cross(e_z, e_r), e_z, e_r


def random_frames(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """n random orthonormal (fibre, sheet) pairs of unit vectors."""
    f = rng.standard_normal((n, 3))
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    s = np.cross(f, rng.standard_normal((n, 3)))
    s /= np.linalg.norm(s, axis=1, keepdims=True)
    return f, s

"""Closed, labelled triangle surfaces: checks, remeshing (pyacvd), repair (pymeshfix), I/O."""

from __future__ import annotations

import dataclasses
import logging
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyvista as pv
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from mech2ep.errors import Mech2epError
from mech2ep.geometry.labels import SurfaceLabel

SURFACE_SUFFIXES = (".stl", ".obj", ".ply", ".vtk", ".vtp")


@dataclass(frozen=True)
class LabelledSurface:
    """A triangle surface with one label per triangle.

    Attributes
    ----------
    vertices : (V, 3) float64, mm
    faces : (F, 3) int64, vertex indices, counter-clockwise seen from outside
    labels : (F,) uint8, :class:`SurfaceLabel` codes
    """

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    labels: NDArray[np.uint8]

    def replace(self, **changes: object) -> LabelledSurface:
        """A copy with some fields replaced."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    def to_pyvista(self) -> pv.PolyData:
        """The surface as a pyvista mesh with cell array ``label``."""
        cells = np.hstack([np.full((len(self.faces), 1), 3), self.faces]).ravel()
        mesh = pv.PolyData(self.vertices, cells)
        mesh.cell_data["label"] = self.labels
        return mesh

    @classmethod
    def from_pyvista(
        cls, mesh: pv.PolyData, labels: NDArray[np.uint8] | None = None
    ) -> LabelledSurface:
        """Wrap a triangulated pyvista mesh; labels default to its ``label`` cell array or 0."""
        tri = mesh.triangulate() if not mesh.is_all_triangles else mesh
        faces = np.asarray(tri.faces).reshape(-1, 4)[:, 1:].astype(np.int64)
        if labels is None:
            labels = (
                np.asarray(tri.cell_data["label"], dtype=np.uint8)
                if "label" in tri.cell_data
                else np.zeros(len(faces), np.uint8)
            )
        return cls(np.asarray(tri.points, dtype=np.float64), faces, labels.astype(np.uint8))

    @property
    def face_centres(self) -> NDArray[np.float64]:
        """(F, 3) triangle centroids, mm."""
        return self.vertices[self.faces].mean(axis=1)

    @property
    def volume(self) -> float:
        """Enclosed volume in mm³ (divergence theorem; positive for outward-facing triangles)."""
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)

    @property
    def area(self) -> float:
        """Total area in mm²."""
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())

    def label_area(self, label: SurfaceLabel) -> float:
        """Area in mm² of the triangles with one label."""
        return self.replace(faces=self.faces[self.labels == label]).area

    def edge_lengths(self) -> NDArray[np.float64]:
        """Lengths of all triangle edges (each interior edge counted twice), mm."""
        v = self.vertices[self.faces]
        return np.linalg.norm(v - np.roll(v, 1, axis=1), axis=2).ravel()


def topology_problems(surface: LabelledSurface) -> list[str]:
    """What keeps a surface from bounding a solid: open or non-manifold edges, no triangles.

    Returns an empty list for a closed, edge-manifold triangle surface.
    """
    if len(surface.faces) == 0:
        return ["it has no triangles"]
    f = surface.faces
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    problems = []
    if (counts == 1).any():
        problems.append(f"{int((counts == 1).sum())} open (boundary) edges")
    if (counts > 2).any():
        problems.append(f"{int((counts > 2).sum())} non-manifold edges")
    return problems


def self_intersections(surface: LabelledSurface) -> int:
    """Number of triangles that intersect another triangle (MeshFix's exact test)."""
    import pymeshfix

    tin = pymeshfix.PyTMesh()
    tin.set_quiet(True)
    tin.load_array(surface.vertices, surface.faces.astype(np.int32))
    return len(tin.select_intersecting_triangles())


def connected_components(surface: LabelledSurface) -> list[LabelledSurface]:
    """Split a surface into its edge-connected components, largest enclosed volume first."""
    mesh = surface.to_pyvista()
    conn = mesh.connectivity("all")
    region = np.asarray(conn.cell_data["RegionId"])
    parts = []
    for rid in np.unique(region):
        part = conn.extract_cells(region == rid).extract_surface(algorithm=None)
        parts.append(LabelledSurface.from_pyvista(part.clean()))
    return sorted(parts, key=lambda s: -abs(s.volume))


def remesh(surface: LabelledSurface, spacing: float) -> LabelledSurface:
    """Uniformly spaced vertices by Voronoi clustering (Valette 2008, via pyacvd).

    Parameters
    ----------
    surface : the surface to remesh; labels move to the new triangles by nearest centroid
    spacing : target edge length, mm

    The number of clusters is 2 A / (√3 h²), the vertex density of an equilateral mesh of
    edge h over the area A.
    """
    import pyacvd

    n_clusters = max(int(2.0 * surface.area / (np.sqrt(3.0) * spacing**2)), 100)
    mesh = surface.to_pyvista()
    with warnings.catch_warnings():  # pyacvd 0.4 calls a pyvista API deprecated in 0.49
        warnings.simplefilter("ignore", pv.core.errors.PyVistaDeprecationWarning)
        clus = pyacvd.Clustering(mesh)
        # pyacvd clusters mesh vertices: subdivide until there are several per cluster.
        while clus.mesh.n_points < 2 * n_clusters:
            clus.subdivide(2)
        clus.cluster(n_clusters)
        # Vertices at the area-weighted cluster centroids: pyacvd's projection back onto
        # the surface (moveclus) moves them by only ~h²/8R, far below dp, and costs nearly
        # all of the remesh's time (docs/decisions.md).
        new = LabelledSurface.from_pyvista(clus.create_mesh(moveclus=False).clean())
    return transfer_labels(surface, new)


def transfer_labels(source: LabelledSurface, target: LabelledSurface) -> LabelledSurface:
    """Give each target triangle the label of the nearest source triangle centroid."""
    _, idx = cKDTree(source.face_centres).query(target.face_centres)
    return target.replace(labels=source.labels[idx])


def repair(surface: LabelledSurface) -> LabelledSurface:
    """Close holes and remove degenerate and self-intersecting triangles (MeshFix).

    Labels move to the repaired triangles by nearest centroid. Only the largest
    component is kept, so call this on one component at a time.
    """
    import pymeshfix

    fixer = pymeshfix.MeshFix(surface.vertices, surface.faces.astype(np.int32))
    fixer.repair(joincomp=False, remove_smallest_components=True)
    vertices = np.asarray(fixer.points, dtype=np.float64)
    faces = np.asarray(fixer.faces, dtype=np.int64).reshape(-1, 3)
    repaired = LabelledSurface(vertices, faces, np.zeros(len(faces), np.uint8))
    return transfer_labels(surface, repaired) if len(faces) else repaired


@contextmanager
def _quiet_vtk() -> Iterator[None]:
    """Silence VTK's own stderr logger and pyvista's log records while reading a file."""
    logger = logging.getLogger()
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        with pv.vtk_verbosity("off"):
            yield
    finally:
        logger.setLevel(level)


def read_surface(path: str | Path) -> LabelledSurface:
    """Read a closed triangle surface (STL, OBJ, PLY, VTK, VTP), with labels if it has them.

    Raises
    ------
    Mech2epError
        If the file is missing, of an unknown kind, unreadable or holds no triangles.
    """
    path = Path(path)
    if not path.is_file():
        raise Mech2epError(f"surface file not found: {path}")
    if path.suffix.lower() not in SURFACE_SUFFIXES:
        kinds = ", ".join(SURFACE_SUFFIXES)
        raise Mech2epError(f"{path}: unknown surface format {path.suffix!r} (use one of {kinds})")
    try:
        with _quiet_vtk(), warnings.catch_warnings():
            warnings.simplefilter("error")  # pyvista reports VTK reader errors as warnings
            mesh = pv.read(path)
    except Exception as exc:  # VTK's readers raise many kinds; all mean "not readable"
        reason = (str(exc).splitlines() or [""])[0].strip()
        raise Mech2epError(f"{path}: cannot read the surface ({reason})") from None
    if not isinstance(mesh, pv.PolyData):
        try:
            mesh = mesh.extract_surface(algorithm=None)
        except Exception:
            raise Mech2epError(f"{path}: holds no surface") from None
    if mesh.n_points == 0 or mesh.n_cells == 0:
        raise Mech2epError(f"{path}: the surface is empty (no triangles)")
    mesh = mesh.triangulate().clean()
    if mesh.n_cells == 0 or not mesh.is_all_triangles:
        raise Mech2epError(f"{path}: the surface has no triangles")
    points = np.asarray(mesh.points)
    if not np.isfinite(points).all():
        raise Mech2epError(f"{path}: the surface has non-finite vertex coordinates")
    return LabelledSurface.from_pyvista(mesh)

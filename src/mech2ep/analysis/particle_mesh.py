"""A tetrahedral mesh whose vertices are a simulation's particles, built once per heart.

The particles of a store fill the myocardium on a lattice of spacing dp. Their alpha shape —
the Delaunay tetrahedra whose circumsphere radius is below ``ALPHA_FACTOR × dp`` — is a solid
mesh of the wall: inside the wall a lattice cube's tetrahedra have circumradius √3/2 dp and are
all kept, while the cavities, several spacings across, stay open. Where the kept tetrahedra
meet along an edge or a corner only (a pinch, common where the wall is one or two particles
thick), Delaunay tetrahedra up to ``_FILL_FACTOR`` times the alpha radius are added around it,
and small gaps enclosed inside the wall are filled; its boundary triangles are the heart's
surface, oriented outwards.

Because the vertices ARE the particle indices, the deformed heart of any frame is the same
connectivity with that frame's positions substituted: :meth:`ParticleMesh.grid` and
:meth:`ParticleMesh.surface` give a pyvista mesh for given positions and point values without
meshing again.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mech2ep.analysis.frames import particle_spacing
from mech2ep.errors import Mech2epError

__all__ = [
    "ALPHA_FACTOR",
    "ParticleMesh",
    "SurfaceTopology",
    "build_particle_mesh",
    "surface_topology",
]

#: Alpha radius of the tetrahedra kept, in particle spacings. Measured on templates 1 and 9
#: (seed 0; docs/evaluation.md): at 1.8 dp the boundary is one closed manifold sphere (Euler
#: characteristic 2, as the myocardium's own surface, cavities open at the base) for both at
#: dp 3, template 9 at dp 4 and template 1 at dp 2; at 1.6 dp thin stretches of the wall open
#: holes; at 2.0 dp the narrow end of template 9's RV cavity is sealed into a closed bubble.
#: Template 1 at dp 4 (an RV free wall one particle thick in places) keeps a few holes at any
#: factor.
ALPHA_FACTOR: Final = 1.8
#: VTK's cell type of a tetrahedron.
_VTK_TETRA: Final = 10
#: The four faces of a tetrahedron (vertex slots) and the slot opposite each.
_FACES: Final = ((1, 2, 3), (0, 3, 2), (0, 1, 3), (0, 2, 1))
_OPPOSITE: Final = (0, 1, 2, 3)
#: Bits per vertex index in the int64 keys of edges and triangles (up to 2²¹ particles).
_KEY_BITS: Final = 21
_KEY_MASK: Final = (1 << _KEY_BITS) - 1
#: Rounds of adding (then removing) the tetrahedra that make the boundary non-manifold.
_REPAIR_ROUNDS: Final = 20
#: Where the kept tetrahedra pinch (meet along an edge or a corner only), Delaunay
#: tetrahedra up to this factor times the alpha radius are added.
_FILL_FACTOR: Final = 1.6
#: Enclosed gaps inside the wall below this volume, in dp³, are filled.
_VOID_VOLUME: Final = 50.0


@dataclass(frozen=True)
class SurfaceTopology:
    """Counts that say whether a triangle surface is closed and manifold.

    Attributes
    ----------
    n_vertices, n_edges, n_faces : of the surface (vertices used by a triangle)
    boundary_edges : edges in one triangle only (0: closed)
    nonmanifold_edges : edges in more than two triangles
    nonmanifold_vertices : vertices whose triangles do not form one fan around them
    components : edge-connected pieces
    euler : V − E + F (2 per sphere-like closed piece)
    """

    n_vertices: int
    n_edges: int
    n_faces: int
    boundary_edges: int
    nonmanifold_edges: int
    nonmanifold_vertices: int
    components: int

    @property
    def euler(self) -> int:
        """Euler characteristic V − E + F."""
        return self.n_vertices - self.n_edges + self.n_faces

    @property
    def closed_manifold(self) -> bool:
        """No boundary edges and no non-manifold edge or vertex."""
        return (
            self.boundary_edges == 0
            and self.nonmanifold_edges == 0
            and self.nonmanifold_vertices == 0
        )


@dataclass(frozen=True)
class ParticleMesh:
    """Tetrahedra and boundary triangles on the particles of one heart.

    Attributes
    ----------
    n_points : number of particles N; every index below is a particle index in 0..N−1
    tets : (M, 4) int64 particle indices of the tetrahedra
    faces : (F, 3) int64 particle indices of the boundary triangles, oriented outwards in
        the configuration the mesh was built from
    dp : particle spacing the alpha radius was scaled by, mm
    """

    n_points: int
    tets: NDArray[np.int64]
    faces: NDArray[np.int64]
    dp: float

    @property
    def surface_ids(self) -> NDArray[np.int64]:
        """(S,) sorted particle indices on the boundary."""
        return np.unique(self.faces)

    def check_positions(self, positions: ArrayLike) -> NDArray[np.float32]:
        """(N, 3) float32 positions, or a one-line :class:`Mech2epError`."""
        x = np.asarray(positions, dtype=np.float32)
        if x.shape != (self.n_points, 3):
            raise Mech2epError(
                f"positions of shape {x.shape}: the mesh has {self.n_points} particles, "
                f"give ({self.n_points}, 3) mm"
            )
        if not np.isfinite(x).all():
            raise Mech2epError("positions hold NaN or infinite values")
        return x

    def _values(self, scalars: dict[str, ArrayLike] | None) -> dict[str, NDArray[np.float32]]:
        out = {}
        for name, values in (scalars or {}).items():
            v = np.asarray(values, dtype=np.float32)
            if v.shape != (self.n_points,):
                raise Mech2epError(
                    f"{name} of shape {v.shape}: give one value per particle ({self.n_points},)"
                )
            out[name] = v
        return out

    def grid(self, positions: ArrayLike, scalars: dict[str, ArrayLike] | None = None) -> Any:
        """The solid mesh at ``positions`` ((N, 3), mm) as a pyvista ``UnstructuredGrid``.

        ``scalars``: point arrays of one value per particle (e.g. ``{"voltage": v}``); the
        particle index is added as the point array ``particle_id``.
        """
        import pyvista as pv

        x = self.check_positions(positions)
        values = self._values(scalars)
        cells = np.column_stack([np.full(len(self.tets), 4, np.int64), self.tets]).ravel()
        types = np.full(len(self.tets), _VTK_TETRA, dtype=np.uint8)
        grid = pv.UnstructuredGrid(cells, types, x)
        grid.point_data["particle_id"] = np.arange(self.n_points, dtype=np.int64)
        for name, v in values.items():
            grid.point_data[name] = v
        return grid

    def surface(self, positions: ArrayLike, scalars: dict[str, ArrayLike] | None = None) -> Any:
        """The boundary surface at ``positions`` ((N, 3), mm) as a pyvista ``PolyData``.

        Its points are the boundary particles only; ``point_data["particle_id"]`` names the
        particle of each, and ``scalars`` (one value per particle) are carried over.
        """
        import pyvista as pv

        x = self.check_positions(positions)
        values = self._values(scalars)
        ids = self.surface_ids
        local = np.searchsorted(ids, self.faces)
        faces = np.column_stack([np.full(len(local), 3, np.int64), local]).ravel()
        mesh = pv.PolyData(x[ids], faces=faces)
        mesh.point_data["particle_id"] = ids
        for name, v in values.items():
            mesh.point_data[name] = v[ids]
        return mesh


def build_particle_mesh(
    positions: ArrayLike, dp: float | None = None, *, alpha_factor: float = ALPHA_FACTOR
) -> ParticleMesh:
    """Mesh the particles once: alpha-shape tetrahedra and their boundary triangles.

    Parameters
    ----------
    positions : (N, 3) reference particle positions, mm
    dp : particle spacing, mm; default the median nearest-neighbour distance
    alpha_factor : alpha radius in particle spacings (see :data:`ALPHA_FACTOR`)

    Returns
    -------
    ParticleMesh
        Tetrahedra over the particle indices. Pinches of the boundary are filled with the
        Delaunay tetrahedra around them, small enclosed gaps too, and what still pinches
        after that is removed (a few rounds at most), so the boundary of a heart comes out
        closed and, as measured on the templates at dp 2–3 mm, a manifold sphere.

    Raises
    ------
    Mech2epError
        If the positions are not (N, 3) finite values of at least 4 particles, the spacing is
        not positive, or no tetrahedron fits.
    """
    import pyvista as pv

    x = np.asarray(positions, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or not 4 <= len(x) <= _KEY_MASK:
        raise Mech2epError(
            f"positions of shape {x.shape}: give (N, 3) mm with 4 ≤ N ≤ {_KEY_MASK:,}"
        )
    if not np.isfinite(x).all():
        raise Mech2epError("positions hold NaN or infinite values")
    if dp is None:
        dp = particle_spacing(x)
    if not (np.isfinite(dp) and dp > 0):
        raise Mech2epError(f"dp = {dp}: the particle spacing must be a positive number of mm")
    if not (np.isfinite(alpha_factor) and alpha_factor > 0):
        raise Mech2epError(f"alpha_factor = {alpha_factor}: must be positive")

    # The Delaunay tetrahedra of the particles (VTK's tolerances are relative to the bounding
    # box, so on centred coordinates); delaunay_3d keeps the points in order, so its point ids
    # are the particle ids.
    local = x - x.mean(axis=0)
    with _quiet_vtk():
        full = pv.PolyData(local).delaunay_3d(alpha=0.0)
    tets = np.asarray(full.cells_dict.get(_VTK_TETRA, np.zeros((0, 4))), dtype=np.int64)
    alpha = float(alpha_factor) * float(dp)
    radius = circumradius(local, tets)
    keep = radius < alpha
    if not keep.any():
        raise Mech2epError(
            f"no tetrahedron fits {len(x)} particles at alpha {alpha_factor:g} × dp {dp:g} mm"
        )
    keep = _fill_pinches(tets, keep, radius, _FILL_FACTOR * alpha, len(x))
    keep = _fill_voids(tets, keep, local, _VOID_VOLUME * float(dp) ** 3)
    kept = _repair(tets[keep], len(x))
    return ParticleMesh(n_points=len(x), tets=kept, faces=_boundary(kept, x), dp=float(dp))


def circumradius(points: ArrayLike, tets: ArrayLike) -> NDArray[np.float64]:
    """(M,) circumsphere radius of each tetrahedron, mm (flat ones: of their circumcircle).

    Parameters
    ----------
    points : (N, 3) vertex positions, mm
    tets : (M, 4) vertex indices
    """
    x = np.asarray(points, dtype=np.float64)
    t = np.asarray(tets, dtype=np.int64)
    a = x[t[:, 0]]
    edges = np.stack([x[t[:, k]] - a for k in (1, 2, 3)], axis=1)  # (M, 3, 3)
    rhs = 0.5 * np.einsum("mij,mij->mi", edges, edges)
    # Least squares: the centre c (relative to a) with e_k · c = |e_k|²/2; for a flat
    # tetrahedron the minimum-norm solution is the centre of its circumcircle.
    centre = np.einsum("mij,mj->mi", np.linalg.pinv(edges), rhs)
    return np.asarray(np.linalg.norm(centre, axis=1))


@contextmanager
def _quiet_vtk() -> Iterator[None]:
    """Silence VTK's warnings (e.g. degenerate triangles on the lattice) for a moment."""
    from vtkmodules.vtkCommonCore import vtkObject

    shown = vtkObject.GetGlobalWarningDisplay()
    vtkObject.GlobalWarningDisplayOff()
    try:
        yield
    finally:
        vtkObject.SetGlobalWarningDisplay(shown)


def _fill_pinches(
    tets: NDArray[np.int64],
    keep: NDArray[np.bool_],
    radius: NDArray[np.float64],
    limit: float,
    n_points: int,
) -> NDArray[np.bool_]:
    """Add Delaunay tets below ``limit`` (mm) around boundary edges and vertices where the
    kept tets meet along an edge or a corner only (a pinch), a few rounds at most."""
    keep = keep.copy()
    for _ in range(_REPAIR_ROUNDS):
        bad = _bad_vertices(tets[keep], n_points)
        if not bad.any():
            break
        candidates = ~keep & bad[tets].any(axis=1) & (radius < limit)
        if not candidates.any():
            break
        keep |= candidates
    return keep


def _fill_voids(
    tets: NDArray[np.int64], keep: NDArray[np.bool_], x: NDArray[np.float64], largest: float
) -> NDArray[np.bool_]:
    """Add the left-out Delaunay tets of enclosed bubbles smaller than ``largest`` (mm³).

    A bubble is a face-connected group of left-out tets that never reaches the convex hull:
    a gap inside the wall, where the lattice's spacing grows near the surface. The cavities
    reach the hull through the base, and a closed cavity is far larger than ``largest``.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    faces, owner = _face_keys(tets)
    keys = _key(faces)
    order = np.argsort(keys, kind="stable")
    keys, owner = keys[order], owner[order]
    shared = np.flatnonzero(keys[1:] == keys[:-1])
    on_hull = np.ones(len(keys), dtype=bool)
    on_hull[shared] = on_hull[shared + 1] = False
    out = ~keep
    a, b = owner[shared], owner[shared + 1]
    link = out[a] & out[b]
    n = len(tets)
    graph = sp.coo_matrix((np.ones(int(link.sum())), (a[link], b[link])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    reaches = np.zeros(n, dtype=bool)
    reaches[owner[on_hull]] = True
    label_reaches = np.zeros(label.max() + 1, dtype=bool)
    np.logical_or.at(label_reaches, label[out], reaches[out])
    volume = np.abs(_volumes(x, tets))
    label_volume = np.bincount(label[out], weights=volume[out], minlength=label.max() + 1)
    bubble = out & ~label_reaches[label] & (label_volume[label] < largest)
    return keep | bubble


def _volumes(x: NDArray[np.float64], tets: NDArray[np.int64]) -> NDArray[np.float64]:
    """Signed volume of each tetrahedron, mm³."""
    a = x[tets[:, 0]]
    return (
        np.einsum("ij,ij->i", np.cross(x[tets[:, 1]] - a, x[tets[:, 2]] - a), x[tets[:, 3]] - a)
        / 6.0
    )


def _bad_vertices(tets: NDArray[np.int64], n_points: int) -> NDArray[np.bool_]:
    """(N,) mask of the vertices of non-manifold boundary edges and of pinched vertices."""
    faces, once = _boundary_mask(tets)
    boundary = faces[once]
    edges, counts = _edges(boundary)
    bad = np.zeros(n_points, dtype=bool)
    bad[edges[counts > 2].ravel()] = True
    bad[_nonmanifold_vertices(boundary, n_points)] = True
    return bad


def _key(simplices: NDArray[np.int64]) -> NDArray[np.int64]:
    """One int64 per edge or triangle, the same for any order of its vertices."""
    key = np.zeros(len(simplices), dtype=np.int64)
    for column in np.sort(simplices, axis=1).T:
        key = (key << _KEY_BITS) | column
    return key


def _face_keys(tets: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """All 4M faces (vertex triples in tet order) and the tet each belongs to."""
    faces = np.concatenate([tets[:, list(f)] for f in _FACES])
    owner = np.tile(np.arange(len(tets), dtype=np.int64), len(_FACES))
    return faces, owner


def _boundary_mask(tets: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """All faces of the tets and whether each is a boundary face (in one tet only)."""
    faces, _ = _face_keys(tets)
    _, inverse, counts = np.unique(_key(faces), return_inverse=True, return_counts=True)
    return faces, counts[inverse] == 1


def _boundary(tets: NDArray[np.int64], x: NDArray[np.float64]) -> NDArray[np.int64]:
    """(F, 3) boundary triangles, each oriented away from its tet's fourth vertex."""
    faces, once = _boundary_mask(tets)
    _, owner = _face_keys(tets)
    opposite = np.concatenate([tets[:, k] for k in _OPPOSITE])
    faces, owner, opposite = faces[once], owner[once], opposite[once]
    a, b, c = x[faces[:, 0]], x[faces[:, 1]], x[faces[:, 2]]
    normal = np.cross(b - a, c - a)
    inward = np.einsum("ij,ij->i", normal, x[opposite] - a) > 0
    faces = faces.copy()
    faces[inward] = faces[inward][:, [0, 2, 1]]
    return faces


def _edges(faces: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Unique sorted edges of triangles and how many triangles hold each."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    keys, counts = np.unique(_key(edges), return_counts=True)
    return np.column_stack([keys >> _KEY_BITS, keys & _KEY_MASK]), counts


def _nonmanifold_vertices(faces: NDArray[np.int64], n_points: int) -> NDArray[np.int64]:
    """Vertices whose triangles split into more than one edge-connected fan around them."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    if len(faces) == 0:
        return np.zeros(0, dtype=np.int64)
    # Corner (face, vertex) pairs; two corners of one vertex are linked when their faces share
    # an edge through that vertex. A manifold vertex has one linked group of corners.
    n_faces = len(faces)
    corner_vertex = faces.ravel()
    corner = np.arange(3 * n_faces).reshape(n_faces, 3)
    links = []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        # edge (faces[:, i], faces[:, j]) belongs to corners i and j of its face
        key = np.sort(faces[:, [i, j]], axis=1)
        links.append((key, corner[:, i], corner[:, j]))
    keys = np.concatenate([k for k, _, _ in links])
    first = np.concatenate([a for _, a, _ in links])
    second = np.concatenate([b for _, _, b in links])
    order = np.lexsort((keys[:, 1], keys[:, 0]))
    keys, first, second = keys[order], first[order], second[order]
    same = np.all(keys[1:] == keys[:-1], axis=1)
    # Faces sharing an edge (neighbours in the sorted list): join their corners at each end.
    k = np.flatnonzero(same)
    aligned = corner_vertex[first[k]] == corner_vertex[first[k + 1]]
    rows = np.concatenate([first[k], second[k]])
    cols = np.concatenate(
        [
            np.where(aligned, first[k + 1], second[k + 1]),
            np.where(aligned, second[k + 1], first[k + 1]),
        ]
    )
    n = 3 * n_faces
    graph = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    fans = np.unique(np.column_stack([corner_vertex, label]), axis=0)[:, 0]
    counts = np.bincount(fans, minlength=n_points)
    return np.flatnonzero(counts > 1)


def _repair(tets: NDArray[np.int64], n_points: int) -> NDArray[np.int64]:
    """Remove the tets at non-manifold edges and vertices that hang on by few faces.

    Each round drops, among the tets touching a non-manifold edge or vertex of the boundary,
    those with at least two boundary faces (ears and slivers that meet the rest along an edge
    or a corner); it stops when the boundary is manifold or after a few rounds.
    """
    for _ in range(_REPAIR_ROUNDS):
        faces, once = _boundary_mask(tets)
        boundary = faces[once]
        edges, counts = _edges(boundary)
        bad_edges = edges[counts > 2]
        bad_vertices = _nonmanifold_vertices(boundary, n_points)
        if len(bad_edges) == 0 and len(bad_vertices) == 0:
            break
        bad = np.zeros(n_points, dtype=bool)
        bad[bad_edges.ravel()] = True
        bad[bad_vertices] = True
        touching = bad[tets].sum(axis=1) >= 2
        if len(bad_edges) == 0:
            touching = bad[tets].any(axis=1)
        n_boundary = once.reshape(len(_FACES), len(tets)).sum(axis=0)
        drop = touching & (n_boundary >= 2)
        if not drop.any():
            break
        tets = tets[~drop]
    return tets


def surface_topology(faces: ArrayLike, n_points: int | None = None) -> SurfaceTopology:
    """Closedness and manifoldness counts of a triangle surface ((F, 3) vertex indices)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    tri = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n = int(tri.max(initial=-1)) + 1 if n_points is None else int(n_points)
    edges, counts = _edges(tri)
    used = np.unique(tri)
    graph = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    return SurfaceTopology(
        n_vertices=len(used),
        n_edges=len(edges),
        n_faces=len(tri),
        boundary_edges=int((counts == 1).sum()),
        nonmanifold_edges=int((counts > 2).sum()),
        nonmanifold_vertices=len(_nonmanifold_vertices(tri, n)),
        components=len(np.unique(label[used])),
    )

"""Tetrahedral bi-ventricular meshes for the FEM model: generated, read or meshed from a surface.

The generated heart is built with gmsh's OpenCASCADE kernel, not from distance fields: the LV
and RV are axis-aligned ellipsoids (unit spheres dilated), the myocardium is

    (LV epi ∪ RV epi) − LV endo − (RV endo − LV epi),   cut by a box above z = z_base,

so the septum is LV wall and the RV cavity wraps around it. It is meshed by gmsh (Delaunay, one
thread, a fixed random seed: the same arguments give the same arrays). Frame as the SPH hearts:
long axis z, apex at negative z, base plane z = z_base at the top, LV axis at x = y = 0, RV
toward +x. Units: mm.

Boundary triangles carry :class:`~mech2ep.geometry.labels.SurfaceLabel` codes: from their
geometric origin for a generated heart (each gmsh surface classified by its triangles against the
five primitives), from a cell array for a read mesh, else by :func:`infer_labels`.
"""

from __future__ import annotations

import hashlib
import io
import math
import warnings
from collections.abc import Iterator
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError
from mech2ep.fem import p1
from mech2ep.geometry.labels import SurfaceLabel

__all__ = [
    "NOMINAL",
    "RESOLUTIONS",
    "HeartShape",
    "TetMesh",
    "biventricular_mesh",
    "boundary_faces",
    "element_size",
    "heart_shape",
    "infer_labels",
    "mesh_surface",
    "read_mesh",
    "regions",
    "resolution",
    "stimulus_site",
    "tet_mesh",
]

#: Element size by resolution name, mm (the paper's FEM ran at "low" and "very low").
RESOLUTIONS: dict[str, float] = {"low": 3.0, "very-low": 6.0}
#: Fewest nodes a usable mesh has.
MIN_NODES = 20
#: Most tetrahedra a generated mesh may have (an element size below ~0.6 mm is refused).
MAX_TETS = 5_000_000
#: Relative spread of the random shape factors (seeded shapes), ±.
SHAPE_SPREAD = 0.10
_REGION = {"LV": 0, "RV": 1, "SEPTUM": 2, "BASE": 3, "UNKNOWN": 255}
# Local faces of a positively oriented tetrahedron, each ordered with its normal outward.
_LOCAL_FACES = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]], dtype=np.int64)


# ----------------------------------------------------------------------------- the mesh type


@dataclass(frozen=True, eq=False)
class TetMesh:
    """A linear tetrahedral mesh with labelled boundary triangles (mm).

    Attributes
    ----------
    nodes : (N, 3) node coordinates, mm
    tets : (M, 4) node indices, positively oriented
    faces : (F, 3) boundary triangles, ordered with the outward normal (right-hand rule)
    face_labels : (F,) SurfaceLabel codes (0 unknown)
    source : JSON-ready provenance (kind "generated" | "mesh" | "surface", element size,
        seed, shape or file name and sha256, counts)
    """

    nodes: NDArray[np.float64]
    tets: NDArray[np.int64]
    faces: NDArray[np.int64]
    face_labels: NDArray[np.uint8]
    source: dict[str, Any] = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return len(self.nodes)

    @property
    def n_tets(self) -> int:
        """Number of tetrahedra."""
        return len(self.tets)

    def node_labels(self) -> NDArray[np.uint8]:
        """(N,) bit set of the labels of the boundary faces each node touches.

        Bit ``1 << (label - 1)``: EPI 1, LV_ENDO 2, RV_ENDO 4, BASE 8, ENDO 16 (the values of
        ``mech2ep.geometry.labels.SurfaceFlag``); 0 for interior nodes and unknown faces.
        """
        bits = np.zeros(self.n_nodes, dtype=np.uint8)
        known = self.face_labels > 0
        flag = (1 << (self.face_labels[known].astype(np.int64) - 1)).astype(np.uint8)
        np.bitwise_or.at(bits, self.faces[known].ravel(), np.repeat(flag, 3))
        return bits

    def label_nodes(self, *labels: SurfaceLabel) -> NDArray[np.bool_]:
        """(N,) whether each node is a vertex of a face with one of ``labels``."""
        hit = np.zeros(self.n_nodes, dtype=bool)
        faces = self.faces[np.isin(self.face_labels, [int(label) for label in labels])]
        hit[faces.ravel()] = True
        return hit

    def base_nodes(self) -> NDArray[np.bool_]:
        """(N,) nodes on BASE faces."""
        return self.label_nodes(SurfaceLabel.BASE)

    def volume(self) -> float:
        """Total volume, mm³."""
        return float(p1.volumes(self.nodes, self.tets).sum())


def boundary_faces(tets: NDArray[np.int64]) -> NDArray[np.int64]:
    """(F, 3) faces that belong to one tetrahedron only, ordered with the outward normal
    (the tetrahedra must be positively oriented), sorted for determinism."""
    faces = tets[:, _LOCAL_FACES].reshape(-1, 3)
    key = np.sort(faces, axis=1)
    _, first, count = np.unique(key, axis=0, return_index=True, return_counts=True)
    return faces[np.sort(first[count == 1])]


def tet_mesh(
    nodes: NDArray[np.float64],
    tets: NDArray[np.int64],
    source: dict[str, Any] | None = None,
    what: str = "mesh",
) -> TetMesh:
    """A :class:`TetMesh` of the nodes the tetrahedra use (renumbered), oriented, with its
    boundary and no labels; fewer than :data:`MIN_NODES` nodes is a one-line error."""
    tets = np.asarray(tets, dtype=np.int64)
    used, tets = np.unique(tets, return_inverse=True)
    tets = tets.reshape(-1, 4)
    nodes = np.asarray(nodes, dtype=np.float64)[used]
    if len(nodes) < MIN_NODES:
        raise Mech2epError(f"{what}: too few nodes ({len(nodes)}, need at least {MIN_NODES})")
    try:
        tets = p1.oriented(nodes, tets)
    except Mech2epError as exc:
        raise Mech2epError(f"{what}: {exc}") from exc
    faces = boundary_faces(tets)
    info = dict(source or {})
    info.update(n_nodes=len(nodes), n_tets=len(tets), n_faces=len(faces))
    return TetMesh(nodes, tets, faces, np.zeros(len(faces), dtype=np.uint8), info)


def _match_faces(a: NDArray[np.int64], b: NDArray[np.int64]) -> NDArray[np.int64]:
    """For each triangle of a, the index of the same triangle (any order) in b, or -1."""
    both = np.sort(np.concatenate([a, b]), axis=1)
    _, inverse = np.unique(both, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    where = np.full(inverse.max() + 1 if len(inverse) else 0, -1, dtype=np.int64)
    where[inverse[len(a) :]] = np.arange(len(b))
    return where[inverse[: len(a)]]


# ----------------------------------------------------------------------------- parameters


def resolution(name_or_mm: str | float) -> float:
    """Element size, mm, from "low" (3), "very-low" (6) or a number > 0."""
    if isinstance(name_or_mm, str):
        key = name_or_mm.strip().lower().replace("_", "-").replace(" ", "-")
        if key in RESOLUTIONS:
            return RESOLUTIONS[key]
        try:
            value = float(key.removesuffix("mm"))
        except ValueError:
            value = math.nan
    elif isinstance(name_or_mm, int | float) and not isinstance(name_or_mm, bool):
        value = float(name_or_mm)
    else:
        value = math.nan
    if not math.isfinite(value) or value <= 0:
        names = ", ".join(RESOLUTIONS)
        raise Mech2epError(
            f"--resolution: {name_or_mm!r} is not one of {names} or an element size in mm > 0"
        )
    return value


@dataclass(frozen=True)
class HeartShape:
    """Shape of the generated heart, mm (the parameters of the SPH template 1 by default).

    lv_radius, lv_depth: LV endocardial radius at the equator (z = 0) and depth to its apex;
    lv_wall, apex_wall: LV wall at the equator and at the apex; rv_radius_x, rv_radius_y,
    rv_depth: RV endocardial semi-axes; rv_offset: x of the RV centre; rv_wall: RV wall;
    base_height: z of the base plane.
    """

    lv_radius: float = 25.0
    lv_depth: float = 62.0
    lv_wall: float = 10.0
    apex_wall: float = 7.0
    rv_radius_x: float = 34.0
    rv_radius_y: float = 37.0
    rv_depth: float = 56.0
    rv_offset: float = 21.0
    rv_wall: float = 4.0
    base_height: float = 12.0

    def ellipsoids(self) -> dict[str, tuple[tuple[float, float, float], tuple[float, ...]]]:
        """{name: (centre, semi-axes)} of the four ellipsoids, mm."""
        lv = (0.0, 0.0, 0.0)
        rv = (self.rv_offset, 0.0, 0.0)
        rv_axes = (self.rv_radius_x, self.rv_radius_y, self.rv_depth)
        return {
            "lv_epi": (
                lv,
                (self.lv_radius + self.lv_wall,) * 2 + (self.lv_depth + self.apex_wall,),
            ),
            "lv_endo": (lv, (self.lv_radius, self.lv_radius, self.lv_depth)),
            "rv_epi": (rv, tuple(a + self.rv_wall for a in rv_axes)),
            "rv_endo": (rv, rv_axes),
        }

    def size(self) -> tuple[float, float]:
        """(volume, extent): the shells' volumes summed (an upper bound of the myocardium's),
        mm³, and the largest side of the bounding box, mm."""
        shells = self.ellipsoids()
        volume = sum(
            sign * 4.0 / 3.0 * math.pi * math.prod(shells[name][1])
            for name, sign in (("lv_epi", 1), ("lv_endo", -1), ("rv_epi", 1), ("rv_endo", -1))
        )
        (_, lv_axes), (rv, rv_axes) = shells["lv_epi"], shells["rv_epi"]
        width = max(lv_axes[0], rv[0] + rv_axes[0]) + lv_axes[0]
        height = self.base_height + lv_axes[2]
        return volume, max(width, 2 * max(lv_axes[1], rv_axes[1]), height)


NOMINAL = HeartShape()


def heart_shape(seed: int | None = None) -> HeartShape:
    """The nominal shape (seed None), or every parameter scaled by its own factor drawn
    uniformly in 1 ± :data:`SHAPE_SPREAD` by ``numpy.random.default_rng(seed)``."""
    if seed is None:
        return NOMINAL
    values = asdict(NOMINAL)
    factors = np.random.default_rng(seed).uniform(1 - SHAPE_SPREAD, 1 + SHAPE_SPREAD, len(values))
    return HeartShape(
        **{k: float(v * f) for (k, v), f in zip(values.items(), factors, strict=True)}
    )


def _ellipsoid_level(
    x: NDArray[np.float64], centre: tuple[float, float, float], axes: tuple[float, ...]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(q − 1, first-order distance) of points to an ellipsoid, q = |(x − c)/a|² (mm)."""
    d = (x - np.asarray(centre)) / np.asarray(axes)
    q = np.einsum("ij,ij->i", d, d)
    grad = 2.0 * np.linalg.norm(d / np.asarray(axes), axis=1)
    return q - 1.0, np.abs(q - 1.0) / np.maximum(grad, 1e-12)


# ----------------------------------------------------------------------------- gmsh


@contextmanager
def _gmsh(what: str) -> Iterator[Any]:
    """A fresh, silent, single-threaded gmsh session; its exceptions become one-line errors."""
    import gmsh

    if gmsh.isInitialized():
        raise Mech2epError(f"{what}: gmsh is already in use in this process")
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.Verbosity", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.option.setNumber("Mesh.MaxNumThreads1D", 1)
        gmsh.option.setNumber("Mesh.MaxNumThreads2D", 1)
        gmsh.option.setNumber("Mesh.MaxNumThreads3D", 1)
        gmsh.option.setNumber("Mesh.RandomSeed", 1)
        gmsh.option.setNumber("Mesh.Algorithm", 6)  # Frontal-Delaunay surfaces
        gmsh.option.setNumber("Mesh.Algorithm3D", 1)  # Delaunay
        gmsh.option.setNumber("Mesh.Optimize", 1)
        yield gmsh
    except Mech2epError:
        raise
    except Exception as exc:  # gmsh raises a bare Exception with its last error
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise Mech2epError(f"{what}: a mesh gmsh cannot make ({reason})") from exc
    finally:
        gmsh.finalize()


def _set_size(gmsh: Any, element_size: float) -> None:
    """Target element size, mm (from 1/3 of it near small features up to it)."""
    gmsh.option.setNumber("Mesh.MeshSizeMax", element_size)
    gmsh.option.setNumber("Mesh.MeshSizeMin", element_size / 3.0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 1)


def _gmsh_arrays(
    gmsh: Any,
) -> tuple[NDArray[np.float64], NDArray[np.int64], dict[int, NDArray[np.int64]]]:
    """(nodes, tets, {surface tag: its triangles}) of the current gmsh mesh, as indices."""
    tags, coords, _ = gmsh.model.mesh.getNodes()
    tags = np.asarray(tags, dtype=np.int64)
    index = np.full(int(tags.max()) + 1 if len(tags) else 1, -1, dtype=np.int64)
    index[tags] = np.arange(len(tags))
    nodes = np.asarray(coords, dtype=np.float64).reshape(-1, 3)
    _, tet_nodes = gmsh.model.mesh.getElementsByType(4)
    tets = index[np.asarray(tet_nodes, dtype=np.int64)].reshape(-1, 4)
    triangles = {}
    for _, tag in gmsh.model.getEntities(2):
        _, tri_nodes = gmsh.model.mesh.getElementsByType(2, tag)
        triangles[tag] = index[np.asarray(tri_nodes, dtype=np.int64)].reshape(-1, 3)
    return nodes, tets, triangles


def _heart_geometry(gmsh: Any, shape: HeartShape) -> int:
    """Build the myocardium in gmsh's OCC kernel; the tag of its volume."""
    occ = gmsh.model.occ

    def ellipsoid(name: str) -> list[tuple[int, int]]:
        centre, axes = shape.ellipsoids()[name]
        tag = occ.addSphere(*centre, 1.0)
        occ.dilate([(3, tag)], *centre, *axes)
        return [(3, tag)]

    rv_cavity, _ = occ.cut(ellipsoid("rv_endo"), ellipsoid("lv_epi"))
    body, _ = occ.fuse(ellipsoid("lv_epi"), ellipsoid("rv_epi"))
    body, _ = occ.cut(body, ellipsoid("lv_endo") + rv_cavity)
    big = 10.0 * max(max(axes) + abs(c[0]) for c, axes in shape.ellipsoids().values())
    box = occ.addBox(-big, -big, shape.base_height, 2 * big, 2 * big, big)
    body, _ = occ.cut(body, [(3, box)])
    occ.synchronize()
    volumes = [tag for dim, tag in body if dim == 3]
    if len(volumes) != 1:
        raise Mech2epError(f"heart shape: the CAD body has {len(volumes)} parts, not one")
    return volumes[0]


def _classify_surface(shape: HeartShape, centroids: NDArray[np.float64]) -> SurfaceLabel:
    """Label of one gmsh surface of the generated heart from its triangles' centroids: the
    primitive (four ellipsoids, base plane) they lie on; the LV epicardium inside the RV
    endocardial ellipsoid is RV endocardium (the septum's RV side)."""
    residual = {"base": np.abs(centroids[:, 2] - shape.base_height)}
    for name, (centre, axes) in shape.ellipsoids().items():
        residual[name] = _ellipsoid_level(centroids, centre, axes)[1]
    origin = min(residual, key=lambda k: float(np.median(residual[k])))
    if origin == "lv_epi":
        centre, axes = shape.ellipsoids()["rv_endo"]
        inside = _ellipsoid_level(centroids, centre, axes)[0] < 0
        return SurfaceLabel.RV_ENDO if inside.mean() > 0.5 else SurfaceLabel.EPI
    return {
        "base": SurfaceLabel.BASE,
        "lv_endo": SurfaceLabel.LV_ENDO,
        "rv_endo": SurfaceLabel.RV_ENDO,
        "rv_epi": SurfaceLabel.EPI,
    }[origin]


def _check_size(element_size: float, volume: float, extent: float, what: str) -> None:
    """Refuse an element size ≤ 0, not finite, over a quarter of the shape's extent (mm), or
    so small the mesh would be huge."""
    if (
        not isinstance(element_size, int | float)
        or not math.isfinite(element_size)
        or element_size <= 0
    ):
        raise Mech2epError(f"{what}: element size {element_size!r} mm must be a number > 0")
    if element_size > extent / 4:
        raise Mech2epError(
            f"{what}: element size {element_size:g} mm is too large for a shape {extent:.0f} mm "
            f"across (at most {extent / 4:.3g} mm)"
        )
    estimate = volume / (0.18 * element_size**3)  # gmsh tetrahedra average ~0.18 h³
    if estimate > MAX_TETS:
        raise Mech2epError(
            f"{what}: element size {element_size:g} mm would make ~{estimate:.2g} tetrahedra "
            f"(at most {MAX_TETS:.0e}); use a larger --resolution"
        )


def biventricular_mesh(element_size: float, seed: int | None = None) -> TetMesh:
    """The generated bi-ventricular heart (:func:`heart_shape` of ``seed``) meshed into
    tetrahedra of about ``element_size`` mm, with labelled faces."""
    shape = heart_shape(seed)
    what = f"generated heart (element size {element_size!r} mm)"
    _check_size(element_size, *shape.size(), what)
    with _gmsh(what) as gmsh:
        gmsh.model.add("heart")
        volume_tag = _heart_geometry(gmsh, shape)
        cad_volume = float(gmsh.model.occ.getMass(3, volume_tag))
        _set_size(gmsh, float(element_size))
        gmsh.model.mesh.generate(3)
        nodes, tets, triangles = _gmsh_arrays(gmsh)
        version = gmsh.__version__
    if len(tets) == 0:
        raise Mech2epError(f"{what}: gmsh made no tetrahedra")
    source = {
        "kind": "generated",
        "element_size_mm": float(element_size),
        "seed": seed,
        "shape": asdict(shape),
        "z_base_mm": shape.base_height,
        "cad_volume_mm3": cad_volume,
        "mesher": f"gmsh {version} (OCC, Delaunay 3D, 1 thread, random seed 1)",
    }
    mesh = tet_mesh(nodes, tets, source, what)
    face_labels = np.zeros(len(mesh.faces), dtype=np.uint8)
    # tet_mesh renumbers the nodes: take the triangles through the same renumbering
    renumber = _renumbering(nodes, tets)
    for tris in triangles.values():
        tris = renumber[tris]
        label = _classify_surface(shape, mesh.nodes[tris].mean(axis=1))
        hit = _match_faces(mesh.faces, tris) >= 0
        face_labels[hit] = int(label)
    result = replace(mesh, face_labels=face_labels)
    result.source["labels"] = "geometry"
    _require_labelled(result, what)
    return result


def _renumbering(nodes: NDArray[np.float64], tets: NDArray[np.int64]) -> NDArray[np.int64]:
    """Old → new node index of :func:`tet_mesh`'s renumbering (-1 for nodes it drops)."""
    used = np.unique(tets)
    renumber = np.full(len(nodes), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    return renumber


def _require_labelled(mesh: TetMesh, what: str) -> None:
    """Every boundary face of a generated mesh has a label."""
    missing = int((mesh.face_labels == 0).sum())
    if missing:
        raise Mech2epError(f"{what}: {missing} boundary faces gmsh made have no surface label")


# ----------------------------------------------------------------------------- files


def _sha256(path: Path) -> str:
    """Hex SHA-256 of a file."""
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _read_meshio(path: Path, what: str) -> Any:
    """The meshio Mesh of a file; missing or unreadable files are one-line errors."""
    if not path.is_file():
        raise Mech2epError(f"{what} {path}: file not found")
    import meshio

    said = io.StringIO()
    try:
        # meshio prints and calls sys.exit(1) when no reader manages; its STL sniffing
        # overflows on ASCII files
        with warnings.catch_warnings(), redirect_stdout(said), redirect_stderr(said):
            warnings.simplefilter("ignore", RuntimeWarning)
            return meshio.read(path)
    except (Exception, SystemExit) as exc:  # ReadError, KeyError, ValueError, SystemExit ...
        reason = " ".join(
            (str(exc) if not isinstance(exc, SystemExit) else said.getvalue()).split()
        )
        reason = reason[:200] or type(exc).__name__
        raise Mech2epError(f"{what} {path}: cannot read it ({reason})") from exc


#: Cell-data names read as triangle labels (SurfaceLabel codes, or gmsh physical groups).
LABEL_ARRAYS = ("label", "labels", "surface_label", "gmsh:physical")


def _file_labels(data: Any, what: str) -> tuple[NDArray[np.int64], NDArray[np.int64]] | None:
    """(triangles, labels) from a meshio Mesh's triangle cells and a label array, or None.

    Physical groups named like SurfaceLabel members (EPI, LV_ENDO, ...; any case) map by
    name; otherwise the values must be SurfaceLabel codes 0–5.
    """
    names = {
        v[0]: k.upper() for k, v in (data.field_data or {}).items() if len(v) > 1 and v[1] == 2
    }
    for array in LABEL_ARRAYS:
        if array not in data.cell_data:
            continue
        tris, values = [], []
        for block, column in zip(data.cells, data.cell_data[array], strict=True):
            if block.type == "triangle":
                tris.append(np.asarray(block.data, dtype=np.int64))
                values.append(np.asarray(column, dtype=np.int64).ravel())
        if not tris:
            continue
        labels = np.concatenate(values)
        if array == "gmsh:physical" and names:
            by_name = {
                t: SurfaceLabel[n].value for t, n in names.items() if n in SurfaceLabel.__members__
            }
            labels = np.array([by_name.get(int(v), 0) for v in labels], dtype=np.int64)
        bad = _not_surface_labels(labels)
        if bad:
            raise Mech2epError(
                f"{what}: cell array {array!r} has values {bad[:5]} that are not surface labels "
                "0-5 (1 EPI, 2 LV_ENDO, 3 RV_ENDO, 4 BASE, 5 ENDO)"
            )
        return np.concatenate(tris), labels
    return None


def _not_surface_labels(values: NDArray[np.int64]) -> list[int]:
    """The values, sorted, that are no SurfaceLabel code."""
    return sorted(set(np.unique(values).tolist()) - {int(v) for v in SurfaceLabel})


def read_mesh(path: Path) -> TetMesh:
    """A tetrahedral mesh from a file meshio reads (.vtu, .vtk, gmsh .msh, ...).

    Keeps the tetrahedra (corner nodes of quadratic ones) and drops other cells. Boundary
    labels come from the triangle cells' array ``label`` (also ``labels``, ``surface_label``,
    or gmsh physical groups ``gmsh:physical``: named EPI, LV_ENDO, RV_ENDO, BASE, ENDO, or
    numbered by those codes); faces without a labelled triangle get 0. Without any label
    array, or with only zeros, labels are inferred (:func:`infer_labels`, lenient).
    """
    path = Path(path)
    what = f"mesh file {path.name}"
    data = _read_meshio(path, "mesh file")
    blocks = [b.data[:, :4] for b in data.cells if b.type in ("tetra", "tetra10")]
    if not blocks:
        kinds = sorted({b.type for b in data.cells}) or ["none"]
        raise Mech2epError(
            f"{what}: no tetrahedra (cells: {', '.join(kinds)}); a closed surface is meshed "
            "with mesh_surface"
        )
    tets = np.concatenate(blocks).astype(np.int64)
    source = {"kind": "mesh", "file": path.name, "sha256": _sha256(path)}
    mesh = tet_mesh(np.asarray(data.points, dtype=np.float64)[:, :3], tets, source, what)
    found = _file_labels(data, what)
    if found is not None and found[1].any():
        tris, values = found
        renumber = _renumbering(data.points, tets)
        tris = renumber[tris]
        keep = (tris >= 0).all(axis=1)
        at = _match_faces(mesh.faces, tris[keep])
        labels = np.where(at >= 0, values[keep][at], 0).astype(np.uint8)
        mesh = replace(mesh, face_labels=labels)
        mesh.source["labels"] = "file"
        return mesh
    return infer_labels(mesh, require=False)


def _surface_triangles(
    path: Path, what: str
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64] | None]:
    """(points, triangles, their labels or None) of a surface file (.vtp through pyvista, with
    a ``label`` cell array as :mod:`mech2ep.geometry` writes it; the rest through meshio,
    unlabelled); quadrilaterals are split in two."""
    if path.suffix.lower() == ".vtp":
        if not path.is_file():
            raise Mech2epError(f"surface file {path}: file not found")
        import pyvista as pv

        try:
            poly = pv.read(path).extract_surface(algorithm=None).triangulate()
        except Exception as exc:
            raise Mech2epError(f"{what}: cannot read it ({' '.join(str(exc).split())})") from exc
        labels = poly.cell_data.get("label")
        tris = poly.faces.reshape(-1, 4)[:, 1:].astype(np.int64)
        return (
            np.asarray(poly.points, dtype=np.float64),
            tris,
            None if labels is None else np.asarray(labels, dtype=np.int64).ravel(),
        )
    data = _read_meshio(path, "surface file")
    tris = [b.data for b in data.cells if b.type == "triangle"]
    tris += [b.data[:, [0, 1, 2, 0, 2, 3]].reshape(-1, 3) for b in data.cells if b.type == "quad"]
    if not tris:
        raise Mech2epError(f"{what}: no triangles")
    points = np.asarray(data.points, dtype=np.float64)[:, :3]
    return points, np.concatenate(tris).astype(np.int64), None


def _welded(
    points: NDArray[np.float64], tris: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """Merge coincident points (within 1e-6 of the bounding box) and drop collapsed or
    duplicate triangles and unused points: (points, triangles, the input index of each kept
    triangle)."""
    size = float(np.ptp(points, axis=0).max()) or 1.0
    key = np.round(points / (1e-6 * size)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    tris = inverse.ravel()[tris]
    ok = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
    kept = np.flatnonzero(ok)
    tris = tris[ok]
    _, unique = np.unique(np.sort(tris, axis=1), axis=0, return_index=True)
    kept, tris = kept[np.sort(unique)], tris[np.sort(unique)]
    used, tris = np.unique(tris, return_inverse=True)
    return points[first][used], tris.reshape(-1, 3), kept


def _check_closed(tris: NDArray[np.int64], what: str) -> None:
    """Every edge shared by exactly two triangles, else a one-line error."""
    edges = np.sort(tris[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, count = np.unique(edges, axis=0, return_counts=True)
    open_edges, non_manifold = int((count == 1).sum()), int((count > 2).sum())
    if open_edges or non_manifold:
        raise Mech2epError(
            f"{what}: the surface is not closed ({open_edges} open and {non_manifold} "
            "non-manifold edges); give a watertight triangle surface"
        )


def _components(tris: NDArray[np.int64], n_points: int) -> NDArray[np.int64]:
    """Connected component of every point of a triangle surface."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    i, j = tris[:, [0, 1, 2]].ravel(), tris[:, [1, 2, 0]].ravel()
    graph = coo_matrix((np.ones(len(i)), (i, j)), shape=(n_points, n_points))
    return np.asarray(connected_components(graph, directed=False)[1], dtype=np.int64)


def mesh_surface(path: Path, element_size: float) -> TetMesh:
    """Tetrahedra of about ``element_size`` mm filling a closed triangle surface (.stl, .obj,
    .ply, .off, .vtk through meshio, .vtp through pyvista). Nested closed shells bound
    cavities.

    A surface whose every triangle carries a label (a ``label`` cell array of SurfaceLabel
    codes in a .vtp, as ``mech2ep geometry`` writes beside every heart) is meshed **as given**:
    its triangles become the boundary faces and their labels the face labels, so its spacing
    sets the boundary's element size (``element_size`` the interior's). Any other surface is
    re-meshed by gmsh (classified into patches at 40°, reparametrised) and its labels are
    inferred (:func:`infer_labels`, lenient)."""
    path = Path(path)
    what = f"surface file {path.name}"
    points, tris, labels = _surface_triangles(path, what)
    points, tris, kept = _welded(points, tris)
    labels = None if labels is None else labels[kept]
    _check_closed(tris, what)
    component = _components(tris, len(points))
    bbox = [np.ptp(points[component == c], axis=0).prod() for c in range(component.max() + 1)]
    volume = abs(
        float(
            np.einsum(
                "ij,ij->i", points[tris[:, 0]], np.cross(points[tris[:, 1]], points[tris[:, 2]])
            ).sum()
        )
        / 6.0
    )
    _check_size(element_size, volume, float(np.ptp(points, axis=0).max()), what)
    source = {
        "kind": "surface",
        "file": path.name,
        "sha256": _sha256(path),
        "element_size_mm": float(element_size),
    }
    if labels is not None and (labels > 0).all():
        return _mesh_as_given(points, tris, labels, component, bbox, element_size, source, what)
    with _gmsh(what) as gmsh:
        surface = gmsh.model.addDiscreteEntity(2)
        gmsh.model.mesh.addNodes(2, surface, np.arange(1, len(points) + 1), points.ravel())
        gmsh.model.mesh.addElementsByType(surface, 2, [], (tris + 1).ravel())
        gmsh.model.mesh.classifySurfaces(math.radians(40), True, True, math.pi)
        gmsh.model.mesh.createGeometry()
        loops = _surface_loops(gmsh, points, component, bbox)
        nodes, tets = _fill(gmsh, loops, element_size, what)
    return infer_labels(tet_mesh(nodes, tets, source, what), require=False)


def _fill(
    gmsh: Any, loops: list[int], element_size: float, what: str
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """(nodes, tets) of tetrahedra of about ``element_size`` mm filling the gmsh surface
    loops (the outer one first); none made is a one-line error."""
    gmsh.model.geo.addVolume(loops)
    gmsh.model.geo.synchronize()
    _set_size(gmsh, float(element_size))
    gmsh.model.mesh.generate(3)
    nodes, tets, _ = _gmsh_arrays(gmsh)
    if len(tets) == 0:
        raise Mech2epError(f"{what}: gmsh made no tetrahedra")
    return nodes, tets


def _mesh_as_given(
    points: NDArray[np.float64],
    tris: NDArray[np.int64],
    labels: NDArray[np.int64],
    component: NDArray[np.int64],
    bbox: list[Any],
    element_size: float,
    source: dict[str, Any],
    what: str,
) -> TetMesh:
    """Tetrahedra inside a labelled surface whose triangles stay the boundary (one discrete
    gmsh surface per closed shell, no reparametrisation), labelled from the triangles."""
    bad = _not_surface_labels(labels)
    if bad:
        raise Mech2epError(f"{what}: labels {bad[:5]} are not surface labels 1-5")
    shells = np.unique(component[tris[:, 0]])
    order = sorted(shells.tolist(), key=lambda c: -bbox[c])  # the outer shell first
    with _gmsh(what) as gmsh:
        loops = []
        for shell in order:
            mine = tris[component[tris[:, 0]] == shell]
            tag = gmsh.model.addDiscreteEntity(2)
            used = np.unique(mine)
            gmsh.model.mesh.addNodes(2, tag, used + 1, points[used].ravel())
            gmsh.model.mesh.addElementsByType(tag, 2, [], (mine + 1).ravel())
            loops.append(gmsh.model.geo.addSurfaceLoop([tag]))
        nodes, tets = _fill(gmsh, loops, element_size, what)
    mesh = tet_mesh(nodes, tets, {**source, "labels": "file"}, what)
    from scipy.spatial import cKDTree

    distance, node = cKDTree(mesh.nodes).query(points)  # gmsh keeps the given nodes
    at = _match_faces(mesh.faces, node[tris])
    if distance.max() > 1e-6 * float(np.ptp(points, axis=0).max()) or (at < 0).any():
        raise Mech2epError(f"{what}: gmsh changed the given boundary triangles")
    return replace(mesh, face_labels=labels[at].astype(np.uint8))


def _surface_loops(
    gmsh: Any, points: NDArray[np.float64], component: NDArray[np.int64], bbox: list[Any]
) -> list[int]:
    """One gmsh surface loop per closed shell of the input, the outer one (largest bounding
    box) first; each new surface is assigned to the shell its nodes came from."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    shells: dict[int, list[int]] = {}
    for _, tag in gmsh.model.getEntities(2):
        _, coords, _ = gmsh.model.mesh.getNodes(2, tag, includeBoundary=True)
        if len(coords) == 0:
            continue
        nearest = tree.query(np.asarray(coords).reshape(-1, 3))[1]
        shell = int(np.bincount(component[nearest]).argmax())
        shells.setdefault(shell, []).append(tag)
    order = sorted(shells, key=lambda c: -bbox[c])
    return [gmsh.model.geo.addSurfaceLoop(shells[c]) for c in order]


# ----------------------------------------------------------------------------- labels


def _face_geometry(
    mesh: TetMesh,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(centroids, unit outward normals, areas) of the boundary faces."""
    x = mesh.nodes[mesh.faces]
    cross = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    return x.mean(axis=1), cross / np.maximum(2 * area, 1e-300)[:, None], area


def _face_components(faces: NDArray[np.int64]) -> NDArray[np.int64]:
    """Connected component of every face (faces sharing an edge are connected)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, edge = np.unique(edges, axis=0, return_inverse=True)
    face = np.repeat(np.arange(len(faces)), 3)
    graph = coo_matrix((np.ones(len(face)), (face, edge.ravel())))
    _, comp = connected_components(graph @ graph.T, directed=False)
    return np.asarray(comp, dtype=np.int64)


def _base_faces(mesh: TetMesh, normal: NDArray[np.float64], area: NDArray[np.float64]) -> Any:
    """Faces of the planar top: normal within 8° of +z, all three vertices within 2 % of the
    height of the top; empty if they make up under 1 % of the boundary area."""
    z = mesh.nodes[:, 2]
    tol = 0.02 * float(np.ptp(z))
    top = (normal[:, 2] > 0.99) & (z[mesh.faces].min(axis=1) >= z.max() - tol)
    if area[top].sum() < 0.01 * area.sum():
        top[:] = False
    return top


def _cavity_solidity(
    mesh: TetMesh,
    faces: NDArray[np.bool_],
    z_lid: float,
    normal: NDArray[np.float64],
    area: NDArray[np.float64],
    centroid: NDArray[np.float64],
) -> float:
    """Volume a cavity surface encloses (closed by a lid in the plane z = z_lid where it is
    open) over the volume of its convex hull: ~1 for the LV, well below 1 for the crescent RV."""
    from scipy.spatial import ConvexHull, QhullError

    lever = centroid[faces] - np.array([0.0, 0.0, z_lid])
    volume = abs(float(np.einsum("ij,ij->i", lever, normal[faces]) @ area[faces])) / 3.0
    points = mesh.nodes[np.unique(mesh.faces[faces])]
    try:
        hull = ConvexHull(points).volume
    except (QhullError, ValueError):
        return 0.0
    return volume / hull if hull > 0 else 0.0


def infer_labels(mesh: TetMesh, *, require: bool = True) -> TetMesh:
    """The mesh with its boundary faces labelled from geometry alone (mm, long axis z).

    Rule: BASE = faces of a planar top (normal within 8° of +z, within 2 % of the height of
    the highest node, at least 1 % of the boundary area). The other faces split into
    edge-connected components: the one with the largest bounding box is EPI; of the inner
    ones (endocardia), one is LV_ENDO; of two, the one whose cavity fills more of its convex
    hull is LV_ENDO (the RV cavity is a crescent around the septum) and the other RV_ENDO;
    further inner components are ENDO. ``require``: without an endocardium raise a one-line
    error naming what is missing; else leave the labels found (``source["labels_missing"]``).
    """
    centroid, normal, area = _face_geometry(mesh)
    labels = np.zeros(len(mesh.faces), dtype=np.uint8)
    base = _base_faces(mesh, normal, area)
    labels[base] = SurfaceLabel.BASE
    rest = np.flatnonzero(~base)
    comp = _face_components(mesh.faces[rest]) if len(rest) else np.zeros(0, dtype=np.int64)
    groups = [rest[comp == c] for c in range(int(comp.max()) + 1 if len(comp) else 0)]
    groups.sort(key=lambda g: -float(np.ptp(centroid[g], axis=0).prod() + area[g].sum() * 1e-9))
    if groups:
        labels[groups[0]] = SurfaceLabel.EPI
    inner = sorted(groups[1:], key=lambda g: -float(area[g].sum()))
    z_lid = float(mesh.nodes[:, 2].max())
    if len(inner) == 1:
        labels[inner[0]] = SurfaceLabel.LV_ENDO
    elif len(inner) >= 2:
        solid = []
        for g in inner[:2]:
            mask = np.zeros(len(labels), dtype=bool)
            mask[g] = True
            solid.append(_cavity_solidity(mesh, mask, z_lid, normal, area, centroid))
        lv, rv = (0, 1) if solid[0] >= solid[1] else (1, 0)
        labels[inner[lv]] = SurfaceLabel.LV_ENDO
        labels[inner[rv]] = SurfaceLabel.RV_ENDO
        for g in inner[2:]:
            labels[g] = SurfaceLabel.ENDO
    missing = [n for n, ok in (("BASE", base.any()), ("an endocardium", bool(inner))) if not ok]
    name = mesh.source.get("file", mesh.source.get("kind", "mesh"))
    if require and not inner:
        raise Mech2epError(
            f"infer_labels ({name}): could not find {' or '.join(missing)} (one closed outer "
            "surface only); give the labels as a triangle cell array 'label' (1 EPI, 2 LV_ENDO, "
            "3 RV_ENDO, 4 BASE) in a .vtu or as gmsh physical groups in a .msh"
        )
    result = replace(mesh, face_labels=labels, source=dict(mesh.source))
    result.source["labels"] = "inferred"
    if missing:
        result.source["labels_missing"] = missing
    return result


# ----------------------------------------------------------------------------- regions


def _surface_distance(mesh: TetMesh, *labels: SurfaceLabel) -> NDArray[np.float64] | None:
    """(N,) distance of every node to the faces with these labels (to their vertices and
    centroids), mm; None if there are none."""
    faces = mesh.faces[np.isin(mesh.face_labels, [int(label) for label in labels])]
    if len(faces) == 0:
        return None
    from scipy.spatial import cKDTree

    points = np.concatenate([mesh.nodes[np.unique(faces)], mesh.nodes[faces].mean(axis=1)])
    return np.asarray(cKDTree(points).query(mesh.nodes)[0], dtype=np.float64)


def element_size(mesh: TetMesh) -> float:
    """The mesh's element size, mm: its source's ``element_size_mm``, else the mean boundary
    edge length."""
    size = mesh.source.get("element_size_mm")
    if isinstance(size, int | float) and size > 0:
        return float(size)
    x = mesh.nodes[mesh.faces]
    return float(np.linalg.norm(x - np.roll(x, 1, axis=1), axis=2).mean())


def _z_base(mesh: TetMesh) -> float | None:
    """z of the base plane (mean z of BASE vertices), mm; None without BASE faces."""
    base = mesh.base_nodes()
    return float(mesh.nodes[base, 2].mean()) if base.any() else None


def regions(mesh: TetMesh, base_depth: float | None = None) -> NDArray[np.uint8]:
    """(N,) region of every node: 0 LV free wall, 1 RV free wall, 2 septum, 3 base, 255.

    Base: nodes on BASE faces or within ``base_depth`` mm (default one element) below the base
    plane. The others lie between the two of {LV endocardium, RV endocardium, epicardium}
    nearest to them: septum where the epicardium is the farthest, RV free wall where the LV
    endocardium is, LV free wall where the RV endocardium is. Without RV_ENDO faces every
    non-base node is LV free wall (LV_ENDO or ENDO taken as the LV); without EPI or any
    endocardium, 255.
    """
    out = np.full(mesh.n_nodes, _REGION["UNKNOWN"], dtype=np.uint8)
    d_epi = _surface_distance(mesh, SurfaceLabel.EPI)
    d_lv = _surface_distance(mesh, SurfaceLabel.LV_ENDO, SurfaceLabel.ENDO)
    d_rv = _surface_distance(mesh, SurfaceLabel.RV_ENDO)
    if d_epi is not None and d_lv is None and d_rv is not None:
        d_lv, d_rv = d_rv, None  # an RV endocardium alone: one ventricle
    if d_epi is not None and d_lv is not None:
        if d_rv is None:
            out[:] = _REGION["LV"]
        else:
            farthest = np.argmax(np.stack([d_lv, d_rv, d_epi]), axis=0)
            out[:] = np.array([_REGION["RV"], _REGION["LV"], _REGION["SEPTUM"]])[farthest]
    z_base = _z_base(mesh)
    if z_base is not None:
        depth = element_size(mesh) if base_depth is None else float(base_depth)
        out[(mesh.nodes[:, 2] >= z_base - depth) | mesh.base_nodes()] = _REGION["BASE"]
    return out


def stimulus_site(mesh: TetMesh, site: str | tuple[float, float, float]) -> NDArray[np.float64]:
    """(3,) mm: a named stimulus site at a node, or the node nearest to a coordinate.

    "LV": mid-wall of the LV free wall on the side away from the RV (−x for the generated
    heart), "RV": mid-wall of the RV free wall on the far side from the LV, "septum": the
    middle of the septum between the cavities; all at mid height (halfway between the lowest
    node and the base plane, or the top without BASE faces).
    """
    if not isinstance(site, str):
        point = np.asarray(site, dtype=np.float64).ravel()
        if point.shape != (3,) or not np.isfinite(point).all():
            raise Mech2epError(f"--site: {site!r} is not a point x, y, z in mm")
        return np.asarray(mesh.nodes[np.argmin(np.linalg.norm(mesh.nodes - point, axis=1))])
    name = site.strip().upper()
    if name not in ("LV", "RV", "SEPTUM"):
        raise Mech2epError(f"--site: unknown site {site!r} (choices: LV, RV, septum, or x,y,z mm)")
    region = regions(mesh)
    want = _REGION[name]
    if not (region == want).any():
        raise Mech2epError(
            f"--site {site}: the mesh has no {name} region (that needs EPI, LV_ENDO and "
            "RV_ENDO faces)"
        )
    d = {
        "LV": _surface_distance(mesh, SurfaceLabel.LV_ENDO, SurfaceLabel.ENDO),
        "RV": _surface_distance(mesh, SurfaceLabel.RV_ENDO),
        "EPI": _surface_distance(mesh, SurfaceLabel.EPI),
    }
    x = mesh.nodes
    z_top = _z_base(mesh)
    z_mid = 0.5 * (float(x[:, 2].min()) + (float(x[:, 2].max()) if z_top is None else z_top))
    lv_centre = _centre(mesh, SurfaceLabel.LV_ENDO, z_mid)
    rv_centre = _centre(mesh, SurfaceLabel.RV_ENDO, z_mid)
    if lv_centre is None:
        lv_centre = np.array([0.0, 0.0])
    towards_rv = np.array([1.0, 0.0]) if rv_centre is None else rv_centre - lv_centre
    towards_rv /= max(float(np.linalg.norm(towards_rv)), 1e-12)
    if name == "LV":
        ray, origin, a, b = -towards_rv, lv_centre, d["LV"], d["EPI"]
    elif name == "RV":
        ray, origin, a, b = towards_rv, lv_centre, d["RV"], d["EPI"]
    else:
        ray, origin, a, b = towards_rv, lv_centre, d["LV"], d["RV"]
    rel = x[:, :2] - origin
    along = rel @ ray
    off_ray = np.abs(rel @ np.array([-ray[1], ray[0]]))
    midwall = np.abs(a - b) if a is not None and b is not None else 0.0
    score = midwall + off_ray + np.abs(x[:, 2] - z_mid)
    score = np.where((region == want) & (along > 0), score, np.inf)
    if not np.isfinite(score).any():
        raise Mech2epError(f"--site {site}: no {name} node on the expected side of the heart")
    return np.asarray(x[int(np.argmin(score))])


def _centre(mesh: TetMesh, label: SurfaceLabel, z: float) -> NDArray[np.float64] | None:
    """(2,) xy centre of a label's vertices within a slab around height z (all of them if the
    slab is empty), mm; None without such faces."""
    hit = mesh.label_nodes(label)
    if not hit.any():
        return None
    x = mesh.nodes[hit]
    slab = np.abs(x[:, 2] - z) < element_size(mesh)
    return np.asarray(x[slab if slab.any() else slice(None), :2].mean(axis=0))

"""mech2ep.fem.mesh: the generated heart (gmsh OCC), files, surfaces, labels, regions, sites.

Meshes at 6 mm ("very-low") and 4.5 mm are built once per module (~2 s each on one core).
"""

from __future__ import annotations

import math
from dataclasses import asdict, replace
from pathlib import Path

import meshio
import numpy as np
import pytest

from mech2ep.errors import Mech2epError
from mech2ep.fem import mesh as fm
from mech2ep.fem import p1
from mech2ep.geometry.labels import SurfaceLabel

L = SurfaceLabel
HEART_LABELS = (L.EPI, L.LV_ENDO, L.RV_ENDO, L.BASE)


@pytest.fixture(scope="module")
def coarse() -> fm.TetMesh:
    return fm.biventricular_mesh(fm.resolution("very-low"))


@pytest.fixture(scope="module")
def medium() -> fm.TetMesh:
    return fm.biventricular_mesh(4.5)


@pytest.fixture(scope="module")
def seeded() -> fm.TetMesh:
    return fm.biventricular_mesh(6.0, seed=3)


def icosphere(radius: float, levels: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed triangulated sphere (points on the sphere, outward triangles)."""
    t = (1 + 5**0.5) / 2
    points = [
        [-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
        [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1],
    ]  # fmt: skip
    tris = [
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
        [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
        [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ]  # fmt: skip
    x = [np.array(p, dtype=float) / np.linalg.norm(p) for p in points]

    def mid(a: int, b: int, middle: dict[tuple[int, int], int]) -> int:
        key = (min(a, b), max(a, b))
        if key not in middle:
            m = x[a] + x[b]
            x.append(m / np.linalg.norm(m))
            middle[key] = len(x) - 1
        return middle[key]

    for _ in range(levels):
        middle: dict[tuple[int, int], int] = {}
        new = []
        for a, b, c in tris:
            ab, bc, ca = mid(a, b, middle), mid(b, c, middle), mid(c, a, middle)
            new += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        tris = new
    return radius * np.array(x), np.array(tris, dtype=np.int64)


def polyhedron_volume(points: np.ndarray, tris: np.ndarray) -> float:
    a, b, c = points[tris[:, 0]], points[tris[:, 1]], points[tris[:, 2]]
    return abs(float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0)


def write_msh(mesh: fm.TetMesh, path: Path) -> None:
    """Write a mesh with gmsh itself: labels as named physical groups of triangles."""
    import gmsh

    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("Mesh.Binary", 1)  # exact coordinates
        volume = gmsh.model.addDiscreteEntity(3)
        tags = np.arange(1, mesh.n_nodes + 1)
        gmsh.model.mesh.addNodes(3, volume, tags, mesh.nodes.ravel())
        gmsh.model.mesh.addElementsByType(volume, 4, [], (mesh.tets + 1).ravel())
        gmsh.model.addPhysicalGroup(3, [volume], name="myocardium")
        for label in HEART_LABELS:
            surface = gmsh.model.addDiscreteEntity(2)
            faces = mesh.faces[mesh.face_labels == label]
            gmsh.model.mesh.addElementsByType(surface, 2, [], (faces + 1).ravel())
            gmsh.model.addPhysicalGroup(2, [surface], name=label.name)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()


def assert_same(a: fm.TetMesh, b: fm.TetMesh) -> None:
    for name in ("nodes", "tets", "faces", "face_labels"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


# ----------------------------------------------------------------------------- parameters


def test_resolution_names_numbers_and_errors() -> None:
    assert fm.resolution("low") == 3.0
    assert fm.resolution("very-low") == fm.resolution("very low") == 6.0
    assert fm.resolution("2.5") == fm.resolution(2.5) == 2.5
    for bad in ("high", "-1", 0, float("nan"), "inf"):
        with pytest.raises(Mech2epError, match="--resolution"):
            fm.resolution(bad)


def test_seeded_shapes_vary_within_ten_percent() -> None:
    assert fm.heart_shape(None) == fm.NOMINAL
    a, b = asdict(fm.heart_shape(1)), asdict(fm.heart_shape(2))
    assert a != b and fm.heart_shape(1) == fm.heart_shape(1)
    for key, nominal in asdict(fm.NOMINAL).items():
        assert 0.9 * nominal <= a[key] <= 1.1 * nominal


# ----------------------------------------------------------------------------- generated


@pytest.mark.parametrize("name", ["coarse", "medium"])
def test_generated_mesh_is_valid_and_labelled(name: str, request: pytest.FixtureRequest) -> None:
    mesh: fm.TetMesh = request.getfixturevalue(name)
    assert (p1.volumes(mesh.nodes, mesh.tets) > 0).all()
    assert mesh.source["kind"] == "generated"
    assert mesh.source["n_nodes"] == mesh.n_nodes and mesh.source["n_tets"] == mesh.n_tets
    counts = np.bincount(mesh.face_labels, minlength=6)
    assert counts[0] == 0 and counts[5] == 0
    assert all(counts[label] > 0 for label in HEART_LABELS)
    base = mesh.faces[mesh.face_labels == L.BASE]
    np.testing.assert_allclose(mesh.nodes[base, 2], fm.NOMINAL.base_height, atol=1e-6)
    assert mesh.nodes[:, 2].max() == pytest.approx(fm.NOMINAL.base_height, abs=1e-6)
    # outward normals: the divergence theorem gives the volume back
    x = mesh.nodes[mesh.faces]
    flux = np.einsum("ij,ij->i", x[:, 0], np.cross(x[:, 1], x[:, 2])).sum() / 6.0
    assert flux == pytest.approx(mesh.volume(), rel=1e-9)


def test_volume_matches_the_cad_body_and_converges(coarse: fm.TetMesh, medium: fm.TetMesh) -> None:
    cad = coarse.source["cad_volume_mm3"]
    assert cad == medium.source["cad_volume_mm3"]
    assert 1.3e5 < cad < 1.8e5  # mm³: ~156 mL of myocardium
    errors = [abs(m.volume() - cad) / cad for m in (coarse, medium)]
    assert errors[0] < 0.005 and errors[1] < 0.003  # measured 0.13 % and 0.10 %
    assert errors[1] <= errors[0]


def test_same_seed_same_arrays_other_seed_other_shape(
    coarse: fm.TetMesh, seeded: fm.TetMesh
) -> None:
    again = fm.biventricular_mesh(6.0, seed=3)
    assert_same(seeded, again)
    assert seeded.source == again.source
    assert seeded.source["shape"] != coarse.source["shape"]
    assert seeded.source["cad_volume_mm3"] != coarse.source["cad_volume_mm3"]
    assert all(np.bincount(seeded.face_labels, minlength=5)[1:5] > 0)


def test_bad_element_sizes_are_one_line_errors() -> None:
    for bad in (0.0, -3.0, float("nan"), 60.0, 0.05):
        with pytest.raises(Mech2epError, match="element size") as info:
            fm.biventricular_mesh(bad)
        assert "\n" not in str(info.value)


# ----------------------------------------------------------------------------- files


def test_read_mesh_round_trips_vtu_and_msh(coarse: fm.TetMesh, tmp_path: Path) -> None:
    cells = [meshio.CellBlock("tetra", coarse.tets), meshio.CellBlock("triangle", coarse.faces)]
    labels = [np.zeros(coarse.n_tets, dtype=np.int32), coarse.face_labels.astype(np.int32)]
    meshio.write(
        tmp_path / "heart.vtu", meshio.Mesh(coarse.nodes, cells, cell_data={"label": labels})
    )
    write_msh(coarse, tmp_path / "heart.msh")
    for name in ("heart.vtu", "heart.msh"):
        back = fm.read_mesh(tmp_path / name)
        assert_same(coarse, back)
        assert back.source["labels"] == "file" and back.source["file"] == name
        assert len(back.source["sha256"]) == 64


def test_read_mesh_without_labels_infers_them(coarse: fm.TetMesh, tmp_path: Path) -> None:
    meshio.write(tmp_path / "bare.vtk", meshio.Mesh(coarse.nodes, [("tetra", coarse.tets)]))
    back = fm.read_mesh(tmp_path / "bare.vtk")
    assert back.source["labels"] == "inferred"
    assert (back.face_labels == coarse.face_labels).mean() >= 0.99


def test_read_mesh_errors(coarse: fm.TetMesh, tmp_path: Path) -> None:
    meshio.write(tmp_path / "skin.vtu", meshio.Mesh(coarse.nodes, [("triangle", coarse.faces)]))
    (tmp_path / "junk.vtu").write_text("not a mesh")
    cases = {"skin.vtu": "no tetrahedra", "junk.vtu": "cannot read", "none.vtu": "not found"}
    for name, message in cases.items():
        with pytest.raises(Mech2epError, match=message) as info:
            fm.read_mesh(tmp_path / name)
        assert name in str(info.value) and "\n" not in str(info.value)
    tiny = meshio.Mesh(coarse.nodes[:5], [("tetra", np.array([[0, 1, 2, 3], [1, 2, 3, 4]]))])
    meshio.write(tmp_path / "tiny.vtu", tiny)
    with pytest.raises(Mech2epError, match="too few nodes"):
        fm.read_mesh(tmp_path / "tiny.vtu")
    bad = [np.zeros(coarse.n_tets, dtype=np.int32), np.full(len(coarse.faces), 9, np.int32)]
    cells = [("tetra", coarse.tets), ("triangle", coarse.faces)]
    meshio.write(tmp_path / "bad.vtu", meshio.Mesh(coarse.nodes, cells, cell_data={"label": bad}))
    with pytest.raises(Mech2epError, match="not surface labels"):
        fm.read_mesh(tmp_path / "bad.vtu")


def test_mesh_surface_fills_a_sphere(tmp_path: Path) -> None:
    points, tris = icosphere(20.0, 3)
    meshio.write(tmp_path / "ball.stl", meshio.Mesh(points, [("triangle", tris)]))
    mesh = fm.mesh_surface(tmp_path / "ball.stl", 4.0)
    assert (p1.volumes(mesh.nodes, mesh.tets) > 0).all()
    assert mesh.source["kind"] == "surface" and mesh.source["element_size_mm"] == 4.0
    # against the input polyhedron (2 %: measured -1.2 %) and the sphere it approximates (3 %)
    assert mesh.volume() == pytest.approx(polyhedron_volume(points, tris), rel=0.02)
    assert mesh.volume() == pytest.approx(4 / 3 * math.pi * 20.0**3, rel=0.03)
    assert np.linalg.norm(mesh.nodes, axis=1).max() < 20.0 + 1e-6
    # a ball has no base and no cavity: lenient labels (all EPI), strict inference refuses
    assert (mesh.face_labels == L.EPI).all()
    assert mesh.source["labels_missing"] == ["BASE", "an endocardium"]
    with pytest.raises(Mech2epError, match=r"could not find BASE or an endocardium.*'label'"):
        fm.infer_labels(mesh)


def test_mesh_surface_with_a_cavity(tmp_path: Path) -> None:
    outer, outer_tris = icosphere(20.0, 3)
    inner, inner_tris = icosphere(10.0, 2)
    points = np.concatenate([outer, inner])
    tris = np.concatenate([outer_tris, inner_tris[:, ::-1] + len(outer)])
    meshio.write(tmp_path / "shell.obj", meshio.Mesh(points, [("triangle", tris)]))
    mesh = fm.mesh_surface(tmp_path / "shell.obj", 4.0)
    expected = polyhedron_volume(outer, outer_tris) - polyhedron_volume(inner, inner_tris)
    assert mesh.volume() == pytest.approx(expected, rel=0.02)
    radius = np.linalg.norm(mesh.nodes[mesh.faces].mean(axis=1), axis=1)
    assert (mesh.face_labels[radius < 15] == L.LV_ENDO).all()
    assert (mesh.face_labels[radius > 15] == L.EPI).all()


def test_a_labelled_surface_is_meshed_as_given(tmp_path: Path) -> None:
    """A .vtp whose triangles all carry labels (as mech2ep geometry writes) keeps its
    triangles as the boundary: the tetrahedra fill exactly the given polyhedron (volume to
    1e-9, against 2 % when gmsh re-meshes) and each label covers exactly its given area."""
    import pyvista as pv

    outer, outer_tris = icosphere(20.0, 3)
    inner, inner_tris = icosphere(10.0, 2)
    points = np.concatenate([outer, inner])
    tris = np.concatenate([outer_tris, inner_tris[:, ::-1] + len(outer)])
    top = points[outer_tris].mean(axis=1)[:, 2] > 16.0
    labels = np.concatenate(
        [np.where(top, L.BASE, L.EPI), np.full(len(inner_tris), L.LV_ENDO)]
    ).astype(np.uint8)
    poly = pv.PolyData(points, np.hstack([np.full((len(tris), 1), 3), tris]).ravel())
    poly.cell_data["label"] = labels
    poly.save(tmp_path / "shell.vtp")
    mesh = fm.mesh_surface(tmp_path / "shell.vtp", 4.0)
    assert mesh.source["labels"] == "file" and len(mesh.faces) == len(tris)
    assert (p1.volumes(mesh.nodes, mesh.tets) > 0).all()
    expected = polyhedron_volume(outer, outer_tris) - polyhedron_volume(inner, inner_tris)
    assert mesh.volume() == pytest.approx(expected, rel=1e-9)

    def areas(x: np.ndarray, faces: np.ndarray, values: np.ndarray) -> dict[int, float]:
        a = 0.5 * np.linalg.norm(np.cross(x[faces[:, 1]] - x[faces[:, 0]],
                                          x[faces[:, 2]] - x[faces[:, 0]]), axis=1)  # fmt: skip
        return {int(v): float(a[values == v].sum()) for v in np.unique(values)}

    given, made = areas(points, tris, labels), areas(mesh.nodes, mesh.faces, mesh.face_labels)
    assert given.keys() == made.keys()
    for label, area in given.items():
        assert made[label] == pytest.approx(area, rel=1e-9)


def test_mesh_surface_errors(tmp_path: Path) -> None:
    points, tris = icosphere(20.0, 2)
    meshio.write(tmp_path / "open.stl", meshio.Mesh(points, [("triangle", tris[:-3])]))
    with pytest.raises(Mech2epError, match=r"open\.stl: the surface is not closed"):
        fm.mesh_surface(tmp_path / "open.stl", 4.0)
    meshio.write(tmp_path / "ball.stl", meshio.Mesh(points, [("triangle", tris)]))
    for size in (0.0, 50.0):
        with pytest.raises(Mech2epError, match="element size"):
            fm.mesh_surface(tmp_path / "ball.stl", size)
    with pytest.raises(Mech2epError, match="not found"):
        fm.mesh_surface(tmp_path / "missing.stl", 4.0)
    # two overlapping balls: a self-intersecting surface gmsh cannot fill
    both = np.concatenate([points, points + np.array([10.0, 0.0, 0.0])])
    meshio.write(
        tmp_path / "overlap.stl",
        meshio.Mesh(both, [("triangle", np.concatenate([tris, tris + len(points)]))]),
    )
    with pytest.raises(Mech2epError, match=r"overlap\.stl: a mesh gmsh cannot make") as info:
        fm.mesh_surface(tmp_path / "overlap.stl", 4.0)
    assert "\n" not in str(info.value)


# ----------------------------------------------------------------------------- labels


@pytest.mark.parametrize("name", ["coarse", "medium", "seeded"])
def test_infer_labels_recovers_the_generated_labels(
    name: str, request: pytest.FixtureRequest
) -> None:
    mesh: fm.TetMesh = request.getfixturevalue(name)
    bare = replace(mesh, face_labels=np.zeros_like(mesh.face_labels))
    inferred = fm.infer_labels(bare)
    assert (inferred.face_labels == mesh.face_labels).mean() >= 0.99
    assert inferred.source["labels"] == "inferred" and "labels_missing" not in inferred.source


def test_node_labels_bits(coarse: fm.TetMesh) -> None:
    bits = coarse.node_labels()
    base = coarse.base_nodes()
    assert ((bits & 8) > 0).tolist() == base.tolist()
    assert set(np.unique(bits)) <= set(range(32))
    epi = np.unique(coarse.faces[coarse.face_labels == L.EPI])
    assert (bits[epi] & 1).all()
    interior = np.setdiff1d(np.arange(coarse.n_nodes), coarse.faces)
    assert len(interior) and (bits[interior] == 0).all()


# ----------------------------------------------------------------------------- regions


def test_regions_of_the_generated_heart(medium: fm.TetMesh) -> None:
    region = fm.regions(medium)
    x = medium.nodes
    counts = np.bincount(region, minlength=4)
    assert counts[:4].min() > 0.05 * medium.n_nodes and region.max() == 3
    assert (x[region == 3, 2] >= fm.NOMINAL.base_height - 4.5 - 1e-9).all()
    assert region[medium.base_nodes()].tolist() == [3] * int(medium.base_nodes().sum())
    septum = x[region == 2]
    r = np.hypot(septum[:, 0], septum[:, 1])
    assert (septum[:, 0] > 0).all() and (r > 0.9 * 25 * 0.5).all()
    rv_wall = x[region == 1]
    assert np.median(rv_wall[:, 0]) > fm.NOMINAL.rv_offset
    lv_wall = x[region == 0]
    assert np.median(lv_wall[:, 0]) < 0


def test_regions_without_an_rv(medium: fm.TetMesh) -> None:
    single = replace(
        medium,
        face_labels=np.where(medium.face_labels == L.RV_ENDO, 0, medium.face_labels).astype(
            np.uint8
        ),
    )
    region = fm.regions(single)
    assert set(np.unique(region)) == {0, 3}
    unlabelled = replace(medium, face_labels=np.zeros_like(medium.face_labels))
    assert (fm.regions(unlabelled) == 255).all()


def test_stimulus_sites(medium: fm.TetMesh) -> None:
    region = fm.regions(medium)
    index = {tuple(p): i for i, p in enumerate(medium.nodes)}
    z_mid = 0.5 * (medium.nodes[:, 2].min() + fm.NOMINAL.base_height)
    expected = {"LV": 0, "RV": 1, "septum": 2}
    points = {}
    for name, code in expected.items():
        point = fm.stimulus_site(medium, name)
        assert point.shape == (3,) and region[index[tuple(point)]] == code
        assert abs(point[2] - z_mid) < 4.5 and abs(point[1]) < 4.5
        points[name] = point
    assert points["LV"][0] < -25 and points["RV"][0] > 21 + 25
    assert 22 < points["septum"][0] < 35
    assert fm.stimulus_site(medium, "lv").tolist() == points["LV"].tolist()
    near = fm.stimulus_site(medium, (0.3, -30.2, -10.0))
    assert tuple(near) in index and np.linalg.norm(near - [0.3, -30.2, -10.0]) < 4.5
    with pytest.raises(Mech2epError, match=r"--site.*LV, RV, septum"):
        fm.stimulus_site(medium, "apex")

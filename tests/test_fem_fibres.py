"""mech2ep.fem.fibres: Laplace–Dirichlet rule-based fibres (Bayer et al. 2012).

The helix angle is measured in a frame of the test's own: ê_t the gradient of the returned
transmural depth, ê_l the +z axis made orthogonal to it, ê_c = ê_l × ê_t; θ = atan2(f·ê_l,
f·ê_c) folded into (−90°, 90°] (fibres are axial).
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from mech2ep.errors import Mech2epError
from mech2ep.fem import fibres as ff
from mech2ep.fem import mesh as fm
from mech2ep.geometry.labels import SurfaceLabel

L = SurfaceLabel


@pytest.fixture(scope="module")
def heart() -> fm.TetMesh:
    return fm.biventricular_mesh(fm.resolution("low"))


@pytest.fixture(scope="module")
def heart_fibres(heart: fm.TetMesh) -> ff.Fibres:
    return ff.ldrb_fibres(heart)


def annulus(ri: float, ro: float, height: float, n: int) -> fm.TetMesh:
    """A structured thick-walled cylinder (Kuhn tetrahedra): inner wall LV_ENDO, outer EPI,
    top BASE, bottom unlabelled (zero flux); 4n layers across, 24n around, 2n high."""
    nr, nt, nz = 4 * n, 24 * n, 2 * n
    r, th, z = np.meshgrid(
        np.linspace(ri, ro, nr + 1),
        np.linspace(0, 2 * np.pi, nt, endpoint=False),
        np.linspace(0, height, nz + 1),
        indexing="ij",
    )
    nodes = np.stack([r * np.cos(th), r * np.sin(th), z], -1).reshape(-1, 3)
    i, j, k = (a.ravel() for a in np.meshgrid(*map(np.arange, (nr, nt, nz)), indexing="ij"))
    corners = [
        ((i + a) * nt + (j + b) % nt) * (nz + 1) + k + c
        for a, b, c in [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0),
                        (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
    ]  # fmt: skip
    kuhn = [(0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6), (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6)]
    tets = np.concatenate([np.stack([corners[q] for q in t], 1) for t in kuhn])
    mesh = fm.tet_mesh(nodes, tets, {"kind": "test"})
    centre = mesh.nodes[mesh.faces].mean(axis=1)
    radius = np.hypot(centre[:, 0], centre[:, 1])
    side = (centre[:, 2] > 1e-9) & (centre[:, 2] < height - 1e-9)
    labels = np.zeros(len(mesh.faces), dtype=np.uint8)
    labels[centre[:, 2] > height - 1e-9] = L.BASE
    labels[side & (radius < (ri + ro) / 2)] = L.LV_ENDO
    labels[side & (radius > (ri + ro) / 2)] = L.EPI
    return replace(mesh, face_labels=labels)


def helix_angle(mesh: fm.TetMesh, fibres: ff.Fibres) -> np.ndarray:
    e_t = ff.nodal_gradient(mesh, fibres.transmural)
    norm = np.linalg.norm(e_t, axis=1, keepdims=True)
    e_t = np.divide(e_t, norm, out=np.full_like(e_t, np.nan), where=norm > 0)
    e_l = np.array([0.0, 0.0, 1.0]) - e_t[:, 2:3] * e_t
    e_l /= np.linalg.norm(e_l, axis=1, keepdims=True)
    e_c = np.cross(e_l, e_t)
    f = fibres.fiber
    theta = np.degrees(np.arctan2(np.sum(f * e_l, 1), np.sum(f * e_c, 1)))
    return (theta + 90.0) % 180.0 - 90.0


def assert_orthonormal(fibres: ff.Fibres) -> None:
    q = np.stack([fibres.fiber, fibres.sheet, fibres.normal], axis=1)
    gram = np.einsum("nij,nkj->nik", q, q)
    assert np.abs(gram - np.eye(3)).max() < 1e-6
    assert np.isfinite(q).all()


def test_frames_are_orthonormal_and_transmural_is_bounded(
    heart: fm.TetMesh, heart_fibres: ff.Fibres
) -> None:
    assert_orthonormal(heart_fibres)
    t = heart_fibres.transmural
    assert t.shape == (heart.n_nodes,) and t.min() >= 0.0 and t.max() <= 1.0
    endo = heart.label_nodes(L.LV_ENDO, L.RV_ENDO)
    epi = heart.label_nodes(L.EPI)
    np.testing.assert_array_equal(t[endo], 0.0)
    np.testing.assert_array_equal(t[epi], 1.0)
    # sheets are transmural with β = 0: along the gradient of the depth on the free walls
    grad = ff.nodal_gradient(heart, t)
    wall = (np.linalg.norm(grad, axis=1) > 0.02) & (fm.regions(heart) < 2)
    cosine = np.abs(np.sum(heart_fibres.sheet[wall] * grad[wall], 1)) / np.linalg.norm(
        grad[wall], axis=1
    )
    assert np.median(cosine) > 0.98


@pytest.mark.parametrize(("region", "name"), [(0, "LV free wall"), (1, "RV free wall")])
def test_helix_angle_runs_from_plus_to_minus_sixty(
    heart: fm.TetMesh, heart_fibres: ff.Fibres, region: int, name: str
) -> None:
    theta = helix_angle(heart, heart_fibres)
    z = heart.nodes[:, 2]
    mid = (fm.regions(heart) == region) & (z > -45) & (z < 0) & np.isfinite(theta)
    t = heart_fibres.transmural
    endo, epi = mid & (t == 0), mid & (t == 1)
    # within 10° at the surfaces at 3 mm (measured: medians ±60.0°, 95 % within 3°)
    assert abs(np.median(theta[endo]) - 60) < 10, name
    assert abs(np.median(theta[epi]) + 60) < 10, name
    # most nodes too (the thin RV wall has no interior nodes at 3 mm: a rougher frame there)
    share = 0.9 if region == 0 else 0.7
    assert np.mean(np.abs(theta[endo] - 60) < 10) > share
    assert np.mean(np.abs(theta[epi] + 60) < 10) > share
    if region == 0:  # the LV wall has interior nodes: medians fall monotonically with depth
        edges = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
        bins = [mid & (t > a) & (t < b) for a, b in itertools.pairwise(edges)]
        medians = [np.median(theta[b]) for b in bins if b.sum() >= 20]
        assert len(medians) >= 3 and np.all(np.diff(medians) < 0), medians


def test_septum_turns_from_lv_to_rv(heart: fm.TetMesh, heart_fibres: ff.Fibres) -> None:
    """In the septum the helix (in the LV's outward frame) goes +60° → −60° from the LV to the RV
    endocardium: with the frame's ê_t flipped to point LV → RV, endo RV reads −60°."""
    region = fm.regions(heart)
    z = heart.nodes[:, 2]
    septum = (region == 2) & (z > -40) & (z < 0)
    e_t = np.tile([1.0, 0.0, 0.0], (heart.n_nodes, 1))  # LV → RV across the septum
    e_l = np.tile([0.0, 0.0, 1.0], (heart.n_nodes, 1))
    e_c = np.cross(e_l, e_t)
    f = heart_fibres.fiber
    theta = (np.degrees(np.arctan2(np.sum(f * e_l, 1), np.sum(f * e_c, 1))) + 90) % 180 - 90
    lv, rv = heart.label_nodes(L.LV_ENDO), heart.label_nodes(L.RV_ENDO)
    assert abs(np.median(theta[septum & lv]) - 60) < 15
    assert abs(np.median(theta[septum & rv]) + 60) < 15


def test_transmural_matches_the_cylinder_and_converges() -> None:
    errors = []
    for n in (1, 2, 3):
        mesh = annulus(10.0, 20.0, 10.0, n)
        fibres = ff.ldrb_fibres(mesh)
        assert_orthonormal(fibres)
        r = np.hypot(mesh.nodes[:, 0], mesh.nodes[:, 1])
        exact = np.log(r / 10.0) / np.log(2.0)
        errors.append(float(np.abs(fibres.transmural - exact).max()))
    # measured 1.7e-3, 5.5e-4, 2.6e-4: second order in the element size
    assert errors[0] < 3e-3
    assert errors[1] < errors[0] / 2.5 and errors[2] < errors[1] / 1.6


def test_single_ventricle_and_no_base() -> None:
    mesh = annulus(10.0, 20.0, 10.0, 1)
    for variant in (
        mesh,
        replace(
            mesh,
            face_labels=np.where(mesh.face_labels == L.BASE, 0, mesh.face_labels).astype(np.uint8),
        ),
    ):
        fibres = ff.ldrb_fibres(variant)
        assert_orthonormal(fibres)
        theta = helix_angle(variant, fibres)
        inner = (
            variant.label_nodes(L.LV_ENDO) & (variant.nodes[:, 2] > 2) & (variant.nodes[:, 2] < 8)
        )
        outer = variant.label_nodes(L.EPI) & (variant.nodes[:, 2] > 2) & (variant.nodes[:, 2] < 8)
        np.testing.assert_allclose(theta[inner], 60.0, atol=2.0)
        np.testing.assert_allclose(theta[outer], -60.0, atol=2.0)
    # an ENDO label stands for the LV
    endo = replace(
        mesh,
        face_labels=np.where(mesh.face_labels == L.LV_ENDO, L.ENDO, mesh.face_labels).astype(
            np.uint8
        ),
    )
    np.testing.assert_allclose(ff.ldrb_fibres(endo).fiber, ff.ldrb_fibres(mesh).fiber)


def test_sheet_angle_tilts_the_sheet() -> None:
    mesh = annulus(10.0, 20.0, 10.0, 1)
    fibres = ff.ldrb_fibres(mesh, alpha_endo=0.0, alpha_epi=0.0, beta_endo=30.0, beta_epi=30.0)
    assert_orthonormal(fibres)
    radial = mesh.nodes * [1.0, 1.0, 0.0]
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    wall = (mesh.nodes[:, 2] > 2) & (mesh.nodes[:, 2] < 8)
    cosine = np.abs(np.sum(fibres.sheet * radial, 1))[wall]
    np.testing.assert_allclose(cosine, np.cos(np.radians(30.0)), atol=0.02)


def test_without_labels_is_a_one_line_error(heart: fm.TetMesh) -> None:
    bare = replace(heart, face_labels=np.zeros_like(heart.face_labels))
    with pytest.raises(Mech2epError, match="no EPI and endocardial faces") as info:
        ff.ldrb_fibres(bare)
    assert "\n" not in str(info.value)
    only_epi = replace(
        heart, face_labels=np.where(heart.face_labels == L.EPI, 1, 0).astype(np.uint8)
    )
    with pytest.raises(Mech2epError, match="no endocardial faces"):
        ff.ldrb_fibres(only_epi)


def test_bislerp_end_points_and_symmetry() -> None:
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(50, 3, 3)))
    q *= np.sign(np.linalg.det(q))[:, None, None]
    flip = q * [-1.0, -1.0, 1.0]  # the same frame with two axes reversed
    np.testing.assert_allclose(ff.bislerp(q, flip, np.full(50, 0.5)), q, atol=1e-9)
    other, _ = np.linalg.qr(rng.normal(size=(50, 3, 3)))
    other *= np.sign(np.linalg.det(other))[:, None, None]
    np.testing.assert_allclose(ff.bislerp(q, other, np.zeros(50)), q, atol=1e-9)
    end = ff.bislerp(q, other, np.ones(50))
    # at t = 1 the frame is ``other`` up to a pair of flipped axes
    np.testing.assert_allclose(np.abs(np.einsum("nij,nij->nj", end, other)), 1.0, atol=1e-9)

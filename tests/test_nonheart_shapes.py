"""The non-heart shapes of issue 33 part 3 (mech2ep.geometry.shapes): the teapot from Newell's
patches, the thick ring and the bent tube, checked against analytic volumes and areas."""

from __future__ import annotations

import numpy as np
import pytest

from cli_run import mech2ep_in_process
from mech2ep.errors import Mech2epError
from mech2ep.geometry import Heart
from mech2ep.geometry.labels import Region, SurfaceLabel
from mech2ep.geometry.shapes import (
    BLOB_VOLUME_ML,
    RING_MM,
    TEAPOT_MM_PER_UNIT,
    TUBE_BEND_DEG,
    TUBE_MM,
    WALL_MM,
    bent_tube_surface,
    bezier_surface,
    blob_surface,
    newell_patches,
    ring_surface,
    shape_surface,
)
from mech2ep.geometry.surface import connected_components, self_intersections, topology_problems
from mech2ep.sim.electromechanics import held_particles


def _patch_area(control: np.ndarray, n: int = 200) -> float:
    t = np.linspace(0.0, 1.0, n)
    g = bezier_surface(control, t, t)
    a, b = g[1:, 1:] - g[:-1, :-1], g[:-1, 1:] - g[1:, :-1]
    return float(0.5 * np.linalg.norm(np.cross(a, b), axis=-1).sum())


def test_newell_data_is_the_teapot() -> None:
    """32 bicubic patches; the pot spans z 0 … 3.15 (knob), x −3 (handle) … 3.434 (spout),
    y ±2 (body); rim, body and bottom are surfaces of revolution: each row of constant height
    lies on a circle to 0.6 % (the patches' cubic arcs, control ratio 0.56 against the ideal
    0.5523, deviate by 0.41 %)."""
    patches = newell_patches()
    assert patches.shape == (32, 4, 4, 3)
    t = np.linspace(0.0, 1.0, 41)
    points = np.concatenate([bezier_surface(c, t, t).reshape(-1, 3) for c in patches])
    np.testing.assert_allclose(points.min(axis=0), [-3.0, -2.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(points.max(axis=0), [3.434, 2.0, 3.15], atol=1e-3)
    for k in [*range(0, 12), *range(28, 32)]:  # rim, body, bottom
        g = bezier_surface(patches[k], t, t)
        assert np.ptp(g[..., 2], axis=1).max() < 1e-9  # the second parameter runs round
        r = np.hypot(g[..., 0], g[..., 1])
        spread = np.ptp(r, axis=1) / np.maximum(r.mean(axis=1), 1e-9)
        assert spread[r.mean(axis=1) > 0.1].max() < 0.006, k


def test_bezier_surface_interpolates_its_corners() -> None:
    control = np.random.default_rng(0).normal(size=(4, 4, 3))
    g = bezier_surface(control, np.array([0.0, 1.0]), np.array([0.0, 1.0]))
    np.testing.assert_allclose(g[0, 0], control[0, 0])
    np.testing.assert_allclose(g[1, 1], control[3, 3])
    np.testing.assert_allclose(g[0, 1], control[0, 3])


def test_teapot_shell_is_closed_and_holds_the_expected_volume() -> None:
    """Watertight, no self-intersection, one outer surface and one cavity; its volume is the
    thin-shell volume wall × (area of Newell's surface) to 5 % (Steiner's formula's cubic
    term is < 0.5 % here; the handle's and spout's ends overlap the body's wall and the wall
    bridges the lid–rim gap, which move it by a few per cent)."""
    surface = shape_surface("teapot")
    assert topology_problems(surface) == []
    assert self_intersections(surface) == 0
    parts = connected_components(surface)
    assert len(parts) == 2 and parts[0].volume > 0 > parts[1].volume  # outer, cavity
    area = sum(_patch_area(c) for c in newell_patches() * TEAPOT_MM_PER_UNIT)
    assert surface.volume == pytest.approx(WALL_MM * area, rel=0.05)
    labels = set(np.unique(surface.labels).tolist())
    assert labels == {SurfaceLabel.EPI, SurfaceLabel.BASE, SurfaceLabel.ENDO}
    base = surface.face_centres[surface.labels == SurfaceLabel.BASE]
    assert base[:, 2].max() < surface.vertices[:, 2].min() + WALL_MM / 2  # only the bottom


def test_ring_and_bent_tube_volumes_and_held_faces() -> None:
    """Ring: π(R² − r²)h; bent tube: π(R² − r²)·ρ·θ (Pappus): to 1.5 % (1 mm marching cubes,
    1.5 mm remeshing). The labelled faces' areas (held face π(R² − r²), cavity 2πrh) to 6 %:
    remeshing rounds the sharp edges, which takes a strip about ¼ of the 1.5 mm spacing wide
    from each flat face (a 4 % loss on the ring's bottom, whose rims are 440 mm long)."""
    r_in, r_out, height = RING_MM
    ring = shape_surface("ring")
    assert topology_problems(ring) == []
    annulus = np.pi * (r_out**2 - r_in**2)
    assert ring.volume == pytest.approx(annulus * height, rel=0.015)
    assert ring.label_area(SurfaceLabel.BASE) == pytest.approx(annulus, rel=0.06)
    assert ring.label_area(SurfaceLabel.ENDO) == pytest.approx(2 * np.pi * r_in * height, rel=0.06)

    centre, t_in, t_out = TUBE_MM
    tube = shape_surface("bent-tube")
    assert topology_problems(tube) == []
    section = np.pi * (t_out**2 - t_in**2)
    assert tube.volume == pytest.approx(section * centre * np.radians(TUBE_BEND_DEG), rel=0.015)
    assert tube.label_area(SurfaceLabel.BASE) == pytest.approx(section, rel=0.06)


def test_heart_from_shape_is_held_by_its_base_face() -> None:
    heart = Heart.from_shape("ring", dp=4.0, rng=1)
    r_in, r_out, height = RING_MM
    expected = np.pi * (r_out**2 - r_in**2) * height / 4.0**3
    assert heart.n_particles == pytest.approx(expected, rel=0.1)
    held, how = held_particles(heart)
    assert how == "base layer" and held.any()
    assert (heart.positions[held, 2] < 1.5 * 4.0 + 4.0).all()  # the bottom layer only
    assert (heart.region[held] == Region.BASE).all()
    np.testing.assert_allclose(np.linalg.norm(heart.fiber, axis=1), 1.0, atol=1e-6)
    assert heart.info["shape"] == "ring"


def test_cli_geometry_shape_errors_are_one_line(tmp_path) -> None:
    bad = mech2ep_in_process("geometry", "--shape", "kettle", "--out", str(tmp_path / "k.vtu"))
    assert bad.returncode != 0
    assert "--shape kettle: use one of teapot, ring, bent-tube, blob" in bad.stderr
    assert "Traceback" not in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    both = mech2ep_in_process(
        "geometry", "--shape", "ring", "--surface", str(tmp_path / "x.stl"),
        "--out", str(tmp_path / "k.vtu"),
    )  # fmt: skip
    assert both.returncode != 0 and "give one of them" in both.stderr
    assert not (tmp_path / "k.vtu").exists()


def _euler_characteristic(surface) -> int:
    f = surface.faces
    edges = np.unique(
        np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0
    )
    return len(np.unique(f)) - len(edges) + len(f)


def test_topology_blobs_have_no_handle_and_the_test_shapes_do() -> None:
    """Euler characteristic V − E + F = 2 per sphere-like component: every blob is genus 0
    (the training family), while the ring and the bent tube are tori (χ = 0) and the teapot's
    outer surface has the handle's hole (χ = 0) around a sphere-like cavity (χ = 2)."""
    assert _euler_characteristic(shape_surface("ring")) == 0
    assert _euler_characteristic(shape_surface("bent-tube")) == 0
    outer, cavity = connected_components(shape_surface("teapot"))
    assert (_euler_characteristic(outer), _euler_characteristic(cavity)) == (0, 2)
    for seed in (0, 1):
        blob = blob_surface(seed)
        parts = connected_components(blob)
        assert all(_euler_characteristic(p) == 2 for p in parts)


def test_blob_is_reproducible_closed_and_sized() -> None:
    a, b, other = blob_surface(3), blob_surface(3), blob_surface(4)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    assert len(a.vertices) != len(other.vertices) or not np.allclose(a.vertices, other.vertices)
    for blob in (a, other):
        assert topology_problems(blob) == [] and self_intersections(blob) == 0
        low, high = BLOB_VOLUME_ML
        assert 0.85 * low <= blob.volume / 1000 <= 1.15 * high


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda: ring_surface((40.0, 30.0, 50.0)), "need 0 < inner radius < outer radius"),
        (lambda: ring_surface((30.0, 40.0, 0.0)), "height > 0"),
        (lambda: bent_tube_surface((15.0, 11.0, 20.0)), "centreline radius"),
        (lambda: shape_surface("kettle"), "--shape kettle: use one of"),
    ],
)
def test_bad_shape_parameters_are_one_line_errors(make, words) -> None:
    with pytest.raises(Mech2epError, match=words) as info:
        make()
    assert "\n" not in str(info.value)

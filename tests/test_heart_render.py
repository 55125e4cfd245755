"""Lit surface renders: the particle mesh (vertices = particles, closed manifold boundary),
the long-axis cut, frames by substitution, and pictures whose colour follows the voltage."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image

from mech2ep.analysis.heart_render import (
    SurfaceFrame,
    cut_heart,
    cut_plane,
    render_heart_grid,
    render_store_frame,
    render_views,
    surface_arrows,
    write_comparison_video,
    write_surface_video,
)
from mech2ep.analysis.particle_mesh import (
    ParticleMesh,
    build_particle_mesh,
    circumradius,
    surface_topology,
)
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError
from mech2ep.geometry.heart import Heart
from stores import DP, DT, FRAMES, displacement, lattice, voltage, write_store

VIEW = (200, 200)  # one view, pixels: a panel is 600 × 200


@pytest.fixture(scope="module")
def mesh(heart3: Heart) -> ParticleMesh:
    """The particle mesh of template 1, seed 0, dp 3 mm (5,952 particles)."""
    return build_particle_mesh(heart3.positions, heart3.dp)


def test_the_vertices_are_the_particles(heart3: Heart, mesh: ParticleMesh) -> None:
    n = heart3.n_particles
    assert mesh.n_points == n
    assert mesh.tets.shape[1] == 4 and mesh.tets.min() >= 0 and mesh.tets.max() < n
    assert len(np.unique(mesh.tets)) == n  # every particle is a vertex of the solid
    assert set(np.unique(mesh.faces)) <= set(np.unique(mesh.tets))
    surface = mesh.surface(heart3.positions)
    ids = np.asarray(surface.point_data["particle_id"])
    np.testing.assert_array_equal(ids, mesh.surface_ids)
    np.testing.assert_allclose(surface.points, heart3.positions[ids], atol=1e-5)
    # no tetrahedron is wider than the alpha radius allows, beyond the few added at pinches
    radius = circumradius(heart3.positions, mesh.tets)
    assert np.mean(radius < 2.0 * heart3.dp) > 0.99


def test_the_boundary_is_one_closed_manifold_sphere(heart3: Heart, mesh: ParticleMesh) -> None:
    """The myocardium with both cavities open at the base is a topological ball (its own
    labelled surface is one piece with V − E + F = 2), so the mesh's boundary must be a
    sphere: closed, manifold, one piece, Euler characteristic 2."""
    top = surface_topology(mesh.faces, mesh.n_points)
    assert top.boundary_edges == 0
    assert top.nonmanifold_edges == 0 and top.nonmanifold_vertices == 0
    assert top.components == 1
    assert top.euler == 2
    assert top.closed_manifold
    # the cavities stay open: the solid holds less than the particles' own volume N·dp³
    # (its surface runs through the outermost particles' centres), not the ventricles' blood
    volume = mesh.grid(heart3.positions).volume
    assert 0.75 < volume / heart3.total_volume < 1.0


def test_a_deformed_frame_is_the_same_mesh_at_new_positions(
    heart3: Heart, mesh: ParticleMesh
) -> None:
    x = heart3.positions
    moved = (x + np.stack([0.1 * x[:, 2], -0.05 * x[:, 0], 0.02 * x[:, 1]], axis=1)).astype(
        np.float32
    )
    voltage = np.linspace(0.0, 1.0, len(x), dtype=np.float32)
    rest, deformed = mesh.grid(x), mesh.grid(moved, {"voltage": voltage})
    np.testing.assert_array_equal(deformed.points, moved)
    np.testing.assert_array_equal(deformed.cells, rest.cells)
    np.testing.assert_array_equal(deformed.point_data["voltage"], voltage)
    surface = mesh.surface(moved, {"voltage": voltage})
    ids = np.asarray(surface.point_data["particle_id"])
    np.testing.assert_array_equal(surface.points, moved[ids])
    np.testing.assert_array_equal(surface.point_data["voltage"], voltage[ids])
    np.testing.assert_array_equal(surface.faces, mesh.surface(x).faces)


def test_the_long_axis_cut_has_a_face_on_the_plane(heart3: Heart, mesh: ParticleMesh) -> None:
    x = heart3.positions
    voltage = (x[:, 0] > np.median(x[:, 0])).astype(np.float32)
    outer, face = cut_heart(mesh, x, voltage, x)
    y0 = cut_plane(x)
    assert face.n_cells > 100 and outer.n_cells > 100
    # the cut face lies in the plane y = y0 (undeformed here), with values from the particles
    np.testing.assert_allclose(face.points[:, 1], y0, atol=1e-3)
    assert 0.0 <= float(np.min(face.point_data["v"])) <= float(np.max(face.point_data["v"])) <= 1
    assert outer.points[:, 1].min() >= y0 - 1e-3  # only the half y ≥ y0 is left
    # it cuts through both walls and the septum: the face spans most of the heart's width
    width = np.ptp(face.points[:, 0]) / np.ptp(x[:, 0])
    assert width > 0.8


def _heart_pixels(image: NDArray[np.uint8]) -> NDArray[np.bool_]:
    return np.any(image < 235, axis=-1)


def test_a_wave_turns_the_heart_from_dark_to_bright(heart3: Heart, mesh: ParticleMesh) -> None:
    x = heart3.positions.astype(np.float32)
    rest = np.zeros(len(x), dtype=np.float32)
    wave = (x[:, 2] < np.median(x[:, 2])).astype(np.float32)  # the apical half depolarised
    image = render_views(
        mesh, [x, x], [(rest, False), (wave, False)], (2, 1), reference=x, view_size=VIEW
    ).astype(int)
    assert image.shape == (2 * VIEW[1], 3 * VIEW[0], 3)
    at_rest, excited = image[: VIEW[1]], image[VIEW[1] :]
    for panel in (at_rest, excited):
        drawn = _heart_pixels(panel)
        assert 0.15 < drawn.mean() < 0.9  # a heart fills the views, on white
    r, g, b = (excited[..., k] for k in range(3))
    yellow = (r > 170) & (g > 120) & (b < 110)
    dark = _heart_pixels(at_rest)
    assert at_rest[dark].sum(axis=-1).mean() < 250  # resting tissue is dark purple
    assert yellow.mean() > 0.05 and (yellow & _heart_pixels(excited)).sum() > 0
    rows = np.arange(VIEW[1])[:, None] * np.ones(3 * VIEW[0])[None, :]
    # the bright part is the lower (apical) half of the picture: long axis upright, base up
    assert rows[yellow].mean() > rows[_heart_pixels(excited)].mean()
    r0, g0, b0 = (at_rest[..., k] for k in range(3))
    assert ((r0 > 170) & (g0 > 120) & (b0 < 110)).mean() < 0.005


def test_grid_png_with_truth_prediction_difference(
    heart3: Heart, mesh: ParticleMesh, tmp_path: Path
) -> None:
    x = heart3.positions.astype(np.float32)
    truth = (x[:, 2] < np.median(x[:, 2])).astype(np.float32)
    frames = [SurfaceFrame(40.0, x, truth, np.clip(truth + 0.25, 0, 1))]
    path = render_heart_grid(
        mesh,
        frames,
        tmp_path / "deep" / "grid.png",
        reference=x,
        view_size=VIEW,
        title="test",
        mae_curve=(np.array([0.0, 40.0]), np.array([np.nan, frames[0].mae])),
    )
    assert frames[0].mae == pytest.approx(np.mean(np.abs(np.clip(truth + 0.25, 0, 1) - truth)))
    with Image.open(path) as opened:
        picture = np.asarray(opened.convert("RGB"))
    assert picture.shape[1] > 3 * 3 * VIEW[0]  # three panels of three views, and captions
    assert _heart_pixels(picture).mean() > 0.1
    assert [p.name for p in path.parent.iterdir()] == ["grid.png"]  # no temporary left


def test_a_store_frame_renders_as_a_surface(tmp_path: Path) -> None:
    store = open_store(write_store(tmp_path / "sim.zarr"))
    path = render_store_frame(store, -1, tmp_path / "frame.png", view_size=(160, 160))
    with Image.open(path) as opened:
        picture = np.asarray(opened.convert("RGB"))
    assert _heart_pixels(picture).mean() > 0.05


def test_a_surface_video_has_every_frame(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    """One video frame per saved frame, all the same size (padded to 16 pixels), brighter as
    the wave depolarises the block, nothing else left beside it; quiet; bad names refused."""
    import imageio.v2 as imageio

    store = write_store(tmp_path / "sim.zarr")
    target = tmp_path / "out" / "sim.mp4"
    seen: list[tuple[int, int]] = []
    written = write_surface_video(
        store, target, fps=4, view_size=(96, 96), progress=lambda d, t: seen.append((d, t))
    )
    assert written == target
    assert seen == [(k, FRAMES) for k in range(1, FRAMES + 1)]
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    with imageio.get_reader(target) as reader:
        assert reader.get_meta_data()["codec"] == "h264"
        video = [np.asarray(f) for f in reader]
    assert len(video) == FRAMES
    height, width = video[0].shape[:2]
    assert {f.shape for f in video} == {(height, width, 3)} and height % 16 == width % 16 == 0
    assert width > 3 * 96  # the three views and the caption beside them
    brightness = [float(f.astype(np.float64).mean()) for f in video]
    assert brightness == sorted(brightness) and brightness[-1] > brightness[0] + 5
    assert [p.name for p in target.parent.iterdir()] == ["sim.mp4"]  # no temporary left
    with pytest.raises(Mech2epError, match="mp4"):
        write_surface_video(store, tmp_path / "sim.avi")
    with pytest.raises(Mech2epError, match="fps"):
        write_surface_video(store, tmp_path / "bad.mp4", fps=0)
    assert not (tmp_path / "bad.mp4").exists()


def test_a_comparison_video_puts_truth_beside_prediction(tmp_path: Path) -> None:
    """Truth | prediction: one video frame per predicted frame (unpredicted ones left out, at
    most ``frames`` spread evenly), twice as wide as the prediction alone; the two halves
    differ where the prediction does."""
    import imageio.v2 as imageio

    x = lattice()
    n_frames = 7
    positions = np.stack([x + displacement(k) for k in range(n_frames)])
    truth = np.stack([voltage(k) for k in range(n_frames)])
    prediction = truth[::-1].copy()  # the wave running backwards
    prediction[0] = np.nan  # not predicted
    time = DT * np.arange(n_frames)
    size = (64, 64)

    def frames(path: Path) -> list[NDArray[np.uint8]]:
        with imageio.get_reader(path) as reader:
            return [np.asarray(f) for f in reader]

    both = write_comparison_video(
        x, positions, time, prediction, tmp_path / "both.mp4", truth=truth, dp=DP,
        view_size=size, title="test",
    )  # fmt: skip
    capped = write_comparison_video(
        x, positions, time, prediction, tmp_path / "capped.mp4", truth=truth, dp=DP,
        view_size=size, frames=3,
    )  # fmt: skip
    alone = write_comparison_video(
        x, positions, time, prediction, tmp_path / "alone.mp4", dp=DP, view_size=size
    )
    video, few, single = frames(both), frames(capped), frames(alone)
    assert len(video) == n_frames - 1 and len(few) == 3 and len(single) == n_frames - 1
    assert video[0].shape[1] - single[0].shape[1] >= 3 * size[0]  # a second panel
    assert {f.shape for f in video} == {video[0].shape} and video[0].shape[0] % 16 == 0
    left, panel, top = 120, 3 * size[0], 34 + 40  # the layout's strips, pixels
    first = video[0][top : top + size[1]].astype(int)  # frame 1: truth early, guess late
    true_half, guessed_half = (first[:, left + k * panel : left + (k + 1) * panel] for k in (0, 1))
    assert guessed_half.mean() > true_half.mean() + 5  # the later wave is brighter
    assert sorted(p.name for p in tmp_path.iterdir()) == ["alone.mp4", "both.mp4", "capped.mp4"]
    with pytest.raises(Mech2epError, match="no frame has a prediction"):
        write_comparison_video(
            x, positions, time, np.full_like(truth, np.nan), tmp_path / "none.mp4", dp=DP
        )
    assert not (tmp_path / "none.mp4").exists()


def test_surface_arrows_follow_the_particle_pictures_rules() -> None:
    """Arrows start at surface particles only, at most n_max, along the motion since the
    previous frame, scaled so that the largest motion is ARROW_SPACINGS spacings long; the
    same seeded particles carry them in the next frame."""
    from scipy.spatial import cKDTree

    from mech2ep.analysis.frames import ARROW_SPACINGS

    x = lattice()
    mesh = build_particle_mesh(x, DP)
    before, now, later = (x + displacement(k) for k in (1, 2, 3))
    starts, vectors = surface_arrows(mesh, now, before, n_max=40)
    distance, chosen = cKDTree(now).query(starts)
    assert len(starts) == 40 and distance.max() < 1e-4
    assert set(chosen) <= set(mesh.surface_ids)
    step = now - before
    scale = ARROW_SPACINGS * DP / np.linalg.norm(step, axis=1).max()
    np.testing.assert_allclose(vectors, scale * step[chosen], rtol=1e-4, atol=1e-6)
    next_starts, _ = surface_arrows(mesh, later, now, n_max=40)
    np.testing.assert_array_equal(cKDTree(later).query(next_starts)[1], chosen)


def _one_line(error: pytest.ExceptionInfo[Mech2epError]) -> str:
    message = str(error.value)
    assert "\n" not in message
    return message


def test_bad_input_is_a_one_line_error(heart3: Heart, mesh: ParticleMesh, tmp_path: Path) -> None:
    x = heart3.positions.astype(np.float32)
    v = np.zeros(len(x), dtype=np.float32)
    with pytest.raises(Mech2epError) as error:
        mesh.grid(x[:-1])
    assert f"{len(x)} particles" in _one_line(error)
    with pytest.raises(Mech2epError) as error:
        render_heart_grid(mesh, [SurfaceFrame(0.0, x[:-3], v)], tmp_path / "a.png", reference=x)
    assert "shape" in _one_line(error)
    nan = v.copy()
    nan[7] = np.nan
    with pytest.raises(Mech2epError) as error:
        render_heart_grid(mesh, [SurfaceFrame(5.0, x, v, nan)], tmp_path / "b.png", reference=x)
    assert "NaN" in _one_line(error) and "5 ms" in str(error.value)
    with pytest.raises(Mech2epError) as error:
        render_heart_grid(mesh, [SurfaceFrame(0.0, x, v)], tmp_path / "c.jpg", reference=x)
    assert "png" in _one_line(error)
    with pytest.raises(Mech2epError) as error:
        render_heart_grid(mesh, [SurfaceFrame(0.0, x, v[:-1])], tmp_path / "d.png", reference=x)
    assert "one value per particle" in _one_line(error)
    with pytest.raises(Mech2epError) as error:
        build_particle_mesh(np.zeros((3, 3)))
    _one_line(error)
    with pytest.raises(Mech2epError) as error:
        build_particle_mesh(x, dp=-1.0)
    _one_line(error)
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # nothing written

"""Observation models (mech2ep.data.imaging, issue 35 part 1): exact on lattices with known
motion, the noise's statistics, the time resampling, the motion file predict reads, and the
one-line errors of ``mech2ep export --observe``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cli_run import mech2ep
from mech2ep.cli.main import app
from mech2ep.data import imaging
from mech2ep.errors import Mech2epError
from mech2ep.nn.inputs import read_motion
from stores import write_store

DP = 2.0


def box(side: int = 8) -> np.ndarray:
    """(side³, 3) a cubic lattice of spacing DP, mm."""
    axis = DP * np.arange(side)
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)


def moving(x0: np.ndarray, frames: int = 5, dt: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """Positions (T, N, 3) of an affine motion linear in time, and the times (ms)."""
    times = dt * np.arange(frames)
    a = np.array([[0.01, 0.002, 0.0], [0.0, -0.01, 0.003], [0.004, 0.0, 0.02]])
    shift = np.array([0.05, -0.02, 0.03])
    u = [(t / dt) * (x0 @ a.T + shift) for t in times]
    return x0[None] + np.stack(u), times


def test_resample_times_is_exact_for_motion_linear_in_time() -> None:
    x0 = box(3)
    x, t = moving(x0, frames=4, dt=10.0)  # 0, 10, 20, 30 ms
    new, at = imaging.resample_times(x, t, 7.0)
    assert np.allclose(at, [0, 7, 14, 21, 28])
    expected, _ = moving(x0, frames=1)  # frame 0, then linear: x(t) = x0 + (t/10) v
    v = x[1] - x[0]
    assert np.allclose(new, expected[0][None] + (at / 10.0)[:, None, None] * v[None], atol=1e-12)
    same, same_t = imaging.resample_times(x, t, None)
    assert np.array_equal(same, x) and np.array_equal(same_t, t)


def test_grid_nodes_are_h_apart_inside_the_tissue_and_carry_a_translation_exactly() -> None:
    x0 = box(10)
    shift = np.array([0.3, -0.2, 0.1])
    x = np.stack([x0, x0 + shift, x0 + 2 * shift])
    imaged = imaging.volumetric(x0, x, np.array([0.0, 10.0, 20.0]), spacing=3.0, smoothing=2.0)
    nodes = imaged.reference
    steps = (nodes - nodes[0]) / 3.0
    assert np.allclose(steps, np.round(steps), atol=1e-9)  # a grid of spacing 3 mm
    assert nodes.min() >= -np.sqrt(3) / 2 * DP and nodes.max() <= 18 + np.sqrt(3) / 2 * DP
    # the kernel's weights sum to one: a rigid shift is reproduced at every node
    assert np.allclose(imaged.observation.points[2] - nodes, 2 * shift, atol=1e-12)
    assert imaged.particles is None and imaged.kind == "grid"


def test_grid_reproduces_a_linear_field_where_the_kernel_is_symmetric() -> None:
    x0 = box(11)  # 0 ... 20 mm; the centre node (10, 10, 10) is a particle
    a = np.array([[0.02, 0.01, 0.0], [0.0, -0.01, 0.02], [0.01, 0.0, 0.03]])
    x = np.stack([x0, x0 + x0 @ a.T])
    imaged = imaging.volumetric(x0, x, np.array([0.0, 10.0]), spacing=5.0, smoothing=2.0)
    centre = np.flatnonzero(np.all(np.isclose(imaged.reference, 10.0), axis=1))
    assert len(centre) == 1  # 3σ = 6 mm of particles on every side of it
    u = imaged.observation.points[1, centre[0]] - imaged.reference[centre[0]]
    assert np.allclose(u, a @ np.full(3, 10.0), atol=1e-12)


def test_grid_noise_has_the_stated_standard_deviation_and_is_seeded() -> None:
    x0 = box(12)
    x = np.stack([x0] * 6)
    t = 20.0 * np.arange(6)
    noisy = imaging.volumetric(x0, x, t, spacing=2.0, smoothing=0.0, noise=0.5, seed=4)
    error = (noisy.observation.points - noisy.reference[None]).ravel()
    assert error.size > 30_000
    assert np.std(error) == pytest.approx(0.5, rel=0.03)
    assert abs(np.mean(error)) < 4 * 0.5 / np.sqrt(error.size)
    again = imaging.volumetric(x0, x, t, spacing=2.0, smoothing=0.0, noise=0.5, seed=4)
    assert np.array_equal(again.observation.points, noisy.observation.points)
    # the narrowest kernel is dp/2: stated in the parameters
    assert noisy.parameters["kernel_sigma_mm"] == pytest.approx(DP / 2)


def test_walls_are_exactly_the_outer_layer_of_a_box() -> None:
    x0 = box(6)
    outer = np.flatnonzero(np.any((x0 == 0) | (x0 == 5 * DP), axis=1))
    assert len(outer) == 6**3 - 4**3
    assert np.array_equal(imaging.surface_points(x0), outer)
    x, t = moving(x0)
    imaged = imaging.walls(x0, x, t)
    assert np.array_equal(imaged.particles, outer)
    assert np.array_equal(imaged.observation.points, x[:, outer])


def test_slices_keep_one_lattice_layer_per_plane_and_in_plane_motion_only() -> None:
    x0 = box(12)  # z = 0 ... 22 mm in 2 mm layers
    x, t = moving(x0)
    imaged = imaging.slices(x0, x, t, spacing=8.0, axis="z")
    planes = np.array(imaged.parameters["planes_mm"])
    assert np.allclose(planes, [3.0, 11.0, 19.0])  # centred on 0 ... 22
    layers = np.unique(x0[imaged.particles, 2])
    assert np.allclose(layers, [2.0, 10.0, 18.0])  # the one layer in [c − 1, c + 1) of each
    moved = imaged.observation.points - imaged.reference[None]
    assert np.all(moved[..., 2] == 0.0)  # no through-plane motion
    expected = x[:, imaged.particles] - x0[imaged.particles][None]
    assert np.allclose(moved[..., :2], expected[..., :2], atol=1e-12)
    noisy = imaging.slices(x0, x, t, spacing=8.0, axis="z", noise=0.3, seed=1)
    jitter = noisy.observation.points - imaged.observation.points
    assert np.all(jitter[..., 2] == 0.0) and np.std(jitter[..., :2]) > 0.2


def test_smoothing_in_time_keeps_linear_motion_and_cuts_white_noise() -> None:
    x0 = box(6)
    x, t = moving(x0, frames=40, dt=10.0)  # linear in time
    clean = imaging.walls(x0, x, t)
    kept = imaging.smooth_in_time(clean, 2.0).observation.points
    # a symmetric kernel keeps a linear trend exactly away from the ends (4 std in)
    assert np.allclose(kept[8:-8], clean.observation.points[8:-8], atol=1e-9)
    noisy = imaging.walls(x0, x, t, noise=0.5, seed=2)
    smooth = imaging.smooth_in_time(noisy, 2.0)
    residual = (smooth.observation.points - clean.observation.points)[8:-8]
    # white noise through a Gaussian of std s frames: std σ / sqrt(2 s sqrt(pi)) = 0.38 σ
    assert np.std(residual) == pytest.approx(0.5 / np.sqrt(2 * 2.0 * np.sqrt(np.pi)), rel=0.05)
    assert smooth.parameters["time_smoothing_frames"] == 2.0


def test_bad_parameters_are_one_line_errors() -> None:
    x0 = box(4)
    x, t = moving(x0)
    with pytest.raises(Mech2epError, match="spacing 0 mm"):
        imaging.volumetric(x0, x, t, spacing=0.0)
    with pytest.raises(Mech2epError, match="noise -1 mm"):
        imaging.walls(x0, x, t, noise=-1.0)
    with pytest.raises(Mech2epError, match="axis 'w'"):
        imaging.slices(x0, x, t, axis="w")
    with pytest.raises(Mech2epError, match="temporal smoothing 0 frames"):
        imaging.smooth_in_time(imaging.walls(x0, x, t), 0.0)
    with pytest.raises(Mech2epError, match="no particle in a plane"):
        imaging.slices(x0, x, t, spacing=8.0, thickness=0.5)


def test_export_observe_writes_a_motion_file_predict_reads(tmp_path: Path) -> None:
    store = write_store(tmp_path / "s.zarr", frames=8)
    out = tmp_path / "walls.npz"
    runner = CliRunner()
    result = runner.invoke(
        app, ["export", str(store), "--observe", "walls", "--noise", "0.1", "--npz", str(out)]
    )
    assert result.exit_code == 0, result.output
    motion = read_motion(out)
    with np.load(out) as npz:
        record = json.loads(str(npz["observation"]))
        particle = npz["particle"]
    assert record["kind"] == "walls" and record["noise_mm"] == 0.1
    assert motion.positions.shape == (8, len(particle), 3)
    # the console path: one line on stderr, exit 1, the file kept
    again = mech2ep("export", str(store), "--observe", "walls", "--npz", str(out))
    assert again.returncode == 1 and "Traceback" not in again.stderr
    assert again.stderr.strip().splitlines() == [
        f"error: --npz {out}: exists; choose another --npz or pass --overwrite"
    ]
    assert read_motion(out).positions.shape == motion.positions.shape


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--observe", "mri"], "--observe mri: choose one of grid, walls, slices"),
        (["--observe", "grid"], "give --npz FILE"),
        (["--observe", "grid", "--npz", "m.txt"], "must end in .npz"),
        (["--observe", "walls", "--npz", "m.npz", "--spacing", "4"], "not an option"),
        (["--observe", "grid", "--npz", "m.npz", "--spacing", "-1"], "--spacing -1: must be > 0"),
        (["--observe", "grid", "--npz", "m.npz", "--noise", "-0.5"], "--noise -0.5"),
        (["--npz", "m.npz"], "give --observe"),
        (["--vtu", "v", "--spacing", "4"], "options of --observe"),
        (["--vtu", "v", "--noise", "0.5"], "--noise: options of --observe"),
    ],
)
def test_export_observe_bad_options(tmp_path: Path, args: list[str], message: str) -> None:
    store = write_store(tmp_path / "s.zarr")
    args = [a if not a.endswith((".npz", ".txt")) else str(tmp_path / a) for a in args]
    result = CliRunner().invoke(app, ["export", str(store), *args])
    assert isinstance(result.exception, Mech2epError) and message in str(result.exception)
    assert not (tmp_path / "m.npz").exists()

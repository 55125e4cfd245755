"""Pose (issue 33.4): a heart's points brought into the training frame, and predict --align."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from cli_run import mech2ep_in_process
from mech2ep.data import open_store
from mech2ep.data.observation import Observation
from mech2ep.data.pose import SNAP_DEG, align_points, check_align, estimate_pose
from mech2ep.data.pose import rotation_angle_deg as angle
from mech2ep.errors import Mech2epError
from mech2ep.geometry.templates import get_template
from mech2ep.nn.checkpoint import load, save_checkpoint
from mech2ep.nn.model import Mech2epModel, ModelConfig
from mech2ep.nn.network import SIZES
from mech2ep.nn.predict import predict_to_store

#: A turned copy must come back to the unturned one's frame within this, °.
RECOVERY_DEG = 3.0


def template_heart(number: int, dp: float = 3.0) -> NDArray[np.float64]:
    """Particles of a template's myocardium on a ``dp`` mm lattice, in the training frame."""
    template = get_template(number)
    lo, hi = template.bounds(margin=dp)
    axes = [np.arange(a, b, dp) for a, b in zip(lo, hi, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return grid[template.myocardium(grid) < 0]


def shell(number: int, rng: np.random.Generator, n: int = 4000) -> NDArray[np.float64]:
    """Imaging-like points on a template's surfaces (epi, endo, base): lattice points within
    1 mm of the myocardium's boundary, thinned and jittered by 0.5 mm."""
    template = get_template(number)
    lo, hi = template.bounds(margin=2.0)
    x = rng.uniform(lo, hi, (200_000, 3))
    near = x[np.abs(template.myocardium(x)) < 1.0]
    return near[:n] + rng.normal(0.0, 0.5, (min(n, len(near)), 3))


def turned(
    x: NDArray[np.float64], rng: np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A random rotation of ``x`` about the origin and a shift of up to 200 mm; the rotation."""
    rotation = Rotation.random(random_state=rng).as_matrix()
    return x @ rotation.T + rng.uniform(-200, 200, 3), rotation


@pytest.mark.parametrize("number", [1, 9])
def test_a_template_heart_is_already_in_the_training_frame(number: int) -> None:
    pose = estimate_pose(template_heart(number))
    assert not pose.ambiguous, pose.warnings
    assert pose.angle_deg < 8.0
    assert np.abs(pose.translation).max() < 6.0  # mm: the LV axis at x = y = 0
    kept = align_points(template_heart(number))
    assert kept.is_identity and kept.method == "identity" and pose.angle_deg < SNAP_DEG


@pytest.mark.parametrize(("number", "seed"), [(1, 0), (10, 1)])
def test_a_turned_and_moved_heart_comes_back_to_the_same_frame(number: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = template_heart(number)
    reference = estimate_pose(x)
    for _ in range(2):
        y, rotation = turned(x, rng)
        pose = estimate_pose(y)
        assert not pose.ambiguous, pose.warnings
        net = pose.rotation @ rotation  # the training frame's axes seen from the unturned heart
        assert angle(net @ reference.rotation.T) < RECOVERY_DEG
        assert net[2, 2] > 0.95  # the long axis' sign: base up
        assert net[0, 0] > 0.95  # the RV toward +x
        assert np.abs(pose.apply(y) - reference.apply(x)).max() < 4.0  # mm, same place
        assert not align_points(y).is_identity


def test_surface_points_from_imaging_are_aligned() -> None:
    rng = np.random.default_rng(5)
    x = shell(1, rng)
    y, rotation = turned(x, rng)
    pose = estimate_pose(y)
    assert not pose.ambiguous, pose.warnings
    assert angle(pose.rotation @ rotation) < 10.0  # the training frame itself, from a surface


@pytest.mark.parametrize("shape", ["ball", "cube"])
def test_shapes_unlike_a_heart_are_kept_as_given(shape: str) -> None:
    rng = np.random.default_rng(3)
    x = rng.uniform(-30, 30, (3000, 3))
    if shape == "ball":
        x = x[np.linalg.norm(x, axis=1) < 30]
    pose = align_points(x)
    assert pose.is_identity and pose.ambiguous
    assert pose.warnings[-1] == "kept the input's orientation (identity)"
    attrs = pose.as_attrs()
    assert attrs["ambiguous"] is True and attrs["applied"] is False and attrs["warnings"]


def test_pose_maps_points_back_and_displacements_turn_only() -> None:
    rng = np.random.default_rng(4)
    y, _ = turned(template_heart(2), rng)
    pose = estimate_pose(y)
    assert np.allclose(pose.inverse(pose.apply(y)), y)
    d = rng.normal(size=(10, 3))
    assert np.allclose(pose.apply_vectors(d), pose.apply(y[:10] + d) - pose.apply(y[:10]))
    assert abs(np.linalg.det(pose.rotation) - 1.0) < 1e-9


def test_bad_mode_is_refused() -> None:
    assert check_align("none") == "none"
    with pytest.raises(Mech2epError, match="--align sideways: choose auto or none"):
        check_align("sideways")


FRAMES = 7


@pytest.fixture(scope="module")
def heart_motion(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A template heart contracting over 7 frames as NPZ motion, the same motion turned and
    moved, and a tiny checkpoint."""
    root = tmp_path_factory.mktemp("pose")
    x = template_heart(9, dp=4.0)
    frames = np.stack([x * (1.0 - 0.01 * k) + [0.0, 0.0, 0.3 * k] for k in range(FRAMES)])
    rotation = Rotation.from_euler("x", 180, degrees=True).as_matrix()
    moved = frames @ rotation.T + [40.0, -20.0, 100.0]
    np.savez(root / "heart.npz", positions=frames.astype(np.float32))
    np.savez(root / "turned.npz", positions=moved.astype(np.float32))
    torch_model = Mech2epModel(ModelConfig(network=SIZES["tiny"], voxel_size=4.0))
    return {
        "model": save_checkpoint(root / "m.pt", torch_model),
        "heart": root / "heart.npz",
        "turned": root / "turned.npz",
        "root": root,
    }


def test_align_none_is_the_unaligned_prediction(heart_motion: dict[str, Path]) -> None:
    files = heart_motion
    positions = np.load(files["turned"])["positions"]
    # the prediction before --align existed, on predict_to_store's backend on the CPU (dense)
    direct = load(files["model"], backend="dense").predict(positions)
    out = predict_to_store(files["model"], files["turned"], files["root"] / "n.zarr", align="none")
    store = open_store(out)
    assert store.frames_array("voltage_pred").tobytes() == direct.tobytes()
    assert store.attrs["alignment"]["mode"] == "none"
    assert store.attrs["alignment"]["applied"] is False


def test_align_auto_predicts_in_the_training_frame_and_records_it(
    heart_motion: dict[str, Path],
) -> None:
    files = heart_motion
    positions = np.load(files["turned"])["positions"]
    out = predict_to_store(files["model"], files["turned"], files["root"] / "a.zarr")
    store = open_store(out)
    recorded = store.attrs["alignment"]
    assert recorded["mode"] == "auto" and recorded["applied"] is True
    assert recorded["method"] == "template-fit" and not recorded["ambiguous"]
    pose = align_points(positions[0])
    assert np.allclose(recorded["rotation"], pose.rotation, atol=1e-8)
    model = load(files["model"], backend="dense")  # predict_to_store's default on the CPU
    expected = model.predict_observation(pose.apply_observation(Observation(positions)))
    assert np.array_equal(store.frames_array("voltage_pred"), expected, equal_nan=True)
    assert np.array_equal(store.positions(), positions)  # the input's frame is what is stored
    # the unturned heart: already in the frame, so auto is none
    same = predict_to_store(files["model"], files["heart"], files["root"] / "h.zarr")
    unturned = np.load(files["heart"])["positions"]
    assert open_store(same).attrs["alignment"]["applied"] is False
    assert np.array_equal(
        open_store(same).frames_array("voltage_pred"), model.predict(unturned), equal_nan=True
    )


def test_cli_bad_align_is_one_line_naming_the_option(heart_motion: dict[str, Path]) -> None:
    files = heart_motion
    out = files["root"] / "bad.zarr"
    result = mech2ep_in_process(
        "predict", "--model", str(files["model"]), "--input", str(files["heart"]),
        "--out", str(out), "--align", "upright",
    )  # fmt: skip
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 1, result.stderr
    assert lines[0].startswith("error:") and "--align upright" in lines[0]
    assert not out.exists()
    good = mech2ep_in_process(
        "predict", "--model", str(files["model"]), "--input", str(files["turned"]),
        "--out", str(files["root"] / "cli.zarr"),
    )  # fmt: skip
    assert good.returncode == 0, good.stderr
    assert "alignment: turned" in good.stdout

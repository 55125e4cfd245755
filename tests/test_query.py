"""Prediction where the observed points are not the predicted points (issue 35 part 2):
query maps, the mask channel's inputs, imaging augmentation in samples, training and
prediction of a mask-channel model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from cli_run import mech2ep_all
from mech2ep.data.imaging_augment import ImagingAugmentation
from mech2ep.data.observation import Observation
from mech2ep.data.query import QueryMap, masked_inputs
from mech2ep.data.samples import SampleDataset
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError
from mech2ep.nn.checkpoint import load
from mech2ep.nn.model import Mech2epModel, ModelConfig
from mech2ep.nn.network import network_config
from mech2ep.nn.training import TrainConfig, train
from waves import write_wave_store


def _lattice(side: int = 5, dp: float = 2.0) -> np.ndarray:
    axis = dp * np.arange(side)
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)


def test_query_points_follow_a_rigid_shift_exactly_and_observed_ones_are_themselves() -> None:
    observed = _lattice()
    rng = np.random.default_rng(0)
    query = np.concatenate([observed[:10], rng.uniform(1.0, 7.0, size=(20, 3))])
    q = QueryMap.build(query, observed)
    assert np.array_equal(q.same[:10], np.arange(10)) and (q.same[10:] == -1).all()
    np.testing.assert_allclose(q.weights.sum(axis=1), 1.0, rtol=1e-12)
    shift = np.array([0.3, -1.2, 2.5])
    moved = q.positions(observed, observed + shift)
    np.testing.assert_allclose(moved, query + shift, atol=1e-12)  # weights sum to one
    # an observed point that moves on its own carries a query point coinciding with it exactly
    wobble = observed + rng.normal(0, 0.1, size=observed.shape)
    np.testing.assert_array_equal(q.positions(observed, wobble)[:10], wobble[:10])


def test_query_points_outside_the_observation_and_empty_inputs_are_one_line_errors() -> None:
    observed = _lattice()
    with pytest.raises(Mech2epError, match=r"1 of 2 query points lie outside") as info:
        QueryMap.build(np.array([[4.0, 4.0, 4.0], [400.0, 0.0, 0.0]]), observed)
    assert "\n" not in str(info.value)
    with pytest.raises(Mech2epError, match="no query points"):
        QueryMap.build(np.zeros((0, 3)), observed)
    with pytest.raises(Mech2epError, match="empty observation"):
        QueryMap.build(observed, np.zeros((0, 3)))
    # training's own observation models skip the check
    QueryMap.build(np.array([[400.0, 0.0, 0.0]]), observed, check_outside=False)


def test_masked_inputs_put_observed_points_first_and_query_points_without_motion() -> None:
    rest = _lattice()
    frames = np.stack([rest + 0.1 * k * np.array([1.0, 0.0, 0.0]) for k in range(6)])
    seen = Observation(frames, np.arange(6) * 20.0, reference=rest)
    query = QueryMap.build(np.concatenate([rest[:3], [[3.0, 3.0, 3.0]]]), rest)
    points, features, at = masked_inputs(seen, "frame", query=query)
    assert points.shape == (len(rest) + 1, 3) and features.shape == (len(rest) + 1, 16)
    assert np.array_equal(at, [0, 1, 2, len(rest)])
    assert (features[: len(rest), -1] == 1).all() and features[-1, -1] == 0
    assert (features[-1, :-1] == 0).all()
    np.testing.assert_allclose(features[: len(rest), 0:15:3], 0.1)  # dx of each frame step
    np.testing.assert_allclose(points[-1], [3.5, 3.0, 3.0])  # moved with its neighbours
    alone, _, at_self = masked_inputs(seen, "frame")
    assert np.array_equal(at_self, np.arange(len(rest))) and len(alone) == len(rest)


def test_imaging_samples_carry_a_mask_zero_motion_where_unobserved_and_no_target_at_nodes(
    tmp_path: Path,
) -> None:
    store = write_wave_store(tmp_path / "w.zarr", seed=1, side=8, frames=8)
    n = len(open_store(store).reference("positions"))
    grid = ImagingAugmentation(kinds={"grid": 1.0}, grid_spacing_mm=(3.0,), noise_mm=(0.2, 0.2))
    dataset = SampleDataset([store], imaging=grid, seed=4)
    sample = dataset[1]
    mask = sample.features[:, -1].numpy()
    target = sample.target.numpy()
    assert set(np.unique(mask)) <= {0.0, 1.0}
    nodes = int((mask == 1).sum())
    # the nodes, then the particles not at a node (a particle at a node is that node)
    assert nodes > 0 and n < len(target) <= nodes + n
    assert int(np.isfinite(target).sum()) == n and np.isnan(target).sum() == len(target) - n
    assert np.isfinite(target[nodes:]).all()
    assert (sample.features[mask == 0, :-1] == 0).all()
    again = SampleDataset([store], imaging=grid, seed=4)[1]
    assert torch.equal(again.features, sample.features)  # seeded: the same noise
    walls = SampleDataset([store], imaging=ImagingAugmentation(kinds={"walls": 1.0}))[0]
    # an 8³ lattice's walls are its outer layer; every point is a particle with a target
    assert int(walls.features[:, -1].sum()) == 8**3 - 6**3 and len(walls.target) == n
    full = SampleDataset([store], mask_channel=True)[0]
    assert (full.features[:, -1] == 1).all() and torch.isfinite(full.target).all()


def test_imaging_augmentation_settings_are_checked() -> None:
    with pytest.raises(Mech2epError, match="imaging kinds"):
        ImagingAugmentation(kinds={"ultrasound": 1.0})
    with pytest.raises(Mech2epError, match="probabilities"):
        ImagingAugmentation(kinds={"grid": 0.0})
    with pytest.raises(Mech2epError, match="spacings > 0"):
        ImagingAugmentation(grid_spacing_mm=(0.0,))
    with pytest.raises(Mech2epError, match="noise_mm"):
        ImagingAugmentation(noise_mm=(1.0, 0.5))
    drawn = [ImagingAugmentation().draw(np.random.default_rng(k))["kind"] for k in range(200)]
    assert set(drawn) == {"full", "grid", "walls", "slices"}


def _mask_model(scale: float = 1.0) -> Mech2epModel:
    net = network_config("tiny").model_copy(update={"in_channels": 16})
    torch.manual_seed(0)
    config = ModelConfig(network=net, voxel_size=2.0, feature_scale=scale, mask_channel=True)
    return Mech2epModel(config, backend="dense").eval()


def test_the_mask_column_is_not_scaled_and_queries_at_observed_points_change_nothing() -> None:
    model = _mask_model(scale=2.0)
    plain = _mask_model(scale=1.0)
    rest = _lattice(side=6)
    points = torch.from_numpy(rest.astype(np.float32))
    d = torch.randn(len(rest), 15)
    mask = torch.ones(len(rest), 1)
    batch = torch.zeros(len(rest), dtype=torch.int64)
    with torch.no_grad():
        scaled = model(points, torch.cat([d, mask], 1), batch, 1)
        by_hand = plain(points, torch.cat([d / 2.0, mask], 1), batch, 1)
    torch.testing.assert_close(scaled, by_hand, rtol=0, atol=0)
    frames = np.stack([rest + 0.05 * k * rest / 10 for k in range(7)])
    seen = Observation(frames, np.arange(7) * 20.0, reference=rest)
    at_observed = model.predict_observation(seen)
    asked = Observation(frames, np.arange(7) * 20.0, query=rest, reference=rest)
    np.testing.assert_array_equal(model.predict_observation(asked), at_observed)
    between = Observation(frames, None, query=rest[:20] + 0.5, reference=rest)
    out = model.predict_observation(between)
    assert out.shape == (7, 20) and np.isnan(out[:5]).all() and np.isfinite(out[5:]).all()


def test_a_model_without_a_mask_channel_refuses_query_points() -> None:
    net = network_config("tiny")
    model = Mech2epModel(ModelConfig(network=net, voxel_size=2.0), backend="dense")
    rest = _lattice()
    seen = Observation(np.stack([rest] * 6), None, query=rest[:3])
    with pytest.raises(ValueError, match="mask channel"):
        model.predict_observation(seen)


def test_training_with_imaging_gives_a_mask_channel_model(wave_data: Path, tmp_path: Path) -> None:
    imaging = {"kinds": {"grid": 0.5, "walls": 0.5}, "grid_spacing_mm": [3.0]}
    config = TrainConfig.model_validate(
        {"data": [str(wave_data)], "out": str(tmp_path / "m"), "epochs": 1, "batch_size": 2,
         "size": "tiny", "imaging": imaging}
    )  # fmt: skip
    history = train(config)
    assert np.isfinite(history[0]["train_loss"]) and np.isfinite(history[0]["val_mae"])
    model = load(tmp_path / "m" / "last.pt")
    assert model.config.mask_channel and model.config.network.in_channels == 16
    store = open_store(write_wave_store(tmp_path / "w.zarr", seed=9, side=6, frames=7))
    rest = store.reference("positions")
    keep = np.abs(rest - rest.mean(axis=0)).max(axis=1) > 3.5  # the outer layer
    seen = Observation(store.positions()[:, keep], store.time, query=rest, reference=rest[keep])
    voltage = model.predict_observation(seen)
    assert voltage.shape == (7, len(rest)) and np.isfinite(voltage[5:]).all()


@pytest.fixture(scope="module")
def mask_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny mask-channel model trained one epoch on wave stores with imaging augmentation."""
    root = tmp_path_factory.mktemp("mask")
    for i in range(2):
        write_wave_store(root / "sims" / f"{i:05d}.zarr", seed=i, side=6, frames=8)
    config = TrainConfig.model_validate(
        {"data": [str(root)], "out": str(root / "run"), "epochs": 1, "batch_size": 2,
         "size": "tiny", "imaging": {"kinds": {"walls": 1.0}}}
    )  # fmt: skip
    train(config)
    return root / "run" / "last.pt"


def test_predict_at_points_from_motion_observed_at_the_walls(
    mask_checkpoint: Path, tmp_path: Path
) -> None:
    from mech2ep.data.imaging import observe
    from mech2ep.nn.predict import predict_to_store

    store = write_wave_store(tmp_path / "w.zarr", seed=5, side=6, frames=7)
    walls = tmp_path / "walls.npz"
    np.savez(walls, **observe(open_store(store), "walls").as_npz())  # what export writes
    rest = open_store(store).reference("positions")
    np.savez(tmp_path / "heart.npz", points=rest)
    out = predict_to_store(mask_checkpoint, walls, tmp_path / "pred.zarr", align="none",
                           points=tmp_path / "heart.npz")  # fmt: skip
    pred = open_store(out)
    assert pred.attrs["query"]["tracked_points"] == 6**3 - 4**3
    voltage = np.asarray(pred.group["frames/voltage_pred"])
    assert voltage.shape == (7, len(rest)) and np.isfinite(voltage[5:]).all()
    # the walls are tracked exactly: those points' stored motion is theirs
    tracked = np.load(walls)
    on_wall = tracked["particle"]
    np.testing.assert_allclose(pred.positions()[:, on_wall], tracked["positions"], atol=1e-5)


def test_predict_at_points_refuses_bad_points_and_models_in_one_line(
    mask_checkpoint: Path, tmp_path: Path
) -> None:
    store = write_wave_store(tmp_path / "w.zarr", seed=5, side=6, frames=7)
    rest = open_store(store).reference("positions")
    positions = open_store(store).positions()
    motion = tmp_path / "m.npz"
    np.savez(motion, positions=positions, reference=rest)
    np.savez(tmp_path / "far.npz", points=rest + 500.0)
    np.savez(tmp_path / "heart.npz", points=rest)
    np.savez(tmp_path / "badmask.npz", positions=positions, mask=np.ones(3, dtype=bool))
    np.savez(tmp_path / "nomask.npz", positions=positions, mask=np.zeros(len(rest), dtype=bool))
    out = tmp_path / "p.zarr"
    cases = [
        (str(mask_checkpoint), motion, "far.npz", "query points lie outside"),
        (str(mask_checkpoint), motion, "missing.vtu", "no such file"),
        ("pretrained", motion, "heart.npz", "no mask channel"),
        (str(mask_checkpoint), tmp_path / "badmask.npz", "heart.npz", "mask of shape (3,)"),
        (str(mask_checkpoint), tmp_path / "nomask.npz", "heart.npz", "empty observation"),
    ]
    commands = [
        ["predict", "--model", model, "--input", str(given), "--out", str(out),
         "--points", str(tmp_path / points)]
        for model, given, points, _ in cases
    ]  # fmt: skip
    for (*_, points, message), done in zip(cases, mech2ep_all(commands, parallel=5), strict=True):
        assert done.returncode == 1 and message in done.stderr, (points, done.stderr)
        assert len(done.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_a_model_without_a_mask_channel_starts_one_as_the_same_function(tmp_path: Path) -> None:
    from mech2ep.nn.training import _widened, _with_mask_channel

    torch.manual_seed(1)
    config = ModelConfig(network=network_config("tiny"), voxel_size=2.0, feature_scale=0.5)
    old = Mech2epModel(config, backend="dense").eval()
    new = Mech2epModel(_with_mask_channel(config), backend="dense").eval()
    new.load_state_dict(_widened(old.state_dict(), new))
    rest = _lattice(side=6)
    points = torch.from_numpy(rest.astype(np.float32))
    d = torch.randn(len(rest), 15)
    batch = torch.zeros(len(rest), dtype=torch.int64)
    with torch.no_grad():
        before = old(points, d, batch, 1)
        after = new(points, torch.cat([d, torch.ones(len(rest), 1)], 1), batch, 1)
    torch.testing.assert_close(after, before, rtol=1e-6, atol=1e-6)

"""The observation seam: what was observed (points, mask, times), built from a store window
or a motion file, and the features and predictions computed from it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mech2ep.data.observation import Observation
from mech2ep.data.samples import SampleDataset, observation_inputs, window_displacements
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError
from mech2ep.nn.inputs import read_motion
from mech2ep.nn.model import Mech2epModel, ModelConfig
from mech2ep.nn.network import SIZES
from waves import write_wave_store

T, N = 8, 216  # frames and points of the wave store below


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_wave_store(tmp_path_factory.mktemp("obs") / "w.zarr", seed=2, side=6, frames=T)


@pytest.fixture(scope="module")
def model() -> Mech2epModel:
    return Mech2epModel(ModelConfig(network=SIZES["tiny"], voxel_size=2.0)).eval()


def test_shapes_are_checked() -> None:
    x = np.zeros((4, 5, 3), np.float32)
    seen = Observation(x, times=np.arange(4, dtype=np.float32))
    assert seen.times is not None and seen.times.dtype == np.float64
    assert (seen.n_frames, seen.n_points) == (4, 5) and seen.observed.all()
    for bad in (
        {"points": np.zeros((4, 5))},
        {"points": x, "times": np.arange(3)},
        {"points": x, "mask": np.ones(4, bool)},
        {"points": x, "query": np.zeros(3)},
    ):
        with pytest.raises(ValueError):
            Observation(**bad)
    with pytest.raises(ValueError, match=r"frames 2\.\.4 of 4"):
        seen.window(2, 3)


def test_a_mask_selects_the_points_seen_in_every_frame_of_a_window() -> None:
    x = np.random.default_rng(0).normal(size=(5, 6, 3))
    mask = np.ones((5, 6), bool)
    mask[0, 1] = False  # point 1 unseen in frame 0, point 4 in frame 3
    mask[3, 4] = False
    seen = Observation(x, mask=mask)
    assert seen.observed.tolist() == [True, False, True, True, False, True]
    assert seen.window(1, 2).observed.tolist() == [True] * 6
    assert seen.window(2, 3).observed.tolist() == [True, True, True, True, False, True]
    points, d = observation_inputs(seen.window(1, 3), "frame")
    assert points.shape == (5, 3) and d.shape == (5, 2, 3)
    np.testing.assert_array_equal(points, x[3, [0, 1, 2, 3, 5]])
    np.testing.assert_array_equal(d, window_displacements(x[1:4][:, [0, 1, 2, 3, 5]], "frame"))
    assert seen.observed_values(np.arange(6)).tolist() == [0, 2, 3, 5]


def test_store_windows_give_the_samples_features(store: Path) -> None:
    opened = open_store(store)
    seen = Observation.from_store(opened, slice(1, 7))
    x = opened.positions(slice(1, 7)).astype(np.float64)
    np.testing.assert_array_equal(seen.times, np.asarray(opened.time)[1:7])
    for rate in (False, True):
        points, d = observation_inputs(seen, "first", rate=rate, target_frame=2)
        np.testing.assert_array_equal(points, x[2])
        times = np.asarray(opened.time, np.float64)[1:7] if rate else None
        np.testing.assert_array_equal(d, window_displacements(x, "first", times))
    dataset = SampleDataset([store], rate=True)
    points, d, target = dataset.window_arrays(1)
    np.testing.assert_array_equal(points, x[5])
    np.testing.assert_array_equal(target, opened.voltage(6).astype(np.float32))
    with pytest.raises(Mech2epError, match="frame times"):
        observation_inputs(Observation(x), "frame", rate=True)


def test_motion_files_become_observations(store: Path, tmp_path: Path) -> None:
    x = open_store(store).positions()
    np.savez(tmp_path / "m.npz", positions=x)
    seen = read_motion(tmp_path / "m.npz").observation()
    np.testing.assert_array_equal(seen.points, x)
    assert seen.times is None and seen.mask is None and seen.query is None
    assert read_motion(store).observation().times is not None


def test_predicting_an_observation_is_predicting_its_points(
    store: Path, model: Mech2epModel
) -> None:
    x = open_store(store).positions()
    direct = model.predict(x, batch_size=2)
    seen = model.predict_observation(Observation(x), batch_size=2)
    np.testing.assert_array_equal(seen, direct)
    assert np.isnan(direct[:5]).all() and np.isfinite(direct[5:]).all()


def test_unobserved_points_get_no_prediction(store: Path, model: Mech2epModel) -> None:
    x = open_store(store).positions()
    mask = np.ones((T, N), bool)
    mask[6, :10] = False  # the first 10 points unseen in frame 6 (in the windows ending 6, 7)
    out = model.predict_observation(Observation(x, mask=mask), batch_size=3)
    assert np.isnan(out[6:, :10]).all() and np.isfinite(out[6:, 10:]).all()
    assert np.isfinite(out[5]).all()
    # window by window (a batch's octree depends on all its windows), the points seen alone
    alone = model.predict_observation(Observation(x, mask=mask), batch_size=1)
    only = model.predict_observation(Observation(x[:, 10:]), batch_size=1)
    np.testing.assert_array_equal(alone[6:, 10:], only[6:])

"""Sample windows against hand-computed displacements, splits, collate and a DataLoader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from mech2ep.data.augment import Augmentation
from mech2ep.data.samples import (
    REFERENCE_DT_MS,
    Sample,
    SampleDataset,
    collate,
    split_by_simulation,
    window_displacements,
)
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError
from stores import displacement, lattice, voltage, write_store

FRAMES = 9  # windows of 6: first frames 0..3


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The synthetic store: x_k = X + k·a(X), so every step displaces each point by a(X)."""
    return write_store(tmp_path_factory.mktemp("samples") / "sim.zarr", frames=FRAMES)


def test_frame_to_frame_displacements_are_the_constant_step(store: Path) -> None:
    ds = SampleDataset([store])
    step = displacement(1)  # x_{k+1} − x_k = a(X) for every k
    for k in range(len(ds)):
        s = ds[k]
        assert s.features.shape == (len(step), 15)
        assert s.features.dtype == torch.float32
        expected = np.tile(step, 5)
        np.testing.assert_allclose(s.features.numpy(), expected, atol=2e-5)


def test_relative_to_first_displacements_grow_linearly(store: Path) -> None:
    ds = SampleDataset([store], displacement="first")
    step = displacement(1)
    expected = np.concatenate([k * step for k in range(1, 6)], axis=1)
    for k in range(len(ds)):
        np.testing.assert_allclose(ds[k].features.numpy(), expected, atol=2e-5)


@pytest.mark.parametrize("dt", [13.0, 31.7])
def test_rates_are_the_step_per_reference_interval(tmp_path: Path, dt: float) -> None:
    # the same step saved every dt ms is a velocity step/dt: × 20 ms whatever dt is
    path = write_store(tmp_path / "sim.zarr", frames=7, dt=dt)
    expected = np.tile(displacement(1) * (REFERENCE_DT_MS / dt), 5)
    for displacement_kind in ("frame", "first"):
        ds = SampleDataset([path], rate=True, displacement=displacement_kind)
        plain = SampleDataset([path], displacement=displacement_kind)
        for k in range(len(ds)):
            np.testing.assert_allclose(
                ds[k].features.numpy(), plain[k].features.numpy() * (REFERENCE_DT_MS / dt),
                rtol=1e-6, atol=1e-7,
            )  # fmt: skip
        if displacement_kind == "frame":
            np.testing.assert_allclose(ds[0].features.numpy(), expected, atol=2e-5)


def test_rates_need_increasing_times() -> None:
    x = np.zeros((6, 4, 3))
    with pytest.raises(Mech2epError, match="do not increase"):
        window_displacements(x, "frame", np.zeros(6))


def test_points_and_target_come_from_the_last_frame(store: Path) -> None:
    ds = SampleDataset([store], stride=2)
    for k in range(len(ds)):
        s = ds[k]
        last = s.start + 5
        np.testing.assert_allclose(s.points.numpy(), lattice() + displacement(last), atol=1e-5)
        np.testing.assert_array_equal(s.target.numpy(), voltage(last).astype(np.float16))
        assert s.target.dtype == torch.float32


def test_target_frame_is_configurable(store: Path) -> None:
    s = SampleDataset([store], target_frame=2)[1]
    np.testing.assert_array_equal(s.target.numpy(), voltage(3).astype(np.float16))
    np.testing.assert_allclose(s.points.numpy(), lattice() + displacement(3), atol=1e-5)
    with pytest.raises(Mech2epError, match="target_frame"):
        SampleDataset([store], target_frame=6)


@pytest.mark.parametrize(
    ("window", "stride", "starts"),
    [(6, 1, [0, 1, 2, 3]), (6, 2, [0, 2]), (6, 6, [0]), (3, 3, [0, 3, 6]), (10, 1, [])],
)
def test_stride_and_overlap_counts(store: Path, window: int, stride: int, starts: list) -> None:
    ds = SampleDataset([store, store], window=window, stride=stride)
    assert len(ds) == 2 * len(starts)
    assert [ds[k].start for k in range(len(ds))] == starts + starts
    assert [ds[k].store for k in range(len(ds))] == [0] * len(starts) + [1] * len(starts)


def test_store_without_positions_is_refused(tmp_path: Path) -> None:
    path = write_store(tmp_path / "ep.zarr", with_positions=False, frames=6)
    with pytest.raises(Mech2epError, match=r"ep\.zarr.*no deformed positions"):
        SampleDataset([path])


def test_split_is_disjoint_complete_and_seeded() -> None:
    stores = [f"sims/{i}.zarr" for i in range(50)]
    train, val, test = split_by_simulation(stores, (0.8, 0.1, 0.1), seed=3)
    assert (len(train), len(val), len(test)) == (40, 5, 5)
    assert set(train).isdisjoint(val) and set(train).isdisjoint(test) and set(val).isdisjoint(test)
    assert sorted(train + val + test) == sorted(stores)
    assert split_by_simulation(stores, (0.8, 0.1, 0.1), seed=3) == (train, val, test)
    assert split_by_simulation(stores, (0.8, 0.1, 0.1), seed=4)[1] != val
    with pytest.raises(Mech2epError, match="fractions"):
        split_by_simulation(stores, (0.8, 0.3))


def test_collate_concatenates_with_a_batch_index() -> None:
    samples = [
        Sample(torch.rand(n, 3), torch.rand(n, 15), torch.rand(n), store=n, start=1)
        for n in (3, 5, 2)
    ]
    b = collate(samples)
    assert b.points.shape == (10, 3) and b.features.shape == (10, 15) and b.target.shape == (10,)
    assert b.batch.dtype == torch.int64
    assert b.batch.tolist() == [0] * 3 + [1] * 5 + [2] * 2
    assert b.sizes.tolist() == [3, 5, 2] and len(b) == 3
    torch.testing.assert_close(b.features[3:8], samples[1].features)
    assert b.to("cpu").store.tolist() == [3, 5, 2]


def test_augmented_loader_is_reproducible(store: Path) -> None:
    aug = Augmentation(crop="box", crop_probability=1.0, subsample="random")
    ds = SampleDataset([store], augment=aug, seed=7)
    loader = DataLoader(ds, batch_size=2, shuffle=False, collate_fn=collate, num_workers=0)
    batches = list(loader)
    assert len(batches) == 2
    for b in batches:
        assert b.points.shape[0] == b.features.shape[0] == b.target.shape[0] == b.batch.shape[0]
        assert int(b.sizes.sum()) == len(b.points) and len(b) == 2
    again = list(DataLoader(ds, batch_size=2, collate_fn=collate))
    for a, b in zip(batches, again, strict=True):
        torch.testing.assert_close(a.features, b.features)
    ds.set_epoch(1)
    assert not torch.equal(ds[0].points, batches[0].points[batches[0].batch == 0])
    other = SampleDataset([store], augment=aug, seed=8)
    assert not torch.equal(other[0].points, SampleDataset([store], augment=aug, seed=7)[0].points)


def test_render_samples_writes_a_png(store: Path, tmp_path: Path) -> None:
    from mech2ep.analysis.samples_figure import render_samples

    ds = SampleDataset([store], augment=Augmentation(), seed=1)
    png = render_samples(ds, tmp_path / "samples.png", n=2, dpi=60)
    data = png.read_bytes()
    assert data.startswith(b"\x89PNG") and len(data) > 5000


def test_augmentation_does_not_depend_on_loader_workers(store: Path) -> None:
    ds = SampleDataset([store], augment=Augmentation(), seed=3)
    serial = [b.features for b in DataLoader(ds, batch_size=2, collate_fn=collate)]
    workers = DataLoader(ds, batch_size=2, collate_fn=collate, num_workers=2)
    for a, b in zip(serial, (b.features for b in workers), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_stores_held_in_memory_give_the_same_samples(store: Path, tmp_path: Path) -> None:
    """A dataset holding its stores' frames in memory gives the very samples of one that reads
    each window from disk, and holds no more than its budget."""
    from mech2ep.data.augment import TRAINING_DEFAULT, Augmentation

    aug = Augmentation(**TRAINING_DEFAULT)
    held = SampleDataset([store, store], augment=aug, seed=2)
    read = SampleDataset([store, store], augment=aug, seed=2, cache_mb=0)
    one = open_store(store)
    size = len(one.time) * one.voltage(0).shape[0] * 14
    partly = SampleDataset([store, store], augment=aug, seed=2, cache_mb=1.5 * size / 2**20)
    for k in (0, 3, len(held) - 1):
        a, b, c = held[k], read[k], partly[k]
        for x, y in ((a, b), (a, c)):
            assert torch.equal(x.points, y.points) and torch.equal(x.features, y.features)
            assert torch.equal(x.target, y.target)
    assert len(held._memory) == 2 and not read._memory and len(partly._memory) == 1
    assert partly._held <= partly.cache_bytes

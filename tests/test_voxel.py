"""Voxelisation: points → ocnn octree leaves → points (mech2ep.nn.voxel)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from mech2ep.errors import Mech2epError
from mech2ep.nn.voxel import depth_for, voxelise

GOLDEN = Path(__file__).parent / "data" / "voxel_golden.npz"


def _cloud(seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    rng = np.random.default_rng(seed)
    sizes = (300, 200)
    points = np.concatenate([rng.uniform(-10, 10, (n, 3)) + 50 * i for i, n in enumerate(sizes)])
    features = rng.normal(size=(len(points), 4))
    batch = np.repeat(np.arange(len(sizes)), sizes)
    return (
        torch.tensor(points, dtype=torch.float32),
        torch.tensor(features, dtype=torch.float32),
        torch.tensor(batch),
    )


def test_leaves_are_the_numpy_voxels_and_hold_their_points_mean() -> None:
    points, features, batch = _cloud()
    v = 1.5
    vox = voxelise(points, features, batch, 2, v)
    # Independent reference: each point's voxel from floor division on the mm grid that the
    # docstring promises (corners at the rounded sample centre + k·v).
    x = points.double().numpy()
    b = batch.numpy()
    xyzb = torch.stack(vox.octree.xyzb(vox.depth, nempty=True), dim=1).numpy()
    leaf = xyzb[vox.point_voxel.numpy()]
    assert np.array_equal(leaf[:, 3], b)
    for s in (0, 1):
        xs = x[b == s]
        centre = np.round((xs.min(0) + xs.max(0)) / (2 * v)) * v
        origin = centre - v * 2 ** (vox.depth - 1)
        expected = np.floor((xs - origin) / v).astype(np.int64)
        assert np.array_equal(leaf[b == s, :3], expected)
    # Features: the mean over each voxel's points, within float32 rounding.
    f = features.double().numpy()
    sums = np.zeros((vox.count, f.shape[1]))
    np.add.at(sums, vox.point_voxel.numpy(), f)
    counts = np.bincount(vox.point_voxel.numpy(), minlength=vox.count)
    assert counts.min() >= 1  # every leaf holds a point
    np.testing.assert_allclose(vox.features.numpy(), sums / counts[:, None], atol=1e-6)


def test_to_points_gives_each_point_its_own_voxel_value_in_input_order() -> None:
    points, features, batch = _cloud(1)
    vox = voxelise(points, features, batch, 2, 2.0)
    values = torch.arange(vox.count, dtype=torch.float32)
    assert torch.equal(vox.to_points(values), vox.point_voxel.float())
    # Permuting the input permutes the per-point output alike.
    perm = torch.randperm(len(points), generator=torch.Generator().manual_seed(0))
    shuffled = voxelise(points[perm], features[perm], batch[perm], 2, 2.0)
    mean_again = shuffled.to_points(shuffled.features)
    np.testing.assert_allclose(mean_again.numpy(), vox.to_points(vox.features)[perm].numpy(), 1e-6)


def test_golden_file() -> None:
    """The leaf order and means of a fixed cloud, as committed (regenerate only on purpose)."""
    points, features, batch = _cloud(2)
    vox = voxelise(points, features, batch, 2, 2.5)
    golden = np.load(GOLDEN)
    assert vox.depth == int(golden["depth"])
    np.testing.assert_array_equal(vox.point_voxel.numpy(), golden["point_voxel"])
    np.testing.assert_allclose(vox.features.numpy(), golden["features"], atol=1e-6)


def test_depth_covers_the_sample_and_refuses_metres_or_microns() -> None:
    assert depth_for(100.0, 1.0) == 7  # 102 voxels ≤ 128
    assert depth_for(1.0, 1.0) == 5  # at least the 3 network levels below 2 full ones
    with pytest.raises(Mech2epError, match="in mm"):
        depth_for(100_000.0, 1.0)
    points, features, batch = _cloud()
    with pytest.raises(Mech2epError, match="voxel size"):
        voxelise(points, features, batch, 2, 0.0)


if __name__ == "__main__":  # python tests/test_voxel.py: rewrite the golden file
    p, f, b = _cloud(2)
    out = voxelise(p, f, b, 2, 2.5)
    np.savez_compressed(
        GOLDEN, depth=out.depth, point_voxel=out.point_voxel.numpy(), features=out.features.numpy()
    )
    print(f"wrote {GOLDEN}: {out.count} voxels at depth {out.depth}")

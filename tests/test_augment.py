"""Each augmentation's invariants on seeded random samples."""

from __future__ import annotations

from dataclasses import replace
from typing import Literal

import numpy as np
import pytest

from mech2ep.data.augment import Augmentation, apply_augmentation, random_rotation
from mech2ep.errors import Mech2epError

N = 2000
OFF = Augmentation.none()


def sample(seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, 3) points in a 40 mm box, (N, 5, 3) displacements, (N,) target."""
    rng = np.random.default_rng(seed)
    return rng.uniform(0, 40, (N, 3)), rng.normal(0, 1, (N, 5, 3)), rng.uniform(0, 1, N)


def test_identity_when_everything_is_off() -> None:
    x, d, v = sample()
    out = apply_augmentation(OFF, x, d, v, np.random.default_rng(0))
    np.testing.assert_array_equal(out.points, x)
    np.testing.assert_array_equal(out.displacements, d)
    np.testing.assert_array_equal(out.index, np.arange(N))


def test_rotations_are_proper_and_uniform() -> None:
    rng = np.random.default_rng(1)
    rs = np.stack([random_rotation(rng) for _ in range(4000)])
    np.testing.assert_allclose(
        rs @ rs.transpose(0, 2, 1), np.broadcast_to(np.eye(3), rs.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(rs), 1.0, atol=1e-12)
    # Haar measure: E[R] = 0 and the trace's mean is 0 (its density is (1 − cos θ)/π).
    assert np.abs(rs.mean(axis=0)).max() < 0.05
    assert abs(np.trace(rs, axis1=1, axis2=2).mean()) < 0.05


def test_rotation_preserves_norms_distances_and_maps_target_with_points() -> None:
    x, d, v = sample()
    config = replace(OFF, rotation=True)
    out = apply_augmentation(config, x, d, v, np.random.default_rng(2))
    assert not np.allclose(out.points, x)
    np.testing.assert_allclose(
        np.linalg.norm(out.displacements, axis=-1), np.linalg.norm(d, axis=-1), rtol=1e-12
    )
    i, j = np.arange(0, N, 2), np.arange(1, N, 2)
    np.testing.assert_allclose(
        np.linalg.norm(out.points[i] - out.points[j], axis=1),
        np.linalg.norm(x[i] - x[j], axis=1),
        rtol=1e-10,
    )
    # Input and target together: the same rotation R maps every point and vector.
    r = out.rotation
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(out.displacements, d @ r.T, atol=1e-12)
    np.testing.assert_allclose(out.points - out.points.mean(0), (x - x.mean(0)) @ r.T, atol=1e-9)
    np.testing.assert_array_equal(out.target, v.astype(np.float32)[out.index])


def test_scaling_acts_on_positions_and_displacements_together() -> None:
    x, d, v = sample()
    config = replace(OFF, scale=(0.9, 1.1))
    out = apply_augmentation(config, x, d, v, np.random.default_rng(3))
    assert 0.9 <= out.scale <= 1.1 and out.scale != 1.0
    np.testing.assert_allclose(out.displacements, out.scale * d, rtol=1e-12)
    np.testing.assert_allclose(
        out.points - out.points.mean(0), out.scale * (x - x.mean(0)), atol=1e-9
    )


@pytest.mark.parametrize("kind", ["half-space", "box"])
def test_crop_keeps_the_minimum_fraction_and_drops_input_and_target_together(
    kind: Literal["half-space", "box"],
) -> None:
    x, d, v = sample()
    config = replace(OFF, crop=kind, crop_probability=1.0, crop_min_fraction=0.6)
    kept = []
    for seed in range(20):
        out = apply_augmentation(config, x, d, v, np.random.default_rng(seed))
        kept.append(len(out.index) / N)
        np.testing.assert_array_equal(out.points, x[out.index])
        np.testing.assert_array_equal(out.displacements, d[out.index])
        np.testing.assert_array_equal(out.target, v.astype(np.float32)[out.index])
        assert len(np.unique(out.index)) == len(out.index)
    assert min(kept) >= 0.6 and max(kept) < 1.0
    if kind == "half-space":  # kept and dropped points are linearly separable (an LP is feasible)
        from scipy.optimize import linprog

        out = apply_augmentation(config, x, d, v, np.random.default_rng(0))
        inside = np.zeros(N, dtype=bool)
        inside[out.index] = True
        # n·x − b ≤ −1 inside, ≥ 1 outside; unknowns (n, b).
        a = np.hstack([x, -np.ones((N, 1))]) * np.where(inside, 1.0, -1.0)[:, None]
        lp = linprog(np.zeros(4), A_ub=a, b_ub=-np.ones(N), bounds=[(None, None)] * 4)
        assert lp.status == 0
    else:  # an axis-aligned box: no dropped point lies inside the kept points' bounding box
        out = apply_augmentation(config, x, d, v, np.random.default_rng(0))
        outside = np.setdiff1d(np.arange(N), out.index)
        low, high = out.points.min(axis=0), out.points.max(axis=0)
        assert not np.any(np.all((x[outside] > low) & (x[outside] < high), axis=1))


def test_random_subsampling_keeps_the_expected_fraction() -> None:
    x, d, v = sample()
    config = replace(OFF, subsample="random", subsample_fraction=(0.3, 0.3))
    out = apply_augmentation(config, x, d, v, np.random.default_rng(4))
    assert len(out.index) == round(0.3 * N)
    np.testing.assert_array_equal(out.target, v.astype(np.float32)[out.index])


def test_voxel_subsampling_keeps_one_point_per_cell() -> None:
    axis = np.arange(20.0)  # a 1 mm lattice, 20³ points
    x = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    d, v = np.zeros((len(x), 5, 3)), np.zeros(len(x))
    config = replace(OFF, subsample="voxel", voxel_mm=(4.0, 4.0))
    out = apply_augmentation(config, x, d, v, np.random.default_rng(5))
    # 20 points per axis in 4 mm cells with a random offset: 5 or 6 cells per axis.
    assert 5**3 <= len(out.index) <= 6**3
    spacing = np.diff(np.unique(out.points[:, 0]))
    assert spacing.max() <= 7.0


def test_subsampling_probability_subsamples_that_share_of_the_samples() -> None:
    """At probability 0.3 about 30 % of 400 samples are thinned (binomial sd 2.3 %); at 1 the
    every sample is thinned."""
    x, d, v = sample()
    config = replace(OFF, subsample="random", subsample_fraction=(0.5, 0.5))
    rng = np.random.default_rng(8)
    thinned = [
        len(apply_augmentation(replace(config, subsample_probability=0.3), x, d, v, rng).index) < N
        for _ in range(400)
    ]
    assert 0.23 <= np.mean(thinned) <= 0.37
    always = apply_augmentation(config, x, d, v, np.random.default_rng(9)).index
    assert len(always) == N // 2
    with pytest.raises(Mech2epError, match="subsample_probability"):
        Augmentation(subsample_probability=1.5)


def test_noise_has_the_stated_sigma() -> None:
    x, d, v = np.zeros((N, 3)), np.zeros((N, 5, 3)), np.zeros(N)
    config = replace(OFF, noise_positions_mm=0.5, noise_displacements_mm=0.05)
    out = apply_augmentation(config, x, d, v, np.random.default_rng(6))
    assert out.points.std() == pytest.approx(0.5, rel=0.1)
    assert out.displacements.std() == pytest.approx(0.05, rel=0.1)
    assert abs(out.points.mean()) < 0.05 and abs(out.displacements.mean()) < 0.005
    np.testing.assert_array_equal(out.target, v)


def test_reproducible_for_a_seed_and_different_for_another() -> None:
    x, d, v = sample()
    config = Augmentation(crop="box", crop_probability=1.0, subsample="voxel")
    a = apply_augmentation(config, x, d, v, np.random.default_rng(11))
    b = apply_augmentation(config, x, d, v, np.random.default_rng(11))
    c = apply_augmentation(config, x, d, v, np.random.default_rng(12))
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.displacements, b.displacements)
    np.testing.assert_array_equal(a.index, b.index)
    assert a.points.shape != c.points.shape or not np.allclose(a.points, c.points)


def test_bad_settings_are_refused() -> None:
    with pytest.raises(Mech2epError, match="scale"):
        Augmentation(scale=(1.1, 0.9))
    with pytest.raises(Mech2epError, match="crop_min_fraction"):
        Augmentation(crop_min_fraction=0.0)
    with pytest.raises(Mech2epError, match="subsample"):
        Augmentation(subsample="octree")  # type: ignore[arg-type]

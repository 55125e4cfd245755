"""Free-form deformation: identity, affine exactness, Jacobian, noise statistics."""

from __future__ import annotations

import numpy as np
import pytest

from mech2ep.geometry.ffd import FreeFormDeformation, bernstein, bernstein_derivative

LOWER = np.array([-40.0, -35.0, -80.0])
UPPER = np.array([60.0, 35.0, 15.0])


def _points(rng: np.random.Generator, n: int = 2000) -> np.ndarray:
    return LOWER + rng.uniform(0.0, 1.0, (n, 3)) * (UPPER - LOWER)


@pytest.mark.parametrize("n", [2, 8, 20])
def test_zero_perturbation_is_identity(n: int) -> None:
    rng = np.random.default_rng(0)
    x = _points(rng)
    ffd = FreeFormDeformation.random(LOWER, UPPER, n, sigma=0.0, rng=rng)
    assert np.abs(ffd(x) - x).max() < 1e-9


@pytest.mark.parametrize("n", [3, 8, 20])
def test_affine_control_map_maps_points_affinely(n: int) -> None:
    rng = np.random.default_rng(1)
    x = _points(rng)
    a = np.eye(3) + 0.3 * rng.standard_normal((3, 3))
    b = rng.standard_normal(3)
    ffd = FreeFormDeformation.identity(LOWER, UPPER, n)
    moved = ffd.with_control(ffd.control @ a.T + b)
    s = (x - LOWER) / (UPPER - LOWER)
    expected = LOWER + (UPPER - LOWER) * (s @ a.T + b)
    assert np.abs(moved(x) - expected).max() < 1e-9
    # The Jacobian of that affine map is diag(L) A diag(1/L), whose determinant is det A.
    assert np.allclose(moved.jacobian_determinant(x), np.linalg.det(a), rtol=1e-9)


def test_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(2)
    ffd = FreeFormDeformation.random(LOWER, UPPER, 9, sigma=0.1, rng=rng)
    x = LOWER + rng.uniform(0.1, 0.9, (50, 3)) * (UPPER - LOWER)
    h = 1e-4
    jac = np.empty((len(x), 3, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        jac[:, :, k] = (ffd(x + e) - ffd(x - e)) / (2 * h)
    assert np.allclose(ffd.jacobian_determinant(x), np.linalg.det(jac), rtol=1e-6)


def test_bernstein_partition_of_unity_and_derivative() -> None:
    s = np.linspace(0.0, 1.0, 101)
    for degree in (1, 7, 19):
        assert np.allclose(bernstein(s, degree).sum(axis=1), 1.0, atol=1e-12)
        h = 1e-6
        fd = (bernstein(s[1:-1] + h, degree) - bernstein(s[1:-1] - h, degree)) / (2 * h)
        assert np.allclose(bernstein_derivative(s[1:-1], degree), fd, atol=1e-5)


def test_random_perturbation_has_requested_spread() -> None:
    rng = np.random.default_rng(3)
    ffd = FreeFormDeformation.random(LOWER, UPPER, 20, sigma=0.2, rng=rng)
    noise = ffd.control - FreeFormDeformation.identity(LOWER, UPPER, 20).control
    # 24,000 samples: the sample std is within 3% of sigma with overwhelming probability.
    assert abs(noise.std() / 0.2 - 1.0) < 0.03
    assert abs(noise.mean()) < 0.01


def test_points_outside_the_box_are_refused() -> None:
    ffd = FreeFormDeformation.identity(LOWER, UPPER, 4)
    with pytest.raises(ValueError, match="outside the FFD box"):
        ffd(np.array([[0.0, 0.0, 100.0]]))

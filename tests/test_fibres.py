"""Fibres and sheets: unit, orthogonal, and the prescribed helix angles on a test shape."""

from __future__ import annotations

import numpy as np
import pytest

from mech2ep.geometry import Heart, Region, SurfaceFlag
from mech2ep.geometry.fibres import helix_angle, lattice_gradient
from mech2ep.geometry.particles import Lattice
from shapes import capped_tube, radial_frame


def test_fibres_unit_and_orthogonal_to_sheets(heart3) -> None:
    assert np.isfinite(heart3.fiber).all() and np.isfinite(heart3.sheet).all()
    assert np.allclose(np.linalg.norm(heart3.fiber, axis=1), 1.0, atol=1e-9)
    assert np.allclose(np.linalg.norm(heart3.sheet, axis=1), 1.0, atol=1e-9)
    assert np.abs(np.einsum("ij,ij->i", heart3.fiber, heart3.sheet)).max() < 1e-9


def test_helix_angles_follow_the_rule_in_the_free_walls(heart3) -> None:
    """In its own frame each free-wall fibre has θ = (θ_epi − θ_endo) φ + θ_endo."""
    info = heart3.info
    free_wall = np.isin(heart3.region, [Region.LV_FREE_WALL, Region.RV_FREE_WALL])
    assert free_wall.sum() > 1000
    expected = (info["theta_epi"] - info["theta_endo"]) * heart3.phi + info["theta_endo"]
    wrapped = (expected + 90.0) % 180.0 - 90.0
    diff = (heart3.helix_angle() - wrapped + 90.0) % 180.0 - 90.0
    assert np.abs(diff[free_wall]).max() < 1e-6
    assert -90 <= info["theta_epi"] <= -60 and 80 <= info["theta_endo"] - info["theta_epi"] <= 120


def test_septal_fibres_rotate_from_lv_to_rv(undeformed3) -> None:
    """Across the septum (LV cavity → RV cavity along +x at y ≈ 0), the helix angle in the LV's
    frame (ê_t = +x, ê_c = ê_z × ê_x = +y) turns from θ_endo to θ_epi, monotonically."""
    x, dp = undeformed3.positions, undeformed3.dp
    info = undeformed3.info
    for z_site in (-22.5, -10.5, 1.5):
        ray = (np.abs(x[:, 1] - dp / 2) < 1e-6) & (np.abs(x[:, 2] - z_site) < 1e-6)
        ray &= (undeformed3.region == Region.SEPTUM) & (x[:, 0] > 0)
        order = np.argsort(x[ray, 0])
        f = undeformed3.fiber[ray][order]
        # Axial fibres: angles live modulo 180°; unwrap along the ray before comparing.
        angle = np.rad2deg(np.unwrap(2.0 * np.arctan2(f[:, 2], f[:, 1])) / 2.0)
        assert len(angle) >= 3
        assert abs(_mod180(angle[0] - info["theta_endo"])) < 10.0, angle
        assert abs(_mod180(angle[-1] - info["theta_epi"])) < 10.0, angle
        assert np.all(np.diff(angle) < 1.0), angle


def _mod180(a: float) -> float:
    return float((a + 90.0) % 180.0 - 90.0)


@pytest.fixture(scope="module")
def tube(tmp_path_factory) -> Heart:
    path = capped_tube(tmp_path_factory.mktemp("tube") / "tube.stl", 18.0, 30.0, 90.0)
    return Heart.from_surface(path, 2.0, 0, theta_epi=-60.0, theta_endo=60.0)


@pytest.mark.parametrize(("flag", "target"), [(SurfaceFlag.EPI, -60.0), (SurfaceFlag.ENDO, 60.0)])
def test_measured_helix_angle_on_a_thick_tube(
    tube: Heart, flag: SurfaceFlag, target: float
) -> None:
    """Helix angle measured in the tube's exact cylindrical frame, away from the caps: within
    10° of θ_epi on the outer surface and θ_endo on the inner one (measured: docs/geometry.md)."""
    assert np.allclose(np.abs(tube.long_axis), [0, 0, 1], atol=1e-3)  # principal axis found
    e_theta, e_z, _ = radial_frame(tube.positions)
    measured = helix_angle(tube.fiber, e_theta, e_z)
    mid = (np.abs(tube.positions[:, 2]) < 20.0) & ((tube.surface & flag) != 0)
    assert mid.sum() > 500
    error = np.abs((measured[mid] - target + 90.0) % 180.0 - 90.0)
    assert error.max() < 10.0, np.percentile(error, [50, 95, 100])


def test_lattice_gradient_is_exact_for_linear_fields() -> None:
    g = np.arange(-3, 4)
    index = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    lookup = np.arange(len(index)).reshape(7, 7, 7)
    lattice = Lattice(1.5, index, lookup, np.array([-3, -3, -3]))
    slope = np.array([0.3, -1.2, 2.0])
    grad = lattice_gradient(lattice, lattice.positions @ slope + 4.0)
    assert np.allclose(grad, slope, atol=1e-12)  # boundary particles included (one-sided)

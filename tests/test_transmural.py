"""Transmural coordinate φ: the analytic spherical shell, and on generated hearts."""

from __future__ import annotations

import numpy as np

from mech2ep.geometry import Heart, SurfaceFlag
from mech2ep.geometry.labels import ENDO_FLAGS
from mech2ep.geometry.particles import has_flag
from shapes import spherical_shell

R_IN, R_OUT = 15.0, 35.0


def _shell_error(path, dp: float) -> float:
    heart = Heart.from_surface(path, dp, 0)
    r = np.linalg.norm(heart.positions, axis=1)
    exact = (1 / R_IN - 1 / r) / (1 / R_IN - 1 / R_OUT)  # harmonic in a spherical shell
    free = heart.surface == 0
    return float(np.sqrt(np.mean((heart.phi - exact)[free] ** 2)))


def test_phi_converges_to_the_spherical_shell_solution(tmp_path) -> None:
    """φ = (1/r_i − 1/r)/(1/r_i − 1/r_o) between concentric spheres.

    The Dirichlet values sit on the staircase of boundary particles, up to one spacing from
    the true surface, so the error is first order in dp (the measured errors and orders are in
    docs/geometry.md). Tolerance: order > 0.6, RMS at 2 mm < 0.035.
    """
    path = spherical_shell(tmp_path / "shell.stl", R_IN, R_OUT)
    dps = np.array([4.0, 2.83, 2.0])
    errors = np.array([_shell_error(path, dp) for dp in dps])
    order = np.polyfit(np.log(dps), np.log(errors), 1)[0]
    assert order > 0.6, (errors, order)
    assert errors[-1] < 0.035, errors


def test_phi_is_zero_at_endocardium_one_at_epicardium(heart3) -> None:
    assert heart3.phi.min() >= 0.0 and heart3.phi.max() <= 1.0
    endo = has_flag(heart3.surface, ENDO_FLAGS)
    epi = has_flag(heart3.surface, SurfaceFlag.EPI)
    assert endo.sum() > 100 and epi.sum() > 100
    assert np.all(heart3.phi[endo & ~epi] == 0.0)
    assert np.all(heart3.phi[epi & ~endo] == 1.0)


def test_phi_increases_across_the_lv_free_wall(undeformed3) -> None:
    """On the undeformed template, along rays from the LV axis outward through the free wall
    (the −x side, away from the RV), φ increases strictly from 0 to 1."""
    x = undeformed3.positions
    dp = undeformed3.dp
    checked = 0
    for z0 in (-30.0, -15.0, 0.0):
        z_site = (np.round(z0 / dp - 0.5) + 0.5) * dp  # lattice sites sit at (k + ½) dp
        ray = (np.abs(x[:, 1] - dp / 2) < 1e-6) & (np.abs(x[:, 2] - z_site) < 1e-6) & (x[:, 0] < 0)
        order = np.argsort(-x[ray, 0])  # from the cavity outward
        phi = undeformed3.phi[ray][order]
        assert len(phi) >= 3
        assert phi[0] == 0.0 and phi[-1] == 1.0
        assert np.all(np.diff(phi) > 0), phi
        checked += 1
    assert checked == 3

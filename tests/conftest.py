"""Shared fixtures: hearts are built once per session at coarse spacings (dp ≥ 3 mm)."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


@pytest.fixture(scope="session")
def heart3():
    """Template 1, seed 0, dp = 3 mm: a deformed heart."""
    from mech2ep.geometry import make_heart

    return make_heart(1, seed=0, dp=3.0)


@pytest.fixture(scope="session")
def undeformed3():
    """Template 1 without deformation (σ_deform = 0), dp = 3 mm: the template's exact shape."""
    from mech2ep.geometry import make_heart

    return make_heart(1, seed=0, dp=3.0, sigma_deform=0.0)

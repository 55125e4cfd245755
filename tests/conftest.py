"""Shared fixtures: hearts are built once per session at coarse spacings (dp ≥ 3 mm)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
# Under pytest-xdist (make test: one process per core) each process computes on one thread, so
# that PyTorch's and BLAS's thread pools do not oversubscribe the cores; subprocesses inherit it.
if "PYTEST_XDIST_WORKER" in os.environ:
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(name, "1")
# Compiled Warp kernels stay inside the checkout (tests write nowhere else).
os.environ.setdefault(
    "WARP_CACHE_PATH", str(Path(__file__).resolve().parents[1] / ".cache" / "warp")
)


def warp_devices() -> list[str]:
    """Every Warp device here, for tests that run a kernel on each (CPU always, CUDA if lent)."""
    from mech2ep.sim._warp import available_devices

    return available_devices()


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


@pytest.fixture(scope="module")
def wave_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A dataset directory of 3 tiny wave stores (6³ points, 8 frames: 3 windows each), for
    training tests."""
    from waves import write_wave_store

    root = tmp_path_factory.mktemp("waves")
    for i in range(3):
        write_wave_store(root / "sims" / f"{i:05d}.zarr", seed=i, side=6, frames=8)
    return root


@pytest.fixture
def no_cluster(monkeypatch: pytest.MonkeyPatch) -> list[tuple[object, ...]]:
    """Dataset builds that would start a Dask client (and its LocalCluster) fail instead; the
    list records each attempt, so a test asserts it stayed empty."""
    from mech2ep.data import build

    calls: list[tuple[object, ...]] = []

    def refuse(*args: object) -> None:
        calls.append(args)
        raise AssertionError("a Dask client or cluster was started")

    monkeypatch.setattr(build, "dask_client", refuse)
    return calls

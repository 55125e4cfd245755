"""The refactoring guard: a fixed simulation, training run and prediction give the recorded
fingerprints (``tests/golden.py``): byte for byte on the machine kind that recorded them,
to a tolerance elsewhere (compiled kernels and BLAS may round differently on another CPU)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from golden import GOLDEN, compute, machine

RECORDED = json.loads(GOLDEN.read_text())
ARRAYS = [k for k, v in RECORDED.items() if isinstance(v, dict)]


@pytest.fixture(scope="module")
def fresh(tmp_path_factory: pytest.TempPathFactory) -> dict:
    return compute(tmp_path_factory.mktemp("golden"))


@pytest.mark.parametrize("name", ARRAYS)
def test_fingerprint_unchanged(fresh: dict, name: str) -> None:
    want, got = RECORDED[name], fresh[name]
    assert (got["shape"], got["dtype"]) == (want["shape"], want["dtype"])
    if fresh["machine"] == RECORDED["machine"]:
        assert got["sha256"] == want["sha256"], f"{name} changed on {machine()}"
    else:  # another CPU: the values to float32 rounding accumulated over the run
        np.testing.assert_allclose(got["sample"], want["sample"], rtol=1e-3, atol=1e-3)
        np.testing.assert_allclose(
            [got["mean"], got["mean_abs"]], [want["mean"], want["mean_abs"]], rtol=1e-3, atol=1e-5
        )


def test_golden_file_is_complete() -> None:
    """Every part of the guard was recorded: the store's arrays, the losses, the prediction."""
    assert set(ARRAYS) >= {
        "frames/time",
        "frames/voltage",
        "frames/positions",
        "train_loss",
        "val_mae",
        "prediction",
    }
    assert Path(GOLDEN).stat().st_size > 0

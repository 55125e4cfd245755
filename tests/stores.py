"""A small synthetic simulation store with known positions and voltage, for output tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mech2ep.data import StoreWriter

#: Lattice points per axis, spacing (mm), frames and interval between frames (ms).
SIDE, DP, FRAMES, DT = 6, 2.0, 4, 10.0
CONFIG = {"ep": {"model": "AP", "protocol": "S1S2"}, "mechanics": {"material": "HO"}}


def lattice() -> NDArray[np.float64]:
    """(SIDE³, 3) reference positions of a cubic lattice, mm."""
    axis = DP * np.arange(SIDE)
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)


def displacement(k: int) -> NDArray[np.float64]:
    """(N, 3) displacement of frame k from the reference, mm: a shear growing with k."""
    x = lattice()
    size = DP * SIDE
    return 0.1 * k * np.stack([x[:, 2], 0.5 * x[:, 1], -x[:, 0]], axis=1) / size


def voltage(k: int) -> NDArray[np.float64]:
    """(N,) normalised voltage of frame k: a ramp along x that moves with k."""
    x = lattice()
    return np.clip(x[:, 0] / (DP * SIDE) + 0.25 * k - 0.3, 0.0, 1.0)


def write_store(
    path: Path, *, with_positions: bool = True, frames: int = FRAMES, dt: float = DT
) -> Path:
    """Write the synthetic store (frame k at time k·dt ms) and return its path."""
    x = lattice()
    n = len(x)
    reference = {
        "positions": x,
        "fiber": np.tile([0.0, 0.6, 0.8], (n, 1)),
        "sheet": np.tile([1.0, 0.0, 0.0], (n, 1)),
        "scar": x[:, 0] < 0.5 * DP,
        "region": (np.arange(n) % 4).astype(np.uint8),
    }
    attrs = {"config": CONFIG, "seed": 0}
    with StoreWriter(path, reference, frames, attrs, with_positions=with_positions) as writer:
        for k in range(frames):
            positions = x + displacement(k) if with_positions else None
            writer.frame(k, dt * k, voltage(k), positions)
    return path

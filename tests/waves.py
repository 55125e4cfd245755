"""Synthetic stores whose motion encodes the voltage, so a network can learn it (nn tests)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mech2ep.data import StoreWriter

DP = 2.0  # mm


def write_wave_store(path: Path, seed: int, *, side: int = 8, frames: int = 10) -> Path:
    """A planar wave front crossing a cubic lattice; each point moves 0.4 mm along z times its
    voltage (so frame-to-frame displacements sum to the voltage change), plus a seeded rigid
    offset. Store attrs carry ``dp_mm`` like simulated stores."""
    rng = np.random.default_rng(seed)
    axis = DP * np.arange(side)
    x = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    x = x + rng.uniform(-20, 20, size=3)
    n = len(x)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    s = (x - x.mean(axis=0)) @ direction
    speed = rng.uniform(1.0, 2.0) * DP
    start = s.min() - 2 * DP
    reference = {
        "positions": x,
        "fiber": np.tile([1.0, 0.0, 0.0], (n, 1)),
        "sheet": np.tile([0.0, 1.0, 0.0], (n, 1)),
        "scar": np.zeros(n, dtype=bool),
        "region": np.zeros(n, dtype=np.uint8),
    }
    attrs = {"config": {"synthetic": "wave"}, "seed": seed, "dp_mm": DP}
    with StoreWriter(path, reference, frames, attrs, with_positions=True) as writer:
        for k in range(frames):
            v = 1.0 / (1.0 + np.exp(-(start + speed * k - s) / DP))
            writer.frame(k, 10.0 * k, v, x + 0.4 * v[:, None] * np.array([0.0, 0.0, 1.0]))
    return path

"""Run one simulation of a heart and write its store (the EP half of ``mech2ep simulate``)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mech2ep.data.store import StoreWriter
from mech2ep.geometry import Heart
from mech2ep.sim.ep import EPConfig, EPSimulation

Progress = Callable[[float, float], None]


def simulate_ep_to_store(
    heart: Heart,
    config: EPConfig,
    out: str | Path,
    *,
    overwrite: bool = False,
    progress: Progress | None = None,
    extra_attrs: dict[str, Any] | None = None,
    device: str = "auto",
) -> Path:
    """Electrophysiology only: voltage frames every ``dt_save`` ms into a new store.

    The store is complete or absent: it is written under a temporary name and renamed at the
    end; an error or interrupt removes the temporary store. ``progress(t, duration)`` is
    called at every saved frame. ``device``: "numpy" (the float64 NumPy/SciPy path), a Warp
    device ("cpu", "cuda", "cuda:N"), or "auto": CUDA when present, else "numpy" — on one
    CPU core the SciPy path takes 2.2 ms per step on 20k particles and Warp's CPU backend
    3.9 ms (benchmarks/ep_step.py).
    """
    from mech2ep import __version__

    started = time.perf_counter()
    args = (heart.positions, heart.volume, heart.fiber, heart.dp, config)
    if device == "auto":
        from mech2ep.sim._warp import resolve_device

        device = resolve_device("auto")
        device = device if device.startswith("cuda") else "numpy"
    if device == "numpy":
        sim: Any = EPSimulation(*args)
        backend = "numpy"
    else:
        from mech2ep.sim._warp import resolve_device
        from mech2ep.sim.ep_warp import WarpEPSimulation

        backend = resolve_device(device)
        sim = WarpEPSimulation(*args, device=backend)
    het = sim.het
    n_frames = math.floor(config.duration / config.dt_save + 1e-9) + 1
    reference = {
        "positions": heart.positions,
        "fiber": heart.fiber,
        "sheet": heart.sheet,
        "scar": het.scar,
        "region": heart.region,
    }
    attrs = {
        "config": {"ep": config.__dict__, "mechanics": None},
        "seed": config.seed,
        "version": __version__,
        "heart": heart.info,
        "heterogeneity": het.provenance(),
        "dt_ms": sim.dt,
        "backend": backend,
        **(extra_attrs or {}),
    }
    with StoreWriter(out, reference, n_frames, attrs, overwrite=overwrite) as writer:

        def record(t: float, v: np.ndarray) -> None:
            writer.frame(round(t / config.dt_save), t, v)
            if progress is not None:
                progress(t, config.duration)

        result = sim.run([record])
        return writer.finish(
            restarts=result.restarts,
            steps=result.steps,
            stimuli=result.protocol,
            simulation_wall_s=round(time.perf_counter() - started, 3),
        )

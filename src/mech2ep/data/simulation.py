"""Run one simulation of a heart and write its store (``mech2ep simulate``).

The store is complete or absent: it is written under a temporary name and renamed at the end;
an error, an interrupt, a mechanics failure or the wall-time limit removes the temporary
store, and an existing store is replaced only when asked to and only once the new one is
complete.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mech2ep.data.store import StoreWriter
from mech2ep.errors import Mech2epError
from mech2ep.sim.config import SimulationConfig
from mech2ep.sim.ep import EPConfig, EPSimulation
from mech2ep.sim.schedule import FrameSchedule

if TYPE_CHECKING:
    from mech2ep.geometry.heart import Heart

Progress = Callable[[float, float], None]


def backends(device: str) -> tuple[str, str]:
    """(EP backend, mechanics backend) for a ``--device`` value.

    "auto": CUDA for both when present; else the SciPy EP path (2.2 ms per step on 20k
    particles vs 3.9 ms for Warp's CPU backend, benchmarks/ep_step.py) and the Warp CPU solid.
    "numpy": the float64 reference paths for both; "cpu", "cuda", "cuda:N": Warp for both.
    """
    from mech2ep.sim._warp import resolve_device

    if device == "numpy":
        return "numpy", "numpy"
    if device == "auto":
        resolved = resolve_device("auto")
        return ("numpy", "cpu") if not resolved.startswith("cuda") else (resolved, resolved)
    resolved = resolve_device(device)
    return resolved, resolved


def build_heart(config: SimulationConfig) -> Heart:
    """The configuration's heart: loaded from ``geometry.heart`` or generated from the seed."""
    from mech2ep.geometry import load_heart, make_heart

    g = config.geometry
    if g.heart is not None:
        return load_heart(g.heart)
    return make_heart(
        g.template,
        config.seed,
        g.dp,
        n_deform=g.n_deform,
        sigma_deform=g.sigma_deform,
        theta_epi=g.theta_epi,
        theta_endo=g.theta_endo,
    )


def simulate_to_store(
    heart: Heart,
    config: SimulationConfig,
    out: str | Path,
    *,
    overwrite: bool = False,
    progress: Progress | None = None,
    extra_attrs: dict[str, Any] | None = None,
) -> Path:
    """Electrophysiology (and mechanics unless disabled) into a new store at ``out``.

    Frames every ``dt_save`` ms: ``frames/voltage`` and, with mechanics,
    ``frames/positions``. ``progress(t, duration)`` is called at every frame.
    """
    from mech2ep import __version__

    started = time.perf_counter()
    ep_config = config.ep_config()
    solid_config = config.solid_config()
    ep_backend, mech_backend = backends(config.device)
    sim = _ep_simulation(heart, ep_config, ep_backend)
    observers: list[Any] = []
    mech = None
    if solid_config is not None:
        from mech2ep.sim.electromechanics import MechanicsObserver, heart_solid

        solid = heart_solid(heart, solid_config, sim.het.scar, device=mech_backend)
        mech = MechanicsObserver(solid)
        observers.append(mech)
    schedule = FrameSchedule(ep_config.duration, ep_config.dt_save, sim.dt)
    reference = {
        "positions": heart.positions,
        "fiber": heart.fiber,
        "sheet": heart.sheet,
        "scar": sim.het.scar,
        "region": heart.region,
    }
    attrs = {
        "config": config.model_dump(mode="json"),
        "seed": config.seed,
        "version": __version__,
        "heart": heart.info,
        "particles": heart.n_particles,
        "dp_mm": heart.dp,
        "heterogeneity": sim.het.provenance(),
        "dt_ms": sim.dt,
        "backend": {"ep": ep_backend, "mechanics": mech_backend if mech else None},
        **(extra_attrs or {}),
    }
    limit = config.max_wall
    with StoreWriter(
        out,
        reference,
        schedule.n_frames,
        attrs,
        with_positions=mech is not None,
        overwrite=overwrite,
    ) as writer:

        def record(t: float, v: np.ndarray) -> None:
            if limit is not None and time.perf_counter() - started > limit:
                raise Mech2epError(
                    f"--max-wall {limit:g} s reached at t = {t:.0f} of {ep_config.duration:g}"
                    " ms; stopped, no store written"
                )
            positions = mech.positions() if mech is not None else None
            index = round(t / ep_config.dt_save)
            writer.frame(index, schedule.frame_time(index), v, positions)
            if progress is not None:
                progress(t, ep_config.duration)

        observers.append(record)
        result = sim.run(observers)
        wall = time.perf_counter() - started
        return writer.finish(
            restarts=result.restarts,
            steps=result.steps,
            stimuli=result.protocol,
            simulation_wall_s=round(wall, 3),
            **(mech.summary() if mech is not None else {}),
        )


def _ep_simulation(heart: Heart, config: EPConfig, backend: str) -> Any:
    args = (heart.positions, heart.volume, heart.fiber, heart.dp, config)
    if backend == "numpy":
        return EPSimulation(*args)
    from mech2ep.sim.ep_warp import WarpEPSimulation

    return WarpEPSimulation(*args, device=backend)

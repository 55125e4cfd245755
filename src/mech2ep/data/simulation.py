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

from mech2ep.data.store import StoreWriter
from mech2ep.sim.config import SimulationConfig

if TYPE_CHECKING:
    from mech2ep.geometry.heart import Heart

Progress = Callable[[float, float], None]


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
    from mech2ep.sim.coupled import CoupledSimulation, Frame

    started = time.perf_counter()
    sim = CoupledSimulation(heart, config)
    ep = sim.ep
    with_positions = sim.solid is not None
    reference = {
        "positions": heart.positions,
        "fiber": heart.fiber,
        "sheet": heart.sheet,
        "scar": ep.het.scar,
        "region": heart.region,
    }
    attrs = {
        "config": config.model_dump(mode="json"),
        "seed": config.seed,
        "version": __version__,
        "heart": heart.info,
        "particles": heart.n_particles,
        "dp_mm": heart.dp,
        "heterogeneity": ep.het.provenance(),
        "dt_ms": ep.dt,
        "diffusivity": {  # as simulated: the config's, or calibrated (config calibrate_cv)
            "d_iso": ep.diffusivity[0],
            "d_ratio": ep.diffusivity[1],
            "calibrated": config.electrophysiology.calibrate_cv,
            "cv_fraction": config.electrophysiology.cv_fraction,
        },
        "backend": {
            "ep": sim.ep_backend,
            "mechanics": sim.mechanics_backend if with_positions else None,
        },
        **(extra_attrs or {}),
    }
    duration = sim.ep_config.duration
    with StoreWriter(
        out,
        reference,
        sim.schedule.n_frames,
        attrs,
        with_positions=with_positions,
        overwrite=overwrite,
    ) as writer:

        def record(frame: Frame) -> None:
            writer.frame(frame.index, frame.time, frame.voltage, frame.positions)
            if progress is not None:
                progress(frame.time, duration)

        result = sim.run([record])
        wall = time.perf_counter() - started
        return writer.finish(
            restarts=result.restarts,
            steps=result.steps,
            stimuli=result.protocol,
            simulation_wall_s=round(wall, 3),
            **(result.mechanics or {}),
        )

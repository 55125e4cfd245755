"""Run one simulation of a heart and write its store (``mech2ep simulate``, a build's task).

Any simulator (:mod:`mech2ep.data.simulator`: SPH or FEM) runs through the same
path: it prepares the run, the store is opened with the run's reference arrays and the
schema's attributes (:mod:`mech2ep.data.schema`: its scenario, configuration and
provenance), every saved frame is written as it comes, and the run's summary completes the
attributes. The store is complete or absent: it is written under a temporary name and
renamed at the end; an error, an interrupt, a failed run or the wall-time limit removes the
temporary store, and an existing store is replaced only when asked to and only once the new
one is complete.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from numpy.typing import NDArray

from mech2ep.data.schema import simulation_attrs
from mech2ep.data.simulator import Simulator, simulator_for
from mech2ep.data.store import StoreWriter

#: ``progress(t, duration)``: simulated time so far and in all, ms; called at every frame.
Progress = Callable[[float, float], None]


def build_heart(config: Any, simulator: Simulator | None = None) -> Any:
    """The heart (or mesh) a configuration runs on: read from its file or generated.

    ``simulator`` left out: the one whose configuration ``config`` is.
    """
    return (simulator or simulator_for(config)).body(config)


def simulate_to_store(
    heart: Any,
    config: Any,
    out: str | Path,
    *,
    overwrite: bool = False,
    progress: Progress | None = None,
    extra_attrs: dict[str, Any] | None = None,
    simulator: Simulator | None = None,
) -> Path:
    """Simulate ``config`` on ``heart`` into a new store at ``out``; its path.

    Frames every ``dt_save`` ms: ``frames/voltage`` and, with mechanics,
    ``frames/positions``. ``progress(t, duration)`` is called at every frame.
    ``simulator`` left out: the one whose configuration ``config`` is.
    """
    sim = simulator or simulator_for(config)
    started = time.perf_counter()
    run = sim.prepare(heart, config)
    scenario = sim.describe(config)
    attrs = simulation_attrs(sim.name, scenario, sim.dump(config), scenario.seed, run.provenance())
    attrs.update(extra_attrs or {})
    duration = run.duration
    with StoreWriter(
        out,
        dict(run.reference),
        run.n_frames,
        attrs,
        with_positions=run.with_positions,
        overwrite=overwrite,
    ) as writer:

        def record(
            index: int, t: float, voltage: NDArray[Any], positions: NDArray[Any] | None
        ) -> None:
            writer.frame(index, t, voltage, positions)
            if progress is not None:
                progress(t, duration)

        summary = run.run(record)
        wall = time.perf_counter() - started
        return writer.finish(**summary, simulation_wall_s=round(wall, 3))

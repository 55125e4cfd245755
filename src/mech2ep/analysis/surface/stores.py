"""Surface pictures of a simulation store: its particle mesh, displacement arrows on the
surface, one frame in the three views."""

from __future__ import annotations

from pathlib import Path
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mech2ep.analysis.frames import ARROW_SEED, arrow_scale, arrow_subsample, store_spacing
from mech2ep.analysis.particle_mesh import ParticleMesh, build_particle_mesh
from mech2ep.analysis.scene import check_png_path
from mech2ep.analysis.surface.grid import SurfaceFrame, render_heart_grid
from mech2ep.data.store import SimulationStore
from mech2ep.errors import Mech2epError

__all__ = ["SURFACE_ARROWS", "mesh_for_store", "render_store_frame", "surface_arrows"]


#: Displacement arrows on the surface: at most this many surface particles carry one (a
#: seeded subsample, :func:`~mech2ep.analysis.frames.arrow_subsample`), drawn in
#: :data:`~mech2ep.analysis.surface.panels.SURFACE_ARROW_COLOUR`.
SURFACE_ARROWS: Final = 300


def mesh_for_store(store: SimulationStore) -> ParticleMesh:
    """The particle mesh of a store's reference positions, at its spacing
    (:func:`~mech2ep.analysis.frames.store_spacing`)."""
    return build_particle_mesh(store.reference("positions"), store_spacing(store))


def surface_arrows(
    mesh: ParticleMesh,
    positions: ArrayLike,
    previous: ArrayLike,
    *,
    largest: float | None = None,
    n_max: int = SURFACE_ARROWS,
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """A frame's displacement arrows on the surface: (starts, vectors (M, 3)), mm.

    The motion since ``previous`` ((N, 3) mm, e.g. the previous saved frame) at a seeded
    subsample of at most ``n_max`` surface particles that move
    (:func:`~mech2ep.analysis.frames.arrow_subsample`: the same particles in every frame),
    scaled as in the particle picture: the largest motion (``largest`` mm; default this
    frame's) is :data:`~mech2ep.analysis.frames.ARROW_SPACINGS` particle spacings long.
    """
    x = mesh.check_positions(positions)
    step = x - mesh.check_positions(previous)
    on_surface = np.zeros(mesh.n_points, dtype=bool)
    on_surface[mesh.surface_ids] = True
    chosen = arrow_subsample(step, on_surface, n_max, ARROW_SEED)
    biggest = float(np.linalg.norm(step, axis=1).max(initial=0.0)) if largest is None else largest
    scale = arrow_scale(mesh.dp, biggest)
    return x[chosen], (scale * step[chosen]).astype(np.float32)


def render_store_frame(
    store: SimulationStore,
    frame: int,
    png: str | Path,
    *,
    view_size: tuple[int, int] = (360, 360),
    arrows: bool = False,
) -> Path:
    """One frame of a simulation store, true voltage on the lit surface, in the three views.

    ``frame`` may count from the end (negative); unrecorded values are refused. ``arrows``:
    the motion since the previous saved frame (frame 0: since the reference) as arrows on a
    seeded subsample of the surface, over the two outer views (:func:`surface_arrows`).
    """
    path = check_png_path(png)
    n_frames = len(store.time)
    if not -n_frames <= frame < n_frames:
        raise Mech2epError(f"frame {frame}: the store has frames 0..{n_frames - 1}")
    index = frame % n_frames
    reference = store.reference("positions")
    positions = store.positions(index) if store.has_positions else reference
    mesh = mesh_for_store(store)
    motion = None
    if arrows:
        previous = store.positions(index - 1) if store.has_positions and index else reference
        motion = surface_arrows(mesh, positions, previous)
    voltage = np.asarray(store.voltage(index), np.float32)
    shown = SurfaceFrame(float(store.time[index]), positions, truth=voltage, arrows=motion)
    return render_heart_grid(
        mesh,
        [shown],
        path,
        reference=reference,
        view_size=view_size,
        title=f"{Path(str(store.where)).name}: frame {index} of {n_frames}",
    )

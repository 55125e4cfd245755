"""Grids of voltage frames: rows = frames, columns = truth | prediction | |difference|.

:func:`render_heart_grid` checks the frames, renders their panels (:mod:`.panels`) and lays
them out (:mod:`.layout`) into a PNG; :func:`render_comparison` does so at a few predicted
frames of a motion, with the MAE per frame below.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mech2ep.analysis.particle_mesh import ParticleMesh, build_particle_mesh
from mech2ep.analysis.scene import check_png_path, check_window_size, write_atomically
from mech2ep.analysis.surface.colours import scale_of
from mech2ep.analysis.surface.layout import Grid, Layout, layout_figure, png_bytes
from mech2ep.analysis.surface.panels import VIEW_SIZE, Panel, render_panels
from mech2ep.errors import Mech2epError

__all__ = [
    "SurfaceFrame",
    "check_frames",
    "checked_values",
    "columns_of",
    "comparison_inputs",
    "frames_layout",
    "render_comparison",
    "render_heart_grid",
    "row_caption",
    "spread_frames",
    "values_of",
]


@dataclass(frozen=True)
class SurfaceFrame:
    """One row of the grid: a frame's positions and the fields drawn on them.

    Attributes
    ----------
    time : ms
    positions : (N, 3) particle positions of the frame, mm
    truth : (N,) true normalised voltage, or None
    prediction : (N,) predicted normalised voltage, or None
    arrows : (starts (M, 3), vectors (M, 3)), mm: arrows drawn over the two outer views of
        the row's panels where they face the camera (:func:`~.stores.surface_arrows`), or None
    """

    time: float
    positions: NDArray[np.float32]
    truth: NDArray[np.float32] | None = None
    prediction: NDArray[np.float32] | None = None
    arrows: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None

    @property
    def mae(self) -> float | None:
        """Mean absolute error of the prediction against the truth (None without both)."""
        if self.truth is None or self.prediction is None:
            return None
        diff = np.abs(self.prediction.astype(np.float64) - self.truth.astype(np.float64))
        return float(diff.mean())


def checked_values(
    values: ArrayLike | None, n: int, what: str, time: float
) -> NDArray[np.float32] | None:
    """(N,) finite float32 values, or a one-line error; None stays None."""
    if values is None:
        return None
    v = np.asarray(values, dtype=np.float32)
    if v.shape != (n,):
        raise Mech2epError(
            f"{what} at {time:g} ms has shape {v.shape}: give one value per particle ({n},)"
        )
    if not np.isfinite(v).all():
        bad = int((~np.isfinite(v)).sum())
        raise Mech2epError(
            f"{what} at {time:g} ms holds {bad} NaN or infinite values: draw only frames with "
            "a value at every particle"
        )
    return v


def check_frames(mesh: ParticleMesh, frames: Sequence[SurfaceFrame]) -> list[SurfaceFrame]:
    if not frames:
        raise Mech2epError("no frames to draw")
    checked = []
    for frame in frames:
        x = mesh.check_positions(frame.positions)
        truth = checked_values(frame.truth, mesh.n_points, "the true voltage", frame.time)
        pred = checked_values(frame.prediction, mesh.n_points, "the predicted voltage", frame.time)
        checked.append(SurfaceFrame(float(frame.time), x, truth, pred, frame.arrows))
    kinds = {(f.truth is not None, f.prediction is not None) for f in checked}
    if len(kinds) != 1 or kinds == {(False, False)}:
        raise Mech2epError(
            "every frame needs the same fields: truth, prediction or both, in each frame"
        )
    return checked


def columns_of(frame: SurfaceFrame) -> list[tuple[str, str]]:
    """(title, kind) of the grid's columns; kind: "truth", "prediction" or "difference"."""
    if frame.truth is not None and frame.prediction is not None:
        return [("true", "truth"), ("predicted", "prediction"), ("|difference|", "difference")]
    if frame.prediction is not None:
        return [("predicted", "prediction")]
    return [("voltage", "truth")]


def values_of(frame: SurfaceFrame, kind: str) -> NDArray[np.float32]:
    if kind == "difference":
        assert frame.truth is not None and frame.prediction is not None
        return np.abs(frame.prediction - frame.truth)
    values = frame.truth if kind == "truth" else frame.prediction
    assert values is not None
    return values


def render_heart_grid(
    mesh: ParticleMesh,
    frames: Sequence[SurfaceFrame],
    png: str | Path,
    *,
    reference: ArrayLike,
    view_size: tuple[int, int] = VIEW_SIZE,
    title: str = "",
    mae_curve: tuple[ArrayLike, ArrayLike] | None = None,
) -> Path:
    """Draw frames × (truth | prediction | |difference|) lit surface panels to a PNG.

    Parameters
    ----------
    mesh : the particles' mesh (:func:`~mech2ep.analysis.particle_mesh.build_particle_mesh`)
    frames : the rows; every frame gives the same fields: truth and prediction (three
        columns), prediction only or truth only (one column); values must be finite
    png : output file; must end in ``.png``; replaced atomically
    reference : (N, 3) reference particle positions, mm (where the long-axis cut is made)
    view_size : (width, height) of one of the three views of a panel, pixels
    title : a line above the grid (e.g. the store and its ionic model)
    mae_curve : (time (T,) ms, MAE (T,)) drawn below the grid (NaN: no prediction)

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    Mech2epError
        For a name not ending in ``.png``, positions or values of another length than the
        mesh's particles, NaN values, or frames with different fields.
    """
    path = check_png_path(png)
    width, height = check_window_size(view_size)
    ref = mesh.check_positions(reference)
    shown = check_frames(mesh, frames)
    columns = columns_of(shown[0])
    panels = [
        Panel(frame.positions, values_of(frame, kind), scale_of(kind), arrows=frame.arrows)
        for frame in shown
        for _, kind in columns
    ]
    image, _ = render_panels(
        mesh,
        panels,
        len(columns),
        reference=ref,
        view_size=(width, height),
        fit=[f.positions for f in shown],
    )
    write_atomically(path, _layout(image, shown, columns, (width, height), title, mae_curve))
    return path


def _layout(
    image: NDArray[np.uint8],
    frames: Sequence[SurfaceFrame],
    columns: Sequence[tuple[str, str]],
    view_size: tuple[int, int],
    title: str,
    mae_curve: tuple[ArrayLike, ArrayLike] | None,
) -> bytes:
    """The rendered views with captions, colour bars and the MAE curve, as PNG bytes."""
    return png_bytes(frames_layout(image, frames, columns, view_size, title, mae_curve))


def row_caption(frame: SurfaceFrame) -> str:
    """Time (ms) and, with truth and prediction, the MAE of a row."""
    caption = f"t = {frame.time:g} ms"
    if frame.mae is not None:
        caption += f"\nMAE {frame.mae:.3f}"
    return caption


def frames_layout(
    image: NDArray[np.uint8],
    frames: Sequence[SurfaceFrame],
    columns: Sequence[tuple[str, str]],
    view_size: tuple[int, int],
    title: str,
    mae_curve: tuple[ArrayLike, ArrayLike] | None,
) -> Layout:
    """The grid of voltage frames laid out: time and MAE per row, the voltage's bar (and the
    difference's), the MAE curve with the frames shown marked."""
    scales = list(dict.fromkeys(scale_of(kind) for _, kind in columns))
    return layout_figure(
        image,
        Grid([row_caption(f) for f in frames], [name for name, _ in columns], view_size),
        scales,
        title,
        None if mae_curve is None else (mae_curve, [f.time for f in frames]),
    )


def spread_frames(available: ArrayLike, panels: int) -> NDArray[np.int64]:
    """At most ``panels`` frame numbers spread evenly over ``available`` (first and last)."""
    frames = np.asarray(available, dtype=np.int64)
    if isinstance(panels, bool) or not isinstance(panels, int | np.integer) or panels < 1:
        raise Mech2epError(f"panels = {panels!r}: must be a whole number ≥ 1")
    if len(frames) == 0:
        return frames
    picks = np.linspace(0, len(frames) - 1, min(int(panels), len(frames)))
    return frames[np.unique(np.round(picks).astype(np.int64))]


def comparison_inputs(
    positions: ArrayLike, time: ArrayLike, prediction: ArrayLike, truth: ArrayLike | None
) -> tuple[
    NDArray[np.float32],
    NDArray[np.float64],
    NDArray[np.float32],
    NDArray[np.float32] | None,
    NDArray[np.int64],
]:
    """Positions (T, N, 3) mm, time (T,) ms, prediction and truth (T, N) as arrays, and the
    predicted frames (a value at every particle); one-line errors for shapes that differ
    or no predicted frame."""
    x = np.asarray(positions, dtype=np.float32)
    t = np.asarray(time, dtype=np.float64)
    pred = np.asarray(prediction, dtype=np.float32)
    if x.ndim != 3 or pred.shape != x.shape[:2] or t.shape != x.shape[:1]:
        raise Mech2epError(
            f"positions {x.shape}, prediction {pred.shape}, time {t.shape}: give (T, N, 3) "
            "mm, (T, N) and (T,) ms"
        )
    true = None if truth is None else np.asarray(truth, dtype=np.float32)
    if true is not None and true.shape != pred.shape:
        raise Mech2epError(f"truth {true.shape} and prediction {pred.shape} differ in shape")
    predicted = np.flatnonzero(np.isfinite(pred).all(axis=1))
    if len(predicted) == 0:
        raise Mech2epError("no frame has a prediction at every particle")
    return x, t, pred, true, predicted


def render_comparison(
    reference: ArrayLike,
    positions: ArrayLike,
    time: ArrayLike,
    prediction: ArrayLike,
    png: str | Path,
    *,
    truth: ArrayLike | None = None,
    panels: int = 4,
    dp: float | None = None,
    mesh: ParticleMesh | None = None,
    title: str = "",
    view_size: tuple[int, int] = VIEW_SIZE,
) -> Path:
    """Truth | prediction | |difference| at a few predicted frames, with the MAE per frame.

    Parameters
    ----------
    reference : (N, 3) reference particle positions, mm
    positions : (T, N, 3) positions of every frame, mm
    time : (T,) ms
    prediction : (T, N) predicted voltage; frames with NaN are not predicted and not drawn
    png : output file (``.png``), replaced atomically
    truth : (T, N) true voltage, or None (prediction only, no MAE)
    panels : frames drawn, spread evenly over the predicted ones
    dp : particle spacing, mm (default: measured); ignored with ``mesh``
    mesh : the particles' mesh, if already built
    title : a line above the figure
    view_size : (width, height) of one view, pixels
    """
    path = check_png_path(png)
    x, t, pred, true, predicted = comparison_inputs(positions, time, prediction, truth)
    mesh = mesh if mesh is not None else build_particle_mesh(reference, dp)
    frames = [
        SurfaceFrame(float(t[k]), x[k], None if true is None else true[k], pred[k])
        for k in spread_frames(predicted, panels)
    ]
    curve = None
    if true is not None:
        with np.errstate(invalid="ignore"):
            curve = (t, np.abs(pred.astype(np.float64) - true).mean(axis=1))
    return render_heart_grid(
        mesh,
        frames,
        path,
        reference=reference,
        view_size=view_size,
        title=title,
        mae_curve=curve,
    )

"""Figures of a prediction store: predicted against true voltage, and activation maps.

:func:`render_prediction`: the deformed heart as a lit surface at a few predicted frames
(rows), true | predicted (the store's ``frames/voltage_pred``) | |difference| (columns), each
from two sides and cut along the long axis, and the mean absolute error per frame below
(:mod:`mech2ep.analysis.heart_render`). Without ground truth (foreign motion) only the
prediction is drawn; :func:`write_prediction_video` draws every predicted frame so, truth beside
prediction, as an MP4. :func:`render_activation_maps`: the activation maps of truth and
prediction (the paper's Fig. 4).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep._atomic import atomic_path
from mech2ep.analysis.frames import frame_positions
from mech2ep.analysis.heart_render import (
    VIDEO_VIEW_SIZE,
    VIEW_SIZE,
    mesh_for_store,
    render_comparison,
    write_comparison_video,
)
from mech2ep.analysis.scene import check_png_path
from mech2ep.data.store import SimulationStore, open_store
from mech2ep.errors import Mech2epError
from mech2ep.progress import Progress

__all__ = ["frame_errors", "render_activation_maps", "render_prediction", "write_prediction_video"]


def frame_errors(store: SimulationStore) -> NDArray[np.float64]:
    """(T,) mean absolute error of ``voltage_pred`` against ``voltage`` per frame (NaN where
    there is no prediction or no ground truth)."""
    pred = store.frames_array("voltage_pred").astype(np.float64)
    true = store.voltage().astype(np.float64)
    with np.errstate(invalid="ignore"):
        return np.asarray(np.mean(np.abs(pred - true), axis=1))


def render_prediction(
    store_or_path: str | Path | SimulationStore,
    png: str | Path,
    *,
    panels: int = 4,
    view_size: tuple[int, int] = VIEW_SIZE,
) -> Path:
    """Write the figure of a prediction store (``mech2ep predict`` output) to ``png``.

    Lit surface panels (:func:`~mech2ep.analysis.heart_render.render_comparison`): true |
    predicted | |difference| with the MAE per frame below, or the prediction alone where the
    store has no ground truth.

    Parameters
    ----------
    store_or_path : a store holding ``frames/voltage_pred``
    png : output file (``.png``), replaced atomically
    panels : frames shown, evenly spread over the predicted ones
    view_size : (width, height) of one of a panel's three views, pixels
    """
    path = check_png_path(png)
    store, positions, pred, truth = _prediction_inputs(store_or_path)
    against = "" if truth is None else " against the truth"
    return render_comparison(
        store.reference("positions"),
        positions,
        store.time,
        pred,
        path,
        truth=truth,
        panels=panels,
        mesh=mesh_for_store(store),
        title=f"{_name(store)}: voltage predicted from motion{against}",
        view_size=view_size,
    )


def write_prediction_video(
    store_or_path: str | Path | SimulationStore,
    mp4: str | Path,
    *,
    fps: int = 10,
    frames: int | None = None,
    view_size: tuple[int, int] = VIDEO_VIEW_SIZE,
    progress: Progress | None = None,
) -> Path:
    """The video of a prediction store (``mech2ep predict`` output) on the lit surface.

    Truth beside prediction at each predicted frame
    (:func:`~mech2ep.analysis.heart_render.write_comparison_video`), or the prediction alone
    where the store has no ground truth.

    Parameters
    ----------
    store_or_path : a store holding ``frames/voltage_pred``
    mp4 : output file (``.mp4``); written beside it and renamed when complete
    fps : video frames per second (one predicted frame each)
    frames : at most this many predicted frames, spread evenly; None: every one
    view_size : (width, height) of one of a panel's three views, pixels
    progress : ``progress(done, total)`` with the frames written so far; None: quiet
    """
    store, positions, pred, truth = _prediction_inputs(store_or_path)
    return write_comparison_video(
        store.reference("positions"),
        positions,
        store.time,
        pred,
        mp4,
        truth=truth,
        frames=frames,
        mesh=mesh_for_store(store),
        fps=fps,
        view_size=view_size,
        title=_name(store),
        progress=progress,
    )


def _prediction_inputs(
    store_or_path: str | Path | SimulationStore,
) -> tuple[SimulationStore, NDArray[Any], NDArray[np.float32], NDArray[Any] | None]:
    """A prediction store opened, its positions (T, N, 3) mm (the reference ones in every
    frame without motion), its prediction (T, N) and its truth (None without ground truth)."""
    store = (
        store_or_path if isinstance(store_or_path, SimulationStore) else open_store(store_or_path)
    )
    pred = store.frames_array("voltage_pred").astype(np.float32)
    if not np.isfinite(pred).all(axis=1).any():
        raise Mech2epError(f"{store.where}: no frame has a prediction")
    positions = frame_positions(store)
    truth = store.voltage() if store.attrs.get("ground_truth", False) else None
    return store, positions, pred, truth


def _name(store: SimulationStore) -> str:
    """The store's file name."""
    return Path(str(store.where).rstrip("/")).name


def render_activation_maps(store_or_path: str | Path | SimulationStore, png: str | Path) -> Path:
    """Activation maps of a prediction store with ground truth (the paper's Fig. 4): the local
    activation time (upstroke through 0.5, ms) of the first scored beat
    (:func:`~mech2ep.analysis.metrics.beat_maps`) from the true and from the predicted voltage
    on the reference heart, seen from two sides, and truth against prediction.

    Only the predicted frames enter both maps, so they see the same time span.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mech2ep.analysis.metrics import beat_maps

    path = check_png_path(png)
    store = (
        store_or_path if isinstance(store_or_path, SimulationStore) else open_store(store_or_path)
    )
    if not store.attrs.get("ground_truth", False):
        raise Mech2epError(f"{store.where}: no true voltage to compare the activation with")
    pred = store.frames_array("voltage_pred").astype(np.float64)
    predicted = np.isfinite(pred).all(axis=1)
    if predicted.sum() < 2:
        raise Mech2epError(f"{store.where}: fewer than two predicted frames")
    time = store.time.astype(np.float64)[predicted]
    beats = beat_maps(store.voltage().astype(np.float64)[predicted], pred[predicted], time)
    if not beats:
        raise Mech2epError(f"{store.where}: the true voltage never rises through 0.5")
    start, end, truth, guess = beats[0]
    x = store.reference("positions")
    shown = np.concatenate([truth[np.isfinite(truth)], guess[np.isfinite(guess)]])
    low, high = (float(shown.min()), float(shown.max())) if len(shown) else (start, end)
    fig = plt.figure(figsize=(11.0, 5.6))
    grid = fig.add_gridspec(2, 3, width_ratios=[1, 1, 1.1])
    image = None
    for row, (name, act) in enumerate((("true", truth), ("predicted", guess))):
        for col, azim in enumerate((-60, 120)):
            ax = fig.add_subplot(grid[row, col], projection="3d")
            ax.set_axis_off()
            ax.view_init(elev=15, azim=azim)
            ax.set_box_aspect(np.ptp(x, axis=0))
            never = ~np.isfinite(act)
            ax.scatter(*x[never].T, c="0.85", s=2, linewidths=0)
            image = ax.scatter(
                *x[~never].T, c=act[~never], cmap="jet", vmin=low, vmax=high, s=2, linewidths=0
            )
            ax.set_title(f"{name} activation" + (" (other side)" if col else ""), fontsize=9)
    ax = fig.add_subplot(grid[:, 2])
    both = np.isfinite(truth) & np.isfinite(guess)
    ax.plot([low, high], [low, high], color="0.6", lw=1)
    ax.scatter(truth[both], guess[both], s=2, color="k", alpha=0.4, linewidths=0)
    r = np.corrcoef(truth[both], guess[both])[0, 1] if both.sum() >= 10 else float("nan")
    ax.set_xlabel("true activation time (ms)")
    ax.set_ylabel("predicted activation time (ms)")
    ax.set_title(
        f"beat {start:.0f}–{end:.0f} ms: r = {r:.2f}, {both.mean():.0%} activated in both"
        if np.isfinite(end) and np.isfinite(start)
        else f"r = {r:.2f}, {both.mean():.0%} of the points activated in both",
        fontsize=9,
    )
    ax.set_aspect("equal")
    fig.subplots_adjust(left=0.02, right=0.97, top=0.93, bottom=0.16, wspace=0.15)
    if image is not None:
        bar = fig.add_axes((0.05, 0.09, 0.5, 0.02))
        fig.colorbar(image, cax=bar, orientation="horizontal", label="activation time (ms)")
    with atomic_path(path) as temp:
        fig.savefig(temp, dpi=110, format="png")
    plt.close(fig)
    return path

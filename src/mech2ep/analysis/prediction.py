"""A figure of a prediction store: predicted against true voltage, frame by frame.

Top row: the true normalised voltage on the deformed heart at a few frames; middle row: the
prediction at the same frames (the store's ``frames/voltage_pred``); bottom: the mean absolute
error per frame. Without ground truth (foreign motion) the top row and the error are left out.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep._atomic import atomic_path
from mech2ep.analysis.scene import check_png_path
from mech2ep.data.store import SimulationStore, open_store
from mech2ep.errors import Mech2epError

__all__ = ["frame_errors", "render_activation_maps", "render_prediction"]


def _greys() -> Any:
    """Light grey (rest) to black (depolarised), as the paper's figures; white is background."""
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap

    return ListedColormap(colormaps["Greys"](np.linspace(0.25, 1.0, 256)))


def frame_errors(store: SimulationStore) -> NDArray[np.float64]:
    """(T,) mean absolute error of ``voltage_pred`` against ``voltage`` per frame (NaN where
    there is no prediction or no ground truth)."""
    pred = store.frames_array("voltage_pred").astype(np.float64)
    true = store.voltage().astype(np.float64)
    with np.errstate(invalid="ignore"):
        return np.asarray(np.mean(np.abs(pred - true), axis=1))


def _panel(ax: Any, x: NDArray[np.float32], v: NDArray[np.float64], title: str, cmap: Any) -> Any:
    ax.set_title(title, fontsize=9)
    ax.set_axis_off()
    ax.view_init(elev=15, azim=-60)
    ax.set_box_aspect(np.ptp(x, axis=0))
    return ax.scatter(
        x[:, 0], x[:, 1], x[:, 2], c=v, cmap=cmap, vmin=0.0, vmax=1.0, s=2, linewidths=0
    )


def render_prediction(
    store_or_path: str | Path | SimulationStore, png: str | Path, *, panels: int = 4
) -> Path:
    """Write the figure of a prediction store (``mech2ep predict`` output) to ``png``.

    Parameters
    ----------
    store_or_path : a store holding ``frames/voltage_pred``
    png : output file (``.png``), replaced atomically
    panels : frames shown, evenly spread over the predicted ones
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = check_png_path(png)
    store = (
        store_or_path if isinstance(store_or_path, SimulationStore) else open_store(store_or_path)
    )
    pred = store.frames_array("voltage_pred").astype(np.float64)
    predicted = np.flatnonzero(np.isfinite(pred).all(axis=1))
    if len(predicted) == 0:
        raise Mech2epError(f"{store.where}: no frame has a prediction")
    truth = bool(store.attrs.get("ground_truth", False))
    shown = predicted[np.linspace(0, len(predicted) - 1, min(panels, len(predicted))).astype(int)]
    rows = 3 if truth else 1
    fig = plt.figure(figsize=(2.6 * len(shown), 2.6 * rows + (0.4 if truth else 0)))
    time = store.time
    grid = fig.add_gridspec(rows, len(shown), height_ratios=[1, 1, 0.6] if truth else [1])
    image = None
    cmap = _greys()
    for j, t in enumerate(shown):
        x = store.positions(int(t)) if store.has_positions else store.reference("positions")
        label = f"{time[t]:.0f} ms"
        if truth:
            v = store.voltage(int(t)).astype(np.float64)
            _panel(fig.add_subplot(grid[0, j], projection="3d"), x, v, f"true, {label}", cmap)
        image = _panel(
            fig.add_subplot(grid[1 if truth else 0, j], projection="3d"),
            x,
            pred[t],
            f"predicted, {label}",
            cmap,
        )
    if truth:
        ax = fig.add_subplot(grid[2, :])
        errors = frame_errors(store)
        ax.plot(time, errors, color="k", lw=1)
        ax.set_xlabel("time (ms)")
        ax.set_ylabel("MAE")
        ax.set_ylim(bottom=0)
        ax.set_title(f"mean absolute error per frame (mean {np.nanmean(errors):.3f})", fontsize=9)
    fig.subplots_adjust(left=0.04, right=0.88, top=0.95, bottom=0.08, wspace=0.02, hspace=0.15)
    if image is not None:
        bar = fig.add_axes((0.91, 0.45 if truth else 0.2, 0.015, 0.4 if truth else 0.6))
        fig.colorbar(image, cax=bar, label="voltage (normalised)")
    with atomic_path(path) as temp:
        fig.savefig(temp, dpi=110, format="png")
    plt.close(fig)
    return path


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

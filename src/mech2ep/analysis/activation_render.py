"""The first beat's activation maps on the lit surface, truth | prediction.

A particle's local activation time is its upstroke through 0.5 (ms, linear between frames) in
the first scored beat of the truth (:func:`~mech2ep.analysis.metrics.beat_maps`, the beats
the report's activation numbers are computed on), over the predicted frames only, so both
maps see the same time span. :func:`render_activation_comparison` draws both maps on the
reference heart in the three views of :mod:`~mech2ep.analysis.heart_render` (from −y, from +y,
cut along the long axis), on one colour scale in ms with a colour bar; particles a map never
activates are grey, and each map's focal origin
(:func:`~mech2ep.analysis.metrics.focal_origin`) is a ring in the views that face it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mech2ep.analysis.particle_mesh import ParticleMesh, build_particle_mesh
from mech2ep.analysis.scene import check_png_path, check_window_size, write_atomically
from mech2ep.analysis.surface.colours import ColourScale
from mech2ep.analysis.surface.layout import Grid, layout_figure, png_bytes
from mech2ep.analysis.surface.panels import VIEW_SIZE, Panel, render_panels
from mech2ep.errors import Mech2epError

__all__ = ["ACTIVATION_CMAP", "FirstBeat", "first_beat", "render_activation_comparison"]

#: Activation-time colours: matplotlib's perceptually uniform "viridis", early dark purple
#: to late yellow; never-activated particles are grey, which it does not contain.
ACTIVATION_CMAP: Final = ("viridis", 0.0, 1.0)
#: The focal origin's ring: a white ring (pixels across, line width) on a black one.
RING_SIZE: Final = 11.0
RING_COLOURS: Final = ("black", "white")
RING_WIDTHS: Final = (3.6, 1.8)
#: Fewest particles both maps activate for their correlation (as in the metrics).
MIN_SHARED: Final = 10


@dataclass(frozen=True)
class FirstBeat:
    """The activation maps of the first beat.

    Attributes
    ----------
    start, end : the beat's window, ms (−inf / +inf at the ends of the run)
    truth, prediction : (N,) activation time per particle, ms; NaN where never activated
    """

    start: float
    end: float
    truth: NDArray[np.float64]
    prediction: NDArray[np.float64]

    def correlation(self) -> float:
        """Pearson r of the two maps over the particles both activate (NaN below 10)."""
        both = np.isfinite(self.truth) & np.isfinite(self.prediction)
        a, b = self.truth[both], self.prediction[both]
        if both.sum() < MIN_SHARED or a.std() == 0 or b.std() == 0:
            return float("nan")
        return float(np.corrcoef(a, b)[0, 1])

    def rms_ms(self) -> float:
        """RMS difference of the two maps over the particles both activate, ms."""
        both = np.isfinite(self.truth) & np.isfinite(self.prediction)
        diff = self.truth[both] - self.prediction[both]
        return float(np.sqrt(np.mean(diff**2))) if both.any() else float("nan")


def first_beat(truth: ArrayLike, prediction: ArrayLike, time: ArrayLike) -> FirstBeat:
    """The activation maps of the first scored beat, over the predicted frames.

    Without any true upstroke (one predicted frame holds none) the truth's map is empty (all
    NaN) and the prediction's is its first upstroke per particle.

    Parameters
    ----------
    truth, prediction : (T, N) normalised voltage (prediction NaN on unpredicted frames)
    time : (T,) ms
    """
    from mech2ep.analysis.metrics import activation_times, beat_maps

    y = np.asarray(truth, dtype=np.float64)
    p = np.asarray(prediction, dtype=np.float64)
    t = np.asarray(time, dtype=np.float64)
    if y.shape != p.shape or y.ndim != 2 or t.shape != y.shape[:1]:
        raise Mech2epError(
            f"truth {y.shape}, prediction {p.shape}, time {t.shape}: give (T, N), (T, N) and "
            "(T,) ms"
        )
    predicted = np.isfinite(p).all(axis=1)
    if not predicted.any():
        raise Mech2epError("no frame has a prediction at every particle: no activation map")
    beats = beat_maps(y[predicted], p[predicted], t[predicted])
    if beats:
        start, end, true_map, guess = beats[0]
        return FirstBeat(start, end, true_map, guess)
    never = np.full(y.shape[1], np.nan)
    return FirstBeat(-np.inf, np.inf, never, activation_times(p[predicted], t[predicted]))


def render_activation_comparison(
    reference: ArrayLike,
    time: ArrayLike,
    truth: ArrayLike,
    prediction: ArrayLike,
    png: str | Path,
    *,
    dp: float | None = None,
    mesh: ParticleMesh | None = None,
    title: str = "",
    view_size: tuple[int, int] = VIEW_SIZE,
) -> Path:
    """The first beat's activation maps, truth | prediction, on the lit reference heart.

    Parameters
    ----------
    reference : (N, 3) reference particle positions, mm
    time : (T,) ms
    truth, prediction : (T, N) normalised voltage (prediction NaN on unpredicted frames)
    png : output file (``.png``), replaced atomically
    dp : particle spacing, mm (default: measured); ignored with ``mesh``
    mesh : the particles' mesh, if already built
    title : the start of the line above the maps; their correlation, RMS difference and
        origins' distance follow it
    view_size : (width, height) of one of a panel's three views, pixels

    Returns
    -------
    Path
        The path written.
    """
    from mech2ep.analysis.metrics import focal_origin

    path = check_png_path(png)
    size = check_window_size(view_size)
    mesh = mesh if mesh is not None else build_particle_mesh(reference, dp)
    ref = mesh.check_positions(reference)
    t = np.asarray(time, dtype=np.float64)
    beat = first_beat(truth, prediction, t)
    predicted = t[np.isfinite(np.asarray(prediction, dtype=np.float64)).all(axis=1)]
    scale = _time_scale(beat, (float(predicted[0]), float(predicted[-1])))
    x = ref.astype(np.float64)
    panels = [
        Panel(ref, values, scale, focal_origin(values, x) if np.isfinite(values).any() else None)
        for values in (beat.truth, beat.prediction)
    ]
    image, rings = render_panels(mesh, panels, 2, reference=ref, view_size=size)
    window = (max(beat.start, float(predicted[0])), min(beat.end, float(predicted[-1])))
    grid = Grid([f"first beat\n{window[0]:.0f}–{window[1]:.0f} ms"], ["true", "predicted"], size)
    laid_out = layout_figure(image, grid, [scale], _summary(title, beat, panels))
    _draw_rings(laid_out.views.axes, rings)
    write_atomically(path, png_bytes(laid_out))
    return path


def _time_scale(beat: FirstBeat, span: tuple[float, float]) -> ColourScale:
    """One colour scale over both maps' activation times, ms (the predicted ``span`` where
    neither activates anything)."""
    shown = np.concatenate([beat.truth, beat.prediction])
    shown = shown[np.isfinite(shown)]
    low, high = (float(shown.min()), float(shown.max())) if len(shown) else span
    if high <= low:
        high = low + 1.0
    label = "activation time (ms); grey: never activated; ring: focal origin"
    return ColourScale(label, ACTIVATION_CMAP, (low, high), ticks=None)


def _summary(title: str, beat: FirstBeat, panels: list[Panel]) -> str:
    """``title`` followed by the maps' agreement: r, RMS difference and origins' distance."""
    parts = []
    r, rms = beat.correlation(), beat.rms_ms()
    if np.isfinite(r):
        parts.append(f"r = {r:.2f}")
    if np.isfinite(rms):
        parts.append(f"RMS {rms:.0f} ms")
    true_origin, guessed_origin = (panel.marker for panel in panels)
    if true_origin is not None and guessed_origin is not None:
        parts.append(f"origins {np.linalg.norm(true_origin - guessed_origin):.1f} mm apart")
    agreement = ", ".join(parts) or "no particle activated in both"
    return f"{title}: {agreement}" if title else agreement


def _draw_rings(axes: Any, rings: list[list[tuple[float, float] | None]]) -> None:
    """A ring at each marked pixel (x, y) of the rendered views, over them."""
    points = [p for panel in rings for p in panel if p is not None]
    if not points:
        return
    u, v = np.array(points).T
    for colour, width in zip(RING_COLOURS, RING_WIDTHS, strict=True):
        axes.plot(
            u,
            v,
            linestyle="none",
            marker="o",
            markersize=RING_SIZE,
            markerfacecolor="none",
            markeredgecolor=colour,
            markeredgewidth=width,
            scalex=False,
            scaley=False,
        )

"""The matplotlib layout around rendered views: captions, column titles, colour bars, the
MAE curve; one figure pixel per rendered pixel."""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mech2ep.analysis.surface.cameras import VIEWS
from mech2ep.analysis.surface.colours import ColourScale, colormap

__all__ = ["DPI", "Grid", "Layout", "layout_figure", "png_bytes"]


#: Dots per inch of the matplotlib layout (one dot per rendered pixel).
DPI: Final = 100


def png_bytes(laid_out: Layout) -> bytes:
    """A laid-out figure as PNG bytes (the figure is closed)."""
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    laid_out.figure.savefig(buffer, dpi=DPI, format="png")
    plt.close(laid_out.figure)
    return buffer.getvalue()


@dataclass(frozen=True)
class Layout:
    """A laid-out figure and the parts of it a video changes from frame to frame.

    Attributes
    ----------
    figure : the matplotlib figure (Agg), one pixel per rendered pixel
    views : the image artist of the rendered views (its axes count pixels of the views)
    captions : the text beside each row (time, MAE)
    title : the text above the grid (empty without a title)
    """

    figure: Any
    views: Any
    captions: list[Any]
    title: Any

    def show(
        self, views: NDArray[np.uint8], captions: Sequence[str], title: str
    ) -> NDArray[np.uint8]:
        """Put in new views, rows' captions and title; the figure drawn, (H, W, 3) RGB."""
        self.views.set_data(views)
        for text, caption in zip(self.captions, captions, strict=True):
            text.set_text(caption)
        self.title.set_text(title)
        self.figure.canvas.draw()
        return np.asarray(self.figure.canvas.buffer_rgba(), dtype=np.uint8)[..., :3].copy()


@dataclass(frozen=True)
class Grid:
    """The rows and columns of a grid of panels: captions beside the rows, titles above the
    columns, and the size of one of a panel's three views, pixels (width, height)."""

    captions: Sequence[str]
    names: Sequence[str]
    view_size: tuple[int, int]


def layout_figure(
    image: NDArray[np.uint8],
    grid: Grid,
    scales: Sequence[ColourScale],
    title: str,
    mae_curve: tuple[tuple[ArrayLike, ArrayLike], Sequence[float]] | None = None,
) -> Layout:
    """The rendered views with captions, a colour bar per scale and, with ``mae_curve``
    ((time ms, MAE), times of the frames shown), the MAE curve below, laid out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    width, height = grid.view_size
    n_rows, n_cols = len(grid.captions), len(grid.names)
    panel_w, panel_h = width * len(VIEWS), height
    # Fixed strips in pixels: row captions on the left, titles above, bars (and curve) below.
    left, top = 120, (34 if title else 8) + 40
    bars = 70
    curve = 170 if mae_curve is not None else 0
    fig_w = left + n_cols * panel_w + 10
    fig_h = top + n_rows * panel_h + bars + curve
    fig = plt.figure(figsize=(fig_w / DPI, fig_h / DPI), dpi=DPI)

    def box(x: float, y: float, w: float, h: float) -> tuple[float, float, float, float]:
        """Axes rectangle from pixels measured from the top left."""
        return (x / fig_w, 1.0 - (y + h) / fig_h, w / fig_w, h / fig_h)

    axes = fig.add_axes(box(left, top, n_cols * panel_w, n_rows * panel_h))
    views = axes.imshow(image, interpolation="nearest")
    axes.set_axis_off()
    heading = fig.text(0.5, 1.0 - 8 / fig_h, title, ha="center", va="top", fontsize=11)
    for j, name in enumerate(grid.names):
        x = (left + (j + 0.5) * panel_w) / fig_w
        fig.text(
            x, 1.0 - (top - 22) / fig_h, name, ha="center", va="bottom", fontsize=11, weight="bold"
        )
        for k, (label, _, _) in enumerate(VIEWS):
            xv = (left + j * panel_w + (k + 0.5) * width) / fig_w
            fig.text(
                xv,
                1.0 - (top - 4) / fig_h,
                label,
                ha="center",
                va="bottom",
                fontsize=8,
                color="0.35",
            )
    captions = []
    for i, caption in enumerate(grid.captions):
        y = 1.0 - (top + (i + 0.5) * panel_h) / fig_h
        captions.append(fig.text(8 / fig_w, y, caption, ha="left", va="center", fontsize=10))
    span = n_cols * panel_w
    bar_w = min(360.0, 0.8 * span / len(scales))
    for k, scale in enumerate(scales):
        centre = left + (k + 0.5) * span / len(scales)
        cax = fig.add_axes(box(centre - 0.5 * bar_w, top + n_rows * panel_h + 14, bar_w, 12))
        _colour_bar(fig, cax, scale)
    if mae_curve is not None:
        ax = fig.add_axes(box(left + 50, top + n_rows * panel_h + bars + 20, span - 70, curve - 60))
        _mae_axes(ax, *mae_curve)
    return Layout(fig, views, captions, heading)


def _colour_bar(fig: Any, cax: Any, scale: ColourScale) -> None:
    """A horizontal colour bar of ``scale`` in the axes ``cax``, its label above."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    mappable = ScalarMappable(norm=Normalize(*scale.clim), cmap=colormap(scale.cmap))
    bar = fig.colorbar(mappable, cax=cax, orientation="horizontal")
    if scale.ticks is not None:
        bar.set_ticks(list(scale.ticks))
    bar.ax.tick_params(labelsize=8)
    cax.set_title(scale.label, fontsize=9, pad=3)


def _mae_axes(ax: Any, curve: tuple[ArrayLike, ArrayLike], shown: Sequence[float]) -> None:
    """The MAE of every frame (``curve``: time ms, MAE) with the times ``shown`` marked."""
    time, mae = (np.asarray(a, dtype=np.float64) for a in curve)
    ax.plot(time, mae, color="k", lw=1.2)
    for when in shown:
        ax.axvline(when, color="0.75", lw=0.8, zorder=0)
    ax.set_xlabel("time (ms)", fontsize=9)
    ax.set_ylabel("MAE", fontsize=9)
    ax.set_ylim(bottom=0)
    ax.tick_params(labelsize=8)
    mean = np.nanmean(mae) if np.isfinite(mae).any() else float("nan")
    ax.set_title(f"mean absolute error per frame (mean {mean:.3f}; grey: frames shown)", fontsize=9)

"""Off-screen pictures of a heart's muscle fibres, coloured by helix angle (paper, Fig. 1b).

:func:`render_fibres` draws every fibre as a short line segment centred at its particle,
coloured by its helix angle on a diverging colormap over [−90°, 90°], in three orthographic
views: the y–z plane (large, left), the x–y plane (top right) and the x–z plane (bottom
right), with the heart's boundary surface as faint translucent context. The plotter, camera
and overlays are :mod:`mech2ep.analysis.scene`'s.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np
from numpy.typing import NDArray

from mech2ep.analysis.scene import (
    FONT,
    TEXT_COLOUR,
    VIEWS,
    add_overlay,
    check_png_path,
    check_window_size,
    make_plotter,
    set_camera,
    write_atomically,
)
from mech2ep.errors import Mech2epError

if TYPE_CHECKING:
    from mech2ep.geometry.heart import Heart

#: Diverging colormap of the helix angle: blue negative, red positive, light grey 0°.
CMAP: Final = "coolwarm"
#: Colour range of the helix angle, degrees.
CLIM = (-90.0, 90.0)
#: Default fibre segment length, in units of the particle spacing dp.
GLYPH_FACTOR = 1.5
#: Title of the colour bar.
BAR_TITLE = "helix angle (deg)"
#: Name of the helix angle cell array of the fibre segments, degrees.
SCALARS = "helix_angle"
#: Fraction of the window width taken by the large left view.
SPLIT = 0.6
BOUNDARY_COLOUR = "#9a9a9a"
BOUNDARY_OPACITY = 0.08
BORDER_COLOUR = "#c8c8c8"
#: Fibre line width at 1800 × 1200 pixels.
LINE_WIDTH = 3.5
#: Fraction of the large view's height kept below the heart for the colour bar.
MAIN_BAR_ROOM = 0.17
#: Fraction of the large view's height kept above the heart for text (twice that for the
#: small views, which are half as tall).
TEXT_ROOM = 0.035


def render_fibres(
    heart: Heart,
    path: str | Path,
    *,
    window_size: tuple[int, int] = (1800, 1200),
    glyph_length: float | None = None,
    show_boundary: bool = True,
) -> Path:
    """Render the heart's fibres, coloured by helix angle, in three views to a PNG file.

    Parameters
    ----------
    heart : the heart whose ``fiber`` directions are drawn at its ``positions`` (mm)
    path : output file; must end in ``.png``; missing parent directories are created and
        the file is replaced atomically (written beside it, then renamed)
    window_size : (width, height) of the image, pixels
    glyph_length : length of each fibre segment, mm; default 1.5 × ``heart.dp``
    show_boundary : draw the boundary surface as a faint translucent context mesh

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    Mech2epError
        If the suffix is not ``.png``, the window size or glyph length is not positive, or
        the heart has no particles.
    """
    path = check_png_path(path)
    width, height = check_window_size(window_size)
    length = GLYPH_FACTOR * heart.dp if glyph_length is None else float(glyph_length)
    if not (np.isfinite(length) and length > 0):
        raise Mech2epError(f"glyph_length = {glyph_length}: must be a positive number of mm")
    if heart.n_particles == 0:
        raise Mech2epError(f"{path}: the heart has no particles to draw")

    png = _render_png(heart, (width, height), length, show_boundary)
    write_atomically(path, png)
    return path


def fibre_segments(
    positions: NDArray[np.float64], fiber: NDArray[np.float64], length: float
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Line segments of the given length centred at each particle along its fibre.

    Parameters
    ----------
    positions : (N, 3) particle positions, mm
    fiber : (N, 3) fibre directions (normalised here; a zero vector gives a point)
    length : segment length, mm

    Returns
    -------
    points : (2N, 3) segment end points, mm; segment i runs from point 2i to 2i + 1
    lines : (3N,) VTK line connectivity ``[2, 2i, 2i + 1, ...]``
    """
    x = np.asarray(positions, dtype=np.float64)
    f = np.asarray(fiber, dtype=np.float64)
    norm = np.linalg.norm(f, axis=1, keepdims=True)
    unit = np.divide(f, norm, out=np.zeros_like(f), where=norm > 0)
    half = 0.5 * length * unit
    n = len(x)
    points = np.empty((2 * n, 3), dtype=np.float64)
    points[0::2] = x - half
    points[1::2] = x + half
    first = 2 * np.arange(n, dtype=np.int64)
    lines = np.column_stack([np.full(n, 2, dtype=np.int64), first, first + 1]).ravel()
    return points, lines


def caption(info: dict[str, Any], n_particles: int, dp: float) -> str:
    """One-line provenance text: template, seed, particle count and spacing (mm)."""
    parts = []
    if "template" in info:
        parts.append(f"template {info['template']}")
    elif "source" in info:
        parts.append(Path(str(info["source"])).name)
    if info.get("seed") is not None:
        parts.append(f"seed {info['seed']}")
    parts.append(f"{int(info.get('n_particles', n_particles)):,} particles")
    parts.append(f"dp {dp:g} mm")
    return ", ".join(parts)


def _render_png(
    heart: Heart, window_size: tuple[int, int], length: float, show_boundary: bool
) -> bytes:
    """The three-view picture as PNG bytes; window_size is (width, height), pixels."""
    import pyvista as pv

    points, lines = fibre_segments(heart.positions, heart.fiber, length)
    fibres = pv.PolyData(points, lines=lines)
    fibres.cell_data[SCALARS] = heart.helix_angle()
    boundary = heart.boundary.to_pyvista() if show_boundary else None

    width, height = window_size
    # Line width and fonts follow the image size so small and large pictures look alike.
    scale = min(width / 1800.0, height / 1200.0)

    def font_size_at(size: float) -> int:
        """A font size in points at 1800 × 1200 pixels, scaled to this image."""
        return max(6, round(size * scale))

    aspects = (SPLIT * width / height, 2.0 * (1.0 - SPLIT) * width / height)
    plotter = make_plotter(
        (width, height),
        shape="1|2",
        splitting_position=SPLIT,
        border="interior",
        border_color=BORDER_COLOUR,
        border_width=max(1.0, 2.0 * scale),
    )
    try:
        for index, (label, direction, up) in enumerate(VIEWS):
            plotter.subplot(index)
            if boundary is not None:
                plotter.add_mesh(
                    boundary,
                    color=BOUNDARY_COLOUR,
                    opacity=BOUNDARY_OPACITY,
                    smooth_shading=True,
                    show_scalar_bar=False,
                    pickable=False,
                )
            plotter.add_mesh(
                fibres,
                scalars=SCALARS,
                cmap=CMAP,
                clim=CLIM,
                line_width=max(1.0, LINE_WIDTH * scale),
                lighting=False,
                show_scalar_bar=False,
                pickable=False,
            )
            main = index == 0
            set_camera(
                plotter,
                points,
                direction,
                up,
                aspect=aspects[0] if main else aspects[1],
                top=TEXT_ROOM if main else 2.0 * TEXT_ROOM,
                bottom=MAIN_BAR_ROOM if main else 0.0,
            )
            plotter.add_text(
                label,
                position="upper_left",
                font_size=font_size_at(13 if main else 11),
                color=TEXT_COLOUR,
                font=FONT,
            )
        plotter.subplot(0)
        plotter.add_text(
            caption(heart.info, heart.n_particles, heart.dp),
            position="upper_right",
            font_size=font_size_at(13),
            color=TEXT_COLOUR,
            font=FONT,
        )
        _add_colour_bar(plotter, font_size_at)
        buffer = io.BytesIO()
        plotter.screenshot(buffer, return_img=False)
    finally:
        plotter.close()
    return buffer.getvalue()


def _add_colour_bar(plotter: Any, font_size_at: Callable[[float], int]) -> None:
    """Horizontal helix-angle colour bar at the bottom of the large view.

    It lives in a renderer of its own on top of the others: in a renderer that also draws
    translucent geometry (the boundary), VTK lays its tick labels over the bar.
    """
    bar = plotter.add_scalar_bar(
        title=BAR_TITLE,
        cmap=CMAP,
        clim=CLIM,
        n_labels=7,
        fmt="%.0f",
        vertical=False,
        interactive=False,
        position_x=0.2,
        position_y=0.03,
        width=0.6,
        height=0.12,
        title_font_size=font_size_at(26),
        label_font_size=font_size_at(22),
        color=TEXT_COLOUR,
        font_family=FONT,
        unconstrained_font_size=True,
        theme=plotter.theme,
    )
    bar.SetTextPositionToPrecedeScalarBar()  # tick labels and title below the bar
    bar.SetVerticalTitleSeparation(font_size_at(6))
    plotter.renderer.remove_actor(bar, reset_camera=False, render=False)
    add_overlay(plotter, viewport=(0.0, 0.0, SPLIT, 1.0)).AddViewProp(bar)

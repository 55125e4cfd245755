"""The off-screen VTK scene every 3-D picture shares: plotter, theme, camera and overlays.

The fibre render (:mod:`mech2ep.analysis.render`) and the frame renders and videos
(:mod:`mech2ep.analysis.frames`) build their pictures from these pieces, so both look alike
and set VTK up one way: off screen on Mesa's EGL (no X server), an orthographic camera fitted
to the heart, and text or arrows in renderers layered on top of the heart's.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from mech2ep._atomic import atomic_path
from mech2ep.errors import Mech2epError

__all__ = [
    "BACKGROUND",
    "FIT_MARGIN",
    "FONT",
    "TEXT_COLOUR",
    "VIEWS",
    "add_overlay",
    "check_png_path",
    "check_window_size",
    "make_plotter",
    "make_theme",
    "set_camera",
    "write_atomically",
]

# Mesa's EGL renders without an X server (VTK reads this when it creates a render window).
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

BACKGROUND: Final = "white"
TEXT_COLOUR: Final = "black"
FONT: Final = "arial"
#: Empty space around the heart in each panel, as a factor on its half extent.
FIT_MARGIN: Final = 1.08
#: (panel label, camera direction, camera up) of the three orthographic views; the camera
#: looks along −direction, so the y–z view is from +x, the x–y view from the base (+z) down
#: and the x–z view from −y.
VIEWS: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float]], ...] = (
    ("y-z plane (view along x)", (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ("x-y plane (view along z)", (0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    ("x-z plane (view along y)", (0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
)


def check_png_path(path: str | Path) -> Path:
    """Refuse a picture name that does not end in .png (one-line :class:`Mech2epError`)."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise Mech2epError(f"{path}: the picture is written as PNG; use a .png file name")
    return path


def check_window_size(window_size: tuple[int, int]) -> tuple[int, int]:
    """(width, height) as ints of at least 16 pixels, or a one-line :class:`Mech2epError`."""
    try:
        width, height = (int(v) for v in window_size)
    except (TypeError, ValueError):
        raise Mech2epError(
            f"window_size = {window_size!r}: give (width, height) in pixels"
        ) from None
    if width < 16 or height < 16:
        raise Mech2epError(f"window_size = {window_size!r}: use at least 16 × 16 pixels")
    return width, height


def make_theme() -> Any:
    """A plotter theme of the pictures' own, so the global pyvista theme does not matter."""
    import pyvista as pv

    theme = pv.themes.DocumentTheme()
    theme.background = BACKGROUND
    theme.font.color = TEXT_COLOUR
    theme.font.family = FONT
    return theme


def make_plotter(window_size: tuple[int, int], **options: Any) -> Any:
    """An off-screen pyvista plotter of ``window_size`` (width, height) pixels with the
    pictures' theme; ``options`` go to ``pv.Plotter`` (``shape``, ``border``, ...).

    Typed Any: pyvista's own annotations of ``add_scalar_bar`` and ``ren_win`` do not fit how
    they are used here.
    """
    import pyvista as pv

    return pv.Plotter(off_screen=True, window_size=list(window_size), theme=make_theme(), **options)


def set_camera(
    plotter: Any,
    positions: NDArray[np.float64],
    direction: tuple[float, float, float],
    up: tuple[float, float, float],
    aspect: float,
    top: float = 0.0,
    bottom: float = 0.0,
) -> None:
    """Orthographic camera looking along −direction that fits the points in the panel.

    Parameters
    ----------
    plotter : the pyvista plotter, with the panel to set as its active subplot
    positions : (N, 3) points to fit, mm
    direction : unit vector from the heart towards the camera
    up : unit vector that points up in the picture, orthogonal to ``direction``
    aspect : width / height of the panel
    top, bottom : fractions of the panel height kept free above the heart (for text) and
        below it (for the colour bar)
    """
    back = np.asarray(direction, dtype=np.float64)
    vertical = np.asarray(up, dtype=np.float64)
    right = np.cross(vertical, back)
    u, v = positions @ right, positions @ vertical
    half_u = 0.5 * float(u.max() - u.min())
    half_v = 0.5 * float(v.max() - v.min())
    # Parallel scale is half the panel height, mm; the heart fills the part between the
    # margins, and is centred there.
    room = 1.0 - top - bottom
    scale = FIT_MARGIN * max(half_v / room, half_u / aspect)
    centre = 0.5 * (positions.min(axis=0) + positions.max(axis=0))
    # Along the view direction, centre the box; across it, centre the projected extent.
    centre = (
        (centre @ back) * back
        + 0.5 * float(u.max() + u.min()) * right
        + 0.5 * float(v.max() + v.min()) * vertical
    )
    focal = centre + (top - bottom) * scale * vertical
    extent = float(np.linalg.norm(positions.max(axis=0) - positions.min(axis=0)))
    camera = plotter.camera
    camera.focal_point = tuple(focal)
    camera.position = tuple(focal + 2.0 * extent * back)
    camera.up = tuple(vertical)
    camera.parallel_projection = True
    camera.parallel_scale = scale
    plotter.renderer.reset_camera_clipping_range()


def add_overlay(
    plotter: Any,
    *,
    viewport: tuple[float, float, float, float] | None = None,
    share_camera: bool = False,
) -> Any:
    """A new renderer on a layer above the plotter's, drawn last: what it holds is never
    hidden by the heart (arrows that start inside particles' spheres) nor mixed with
    translucent geometry (colour-bar labels over a translucent surface).

    Parameters
    ----------
    plotter : the pyvista plotter
    viewport : (xmin, ymin, xmax, ymax) of the window, fractions; default the whole window
    share_camera : use the active renderer's camera (3-D props); otherwise the overlay has
        its own (2-D props such as a colour bar)

    Returns
    -------
    vtkRenderer
        The overlay: add props with ``AddActor`` / ``AddViewProp``.
    """
    from vtkmodules.vtkRenderingCore import vtkRenderer

    window = plotter.ren_win
    layer = window.GetNumberOfLayers()
    overlay = vtkRenderer()
    overlay.SetLayer(layer)
    if viewport is not None:
        overlay.SetViewport(*viewport)
    overlay.InteractiveOff()
    if share_camera:
        overlay.SetActiveCamera(plotter.renderer.GetActiveCamera())
    window.SetNumberOfLayers(layer + 1)
    window.AddRenderer(overlay)
    return overlay


def write_atomically(path: Path, data: bytes) -> None:
    """Write bytes to a temporary file beside ``path``, then rename it over ``path``."""
    with atomic_path(path) as temp:
        temp.write_bytes(data)

"""Lit surface pictures of the deforming heart coloured by voltage: truth | prediction | error.

Each panel shows one frame of one field on the particles' surface
(:mod:`mech2ep.analysis.particle_mesh`) in three perspective views with the long axis (z, base
up) upright: from −y and from +y (together both ventricles, the LV at −x and the RV at +x in
the templates), and the half y ≥ y₀ seen from −y with the cut face of the long-axis plane
y = y₀ through the middle of the reference heart, where the transmural and septal waves show.
The cut follows the tissue: it is made in reference coordinates, so the same particles lie on
it in every frame.

:func:`render_heart_grid` draws a grid of panels, rows = frames, columns = truth | prediction
| |difference| (the columns whose values are given), with the time (ms) and the frame's MAE
beside each row, colour bars (voltage and |difference|, both 0..1) and, optionally, the MAE
per frame below. The 3-D views render off screen in the scene of
:mod:`mech2ep.analysis.scene`; matplotlib lays them out with the text.

This module gathers the public names; the code lives in :mod:`mech2ep.analysis.surface`, one
job per module (colours, cameras, the cut, VTK panels, the layout, grids, store adapters,
videos).
"""

from __future__ import annotations

from mech2ep.analysis.surface.cameras import ELEVATION_DEG, MARGIN, VIEW_ANGLE_DEG, VIEWS
from mech2ep.analysis.surface.colours import (
    CLIM,
    DIFFERENCE_CMAP,
    DIFFERENCE_SCALE,
    VOLTAGE_CMAP,
    VOLTAGE_SCALE,
    ColourScale,
)
from mech2ep.analysis.surface.cut import cut_heart, cut_plane
from mech2ep.analysis.surface.grid import (
    SurfaceFrame,
    render_comparison,
    render_heart_grid,
    spread_frames,
)
from mech2ep.analysis.surface.layout import DPI
from mech2ep.analysis.surface.panels import (
    NAN_COLOUR,
    OUTLINE_COLOUR,
    SURFACE_ARROW_COLOUR,
    VIEW_SIZE,
    Panel,
    render_panels,
    render_views,
)
from mech2ep.analysis.surface.stores import (
    SURFACE_ARROWS,
    mesh_for_store,
    render_store_frame,
    surface_arrows,
)
from mech2ep.analysis.surface.video import (
    VIDEO_VIEW_SIZE,
    write_comparison_video,
    write_surface_video,
)

__all__ = [
    "CLIM",
    "DIFFERENCE_CMAP",
    "DIFFERENCE_SCALE",
    "DPI",
    "ELEVATION_DEG",
    "MARGIN",
    "NAN_COLOUR",
    "OUTLINE_COLOUR",
    "SURFACE_ARROWS",
    "SURFACE_ARROW_COLOUR",
    "VIDEO_VIEW_SIZE",
    "VIEWS",
    "VIEW_ANGLE_DEG",
    "VIEW_SIZE",
    "VOLTAGE_CMAP",
    "VOLTAGE_SCALE",
    "ColourScale",
    "SurfaceFrame",
    "cut_heart",
    "cut_plane",
    "mesh_for_store",
    "render_comparison",
    "render_heart_grid",
    "render_store_frame",
    "render_views",
    "spread_frames",
    "surface_arrows",
    "write_comparison_video",
    "write_surface_video",
]

# The former private names of the panels, for code written against them.
_Panel = Panel
_render_panels = render_panels

"""Panels of lit surface views rendered off screen with VTK (pyvista).

A panel is one field of one frame on the particles' surface in the three views of
:mod:`.cameras`; :func:`render_panels` draws a grid of them into one render window (the
scene of :mod:`mech2ep.analysis.scene`) and returns the image, without captions or bars
(those are :mod:`.layout`'s).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mech2ep.analysis.particle_mesh import ParticleMesh
from mech2ep.analysis.scene import add_overlay, check_window_size, make_plotter
from mech2ep.analysis.surface.cameras import VIEWS, Cameras
from mech2ep.analysis.surface.colours import (
    DIFFERENCE_SCALE,
    VOLTAGE_SCALE,
    ColourScale,
    colormap,
)
from mech2ep.analysis.surface.cut import cut_heart, cut_plane

__all__ = [
    "NAN_COLOUR",
    "OUTLINE_COLOUR",
    "SURFACE_ARROW_COLOUR",
    "VIEW_SIZE",
    "Panel",
    "PanelView",
    "render_panels",
    "render_views",
]


#: Colour of missing values (never drawn: values are checked finite) and of the cut's rim.
NAN_COLOUR: Final = "#bdbdbd"
OUTLINE_COLOUR: Final = "#3a3a3a"
#: Default size of one 3-D view, pixels (width, height).
VIEW_SIZE: Final = (220, 230)
#: Colour of the displacement arrows (drawn unlit), which neither the voltage's nor the
#: difference's colours contain.
SURFACE_ARROW_COLOUR: Final = "#00d0ff"


def _add(
    plotter: Any,
    polydata: Any,
    colours: tuple[Any, tuple[float, float]],
    smooth: bool,
    name: str,
) -> None:
    """``polydata`` coloured by its ``v`` ((colour map, (low, high)); NaN grey) as the actor
    ``name`` of the active subplot."""
    if polydata.n_cells == 0:
        return
    cmap, clim = colours
    plotter.add_mesh(
        polydata,
        name=name,
        scalars="v",
        cmap=cmap,
        clim=clim,
        smooth_shading=smooth,
        ambient=0.38,
        diffuse=0.68,
        specular=0.1,
        specular_power=20.0,
        nan_color=NAN_COLOUR,
        show_scalar_bar=False,
        pickable=False,
        reset_camera=False,
        render=False,  # rendered once per picture, not once per actor
    )


def _add_outline(plotter: Any, face: Any, name: str) -> None:
    """The rim of the cut face as a thin dark line (the actor ``name``), so the cut plane
    reads as one."""
    if face.n_cells == 0:
        return
    rim = face.extract_feature_edges(
        boundary_edges=True, feature_edges=False, manifold_edges=False, non_manifold_edges=False
    )
    if rim.n_cells:
        plotter.add_mesh(
            rim,
            name=name,
            color=OUTLINE_COLOUR,
            line_width=1.0,
            lighting=False,
            pickable=False,
            reset_camera=False,
            render=False,  # rendered once per picture, not once per actor
        )


@dataclass(frozen=True)
class PanelView:
    """How a panel is drawn: the mesh, where it is cut, the cameras and the colours."""

    mesh: ParticleMesh
    reference: NDArray[np.float32]
    y0: float
    cameras: Cameras
    scale: ColourScale

    def draw(
        self, plotter: Any, at: tuple[int, int], positions: ArrayLike, values: ArrayLike
    ) -> None:
        """The three views of one panel at (row, column) of panels. Its actors are named, so
        drawing into the same panel again replaces them (a video's next frame)."""
        row, column = at
        colours = (colormap(self.scale.cmap), self.scale.clim)
        outer = self.mesh.surface(positions, {"v": values})
        cut = cut_heart(self.mesh, positions, values, self.reference, self.y0)
        for k, (_, azimuth, with_cut) in enumerate(VIEWS):
            plotter.subplot(row, len(VIEWS) * column + k)
            if with_cut:
                _add(plotter, cut[0], colours, smooth=True, name="half")
                _add(plotter, cut[1], colours, smooth=False, name="face")
                _add_outline(plotter, cut[1], name="rim")
            else:
                _add(plotter, outer, colours, smooth=True, name="outer")
            self.cameras.set(plotter, azimuth)

    def draw_arrows(
        self,
        plotter: Any,
        at: tuple[int, int],
        starts: NDArray[np.float32],
        vectors: NDArray[np.float32],
    ) -> None:
        """Arrows (starts and vectors (M, 3), mm) over the two outer views of the drawn panel
        at (row, column), those on the camera's side of the heart's middle only; in a layer
        above the heart, so arrows into the wall still show (one picture: the layers are
        added, not replaced)."""
        import pyvista as pv

        row, column = at
        for k, (_, azimuth, with_cut) in enumerate(VIEWS):
            facing = (starts - self.cameras.centre) @ np.array([azimuth[0], azimuth[1], 0.0]) >= 0
            if with_cut or not facing.any():
                continue
            plotter.subplot(row, len(VIEWS) * column + k)
            glyphs = pv.PolyData(starts[facing])
            glyphs.point_data["step"] = vectors[facing]
            arrows = glyphs.glyph(
                orient="step",
                scale="step",
                factor=1.0,
                geom=pv.Arrow(tip_length=0.25, tip_radius=0.07, shaft_radius=0.025),
            )
            actor = pv.Actor(mapper=pv.DataSetMapper(arrows))
            actor.mapper.scalar_visibility = False
            actor.prop.color = SURFACE_ARROW_COLOUR
            actor.prop.lighting = False
            overlay = add_overlay(plotter, viewport=plotter.renderer.GetViewport())
            overlay.GetActiveCamera().DeepCopy(plotter.renderer.GetActiveCamera())
            overlay.AddActor(actor)
            overlay.ResetCameraClippingRange()

    def pixels(
        self, plotter: Any, at: tuple[int, int], point: ArrayLike, height: int
    ) -> list[tuple[float, float] | None]:
        """Where the reference ``point`` (mm) lies in each view of the drawn panel at (row,
        column): (x, y) pixels of the whole image (y down), or None in a view that looks at
        the other side of the heart or cuts it away (call after the picture is rendered)."""
        row, column = at
        x = np.asarray(point, dtype=np.float64)
        out: list[tuple[float, float] | None] = []
        for k, (_, azimuth, with_cut) in enumerate(VIEWS):
            facing = np.array([azimuth[0], azimuth[1], 0.0]) @ (x - self.cameras.centre) >= 0
            if (x[1] < self.y0) if with_cut else not facing:
                out.append(None)
                continue
            plotter.subplot(row, len(VIEWS) * column + k)
            renderer = plotter.renderer
            renderer.SetWorldPoint(*x, 1.0)
            renderer.WorldToDisplay()
            u, v, _ = renderer.GetDisplayPoint()
            out.append((float(u), float(height - v)))
        return out


def render_views(
    mesh: ParticleMesh,
    positions_per_panel: Sequence[NDArray[np.float32]],
    values_per_panel: Sequence[tuple[NDArray[np.float32], bool]],
    shape: tuple[int, int],
    *,
    reference: NDArray[np.float32],
    view_size: tuple[int, int] = VIEW_SIZE,
    fit: Sequence[NDArray[np.float32]] | None = None,
) -> NDArray[np.uint8]:
    """The 3-D views of a grid of panels as one (H, W, 3) RGB image.

    Parameters
    ----------
    mesh : the particles' mesh
    positions_per_panel : (N, 3) positions of each panel, mm, row by row
    values_per_panel : (values (N,), is_difference) of each panel, in the same order
    shape : (rows, columns) of panels; each panel holds the three :data:`VIEWS` side by side
    reference : (N, 3) reference positions, mm: where the long-axis cut is made
    view_size : (width, height) of one view, pixels
    fit : positions the cameras fit (default: every panel's)
    """
    panels = [
        Panel(x, values, DIFFERENCE_SCALE if is_difference else VOLTAGE_SCALE)
        for x, (values, is_difference) in zip(positions_per_panel, values_per_panel, strict=True)
    ]
    image, _ = render_panels(
        mesh, panels, shape[1], reference=reference, view_size=view_size, fit=fit
    )
    return image


@dataclass(frozen=True)
class Panel:
    """One panel of a grid: positions (N, 3) mm, values (N,) in ``scale``'s units (NaN grey),
    and optionally a reference point (3,) mm marked in it (a focal origin) and arrows
    (starts, vectors (M, 3) mm) over its outer views."""

    positions: NDArray[np.float32]
    values: NDArray[Any]
    scale: ColourScale
    marker: NDArray[np.float64] | None = None
    arrows: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None


def render_panels(
    mesh: ParticleMesh,
    panels: Sequence[Panel],
    columns: int,
    *,
    reference: NDArray[np.float32],
    view_size: tuple[int, int],
    fit: Sequence[NDArray[np.float32]] | None = None,
) -> tuple[NDArray[np.uint8], list[list[tuple[float, float] | None]]]:
    """The panels, ``columns`` to a row, as one (H, W, 3) RGB image, and the pixels (x, y)
    of each panel's marker in each of its views (None where not shown; [] without one)."""
    width, height = check_window_size(view_size)
    rows = -(-len(panels) // columns)
    n_views = len(VIEWS)
    fitted = fit if fit is not None else [panel.positions for panel in panels]
    cameras = Cameras(fitted, width / height)
    y0 = cut_plane(reference)
    plotter = make_plotter(
        (width * n_views * columns, height * rows), shape=(rows, n_views * columns), border=False
    )
    try:
        views = []
        for number, panel in enumerate(panels):
            view = PanelView(mesh, reference, y0, cameras, panel.scale)
            view.draw(plotter, divmod(number, columns), panel.positions, panel.values)
            if panel.arrows is not None:
                view.draw_arrows(plotter, divmod(number, columns), *panel.arrows)
            views.append(view)
        image = plotter.screenshot(return_img=True)
        markers = [
            []
            if panel.marker is None
            else view.pixels(plotter, divmod(number, columns), panel.marker, height * rows)
            for number, (panel, view) in enumerate(zip(panels, views, strict=True))
        ]
    finally:
        plotter.close()
    return np.asarray(image, dtype=np.uint8)[..., :3], markers

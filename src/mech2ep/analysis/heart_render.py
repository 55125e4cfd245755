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
"""

from __future__ import annotations

import io
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mech2ep.analysis.particle_mesh import ParticleMesh, build_particle_mesh
from mech2ep.analysis.scene import (
    check_png_path,
    check_window_size,
    make_plotter,
    write_atomically,
)
from mech2ep.data.store import SimulationStore
from mech2ep.errors import Mech2epError
from mech2ep.progress import Progress

__all__ = [
    "DIFFERENCE_CMAP",
    "DIFFERENCE_SCALE",
    "VIEWS",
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

#: Voltage colours: matplotlib's perceptually uniform "inferno" from dark purple (rest, 0)
#: through red to bright yellow (plateau, 1); its black end is left out so that the lit shape
#: of resting tissue still shows.
VOLTAGE_CMAP: Final = ("inferno", 0.12, 0.93)
#: |difference| colours: "Reds" from pale (0) to dark red (1), unlike the voltage's.
DIFFERENCE_CMAP: Final = ("Reds", 0.12, 1.0)
#: Colour range of both, normalised voltage.
CLIM: Final = (0.0, 1.0)
#: Camera elevation above the horizontal towards the base, degrees: the views look slightly
#: down into the ventricles' openings.
ELEVATION_DEG: Final = 15.0
#: (label, azimuthal direction from the heart to the camera, cut) of the three views.
VIEWS: Final = (
    ("from −y", (0.0, -1.0), False),
    ("from +y", (0.0, 1.0), False),
    ("cut y = y₀, from −y", (0.0, -1.0), True),
)
#: Vertical view angle of the perspective camera, degrees.
VIEW_ANGLE_DEG: Final = 25.0
#: Empty space around the heart, as a factor on its half extent.
MARGIN: Final = 1.06
#: Colour of missing values (never drawn: values are checked finite) and of the cut's rim.
NAN_COLOUR: Final = "#bdbdbd"
OUTLINE_COLOUR: Final = "#3a3a3a"
#: Default size of one 3-D view, pixels (width, height).
VIEW_SIZE: Final = (220, 230)
#: Default size of one 3-D view of a surface video's frame, pixels (width, height).
VIDEO_VIEW_SIZE: Final = (320, 320)
#: Dots per inch of the matplotlib layout (one dot per rendered pixel).
DPI: Final = 100
#: Displacement arrows on the surface: at most this many surface particles carry one (a
#: seeded subsample, :func:`~mech2ep.analysis.frames.arrow_subsample`), drawn unlit in this
#: colour, which neither the voltage's nor the difference's colours contain.
SURFACE_ARROWS: Final = 300
SURFACE_ARROW_COLOUR: Final = "#00d0ff"


@dataclass(frozen=True)
class ColourScale:
    """How a panel's values become colours, and the colour bar below the grid that says so.

    Attributes
    ----------
    label : title of the colour bar (with units)
    cmap : (matplotlib colour map, low end, high end) of the part of it used
    clim : (low, high) values drawn in the map's two ends (in the values' units)
    ticks : the bar's ticks; None: matplotlib's choice
    """

    label: str
    cmap: tuple[str, float, float]
    clim: tuple[float, float] = CLIM
    ticks: tuple[float, ...] | None = (0.0, 0.25, 0.5, 0.75, 1.0)


#: The voltage's and the |difference|'s colours and bars, both 0..1 (normalised).
VOLTAGE_SCALE: Final = ColourScale("voltage (normalised): rest 0 … plateau 1", VOLTAGE_CMAP)
DIFFERENCE_SCALE: Final = ColourScale("|predicted − true| (normalised)", DIFFERENCE_CMAP)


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
        the row's panels where they face the camera (:func:`surface_arrows`), or None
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


def _colormap(spec: tuple[str, float, float]) -> Any:
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap

    name, low, high = spec
    return ListedColormap(colormaps[name](np.linspace(low, high, 256)), name=f"{name}_cut")


def _checked(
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


def _check_frames(mesh: ParticleMesh, frames: Sequence[SurfaceFrame]) -> list[SurfaceFrame]:
    if not frames:
        raise Mech2epError("no frames to draw")
    checked = []
    for frame in frames:
        x = mesh.check_positions(frame.positions)
        truth = _checked(frame.truth, mesh.n_points, "the true voltage", frame.time)
        pred = _checked(frame.prediction, mesh.n_points, "the predicted voltage", frame.time)
        checked.append(SurfaceFrame(float(frame.time), x, truth, pred, frame.arrows))
    kinds = {(f.truth is not None, f.prediction is not None) for f in checked}
    if len(kinds) != 1 or kinds == {(False, False)}:
        raise Mech2epError(
            "every frame needs the same fields: truth, prediction or both, in each frame"
        )
    return checked


def _columns(frame: SurfaceFrame) -> list[tuple[str, str]]:
    """(title, kind) of the grid's columns; kind: "truth", "prediction" or "difference"."""
    if frame.truth is not None and frame.prediction is not None:
        return [("true", "truth"), ("predicted", "prediction"), ("|difference|", "difference")]
    if frame.prediction is not None:
        return [("predicted", "prediction")]
    return [("voltage", "truth")]


def _values(frame: SurfaceFrame, kind: str) -> NDArray[np.float32]:
    if kind == "difference":
        assert frame.truth is not None and frame.prediction is not None
        return np.abs(frame.prediction - frame.truth)
    values = frame.truth if kind == "truth" else frame.prediction
    assert values is not None
    return values


class _Cameras:
    """Perspective cameras of the three views, fitted once to every frame drawn."""

    def __init__(self, frames: Sequence[NDArray[np.float32]], aspect: float) -> None:
        points = np.concatenate([np.asarray(x, dtype=np.float64) for x in frames])
        self.lo, self.hi = points.min(axis=0), points.max(axis=0)
        self.centre = 0.5 * (self.lo + self.hi)
        self.aspect = aspect
        self.extent = float(np.linalg.norm(self.hi - self.lo))

    def set(self, plotter: Any, azimuth: tuple[float, float]) -> None:
        """Point the active renderer's camera from the given horizontal direction."""
        elevation = np.radians(ELEVATION_DEG)
        horizontal = np.array([azimuth[0], azimuth[1], 0.0])
        horizontal /= np.linalg.norm(horizontal)
        back = np.cos(elevation) * horizontal + np.array([0.0, 0.0, np.sin(elevation)])
        up = np.array([0.0, 0.0, 1.0]) - np.sin(elevation) * back
        up /= np.linalg.norm(up)
        right = np.cross(up, back)
        corners = np.array(
            [
                [a, b, c]
                for a in (self.lo[0], self.hi[0])
                for b in (self.lo[1], self.hi[1])
                for c in (self.lo[2], self.hi[2])
            ]
        )
        offset = corners - self.centre
        half_v = float(np.abs(offset @ up).max())
        half_u = float(np.abs(offset @ right).max())
        depth = float(np.abs(offset @ back).max())
        tan = np.tan(np.radians(0.5 * VIEW_ANGLE_DEG))
        distance = MARGIN * max(half_v, half_u / self.aspect) / tan + depth
        camera = plotter.camera
        camera.parallel_projection = False
        camera.view_angle = VIEW_ANGLE_DEG
        camera.focal_point = tuple(self.centre)
        camera.position = tuple(self.centre + distance * back)
        camera.up = tuple(up)
        plotter.renderer.reset_camera_clipping_range()


def cut_plane(reference: ArrayLike) -> float:
    """y₀ of the long-axis cut, mm: the middle of the reference heart's extent along y."""
    y = np.asarray(reference, dtype=np.float64)[:, 1]
    return float(0.5 * (y.min() + y.max()))


def cut_heart(
    mesh: ParticleMesh,
    positions: ArrayLike,
    values: ArrayLike,
    reference: ArrayLike,
    y0: float | None = None,
) -> tuple[Any, Any]:
    """The half of the heart at reference y ≥ ``y0``: (its outer surface, the cut face).

    The solid mesh at ``positions`` ((N, 3), mm) is clipped where the reference y coordinate
    (``reference`` (N, 3), mm) equals ``y0`` (default :func:`cut_plane`), a plane that
    contains the long axis (z): the same tissue lies on the cut in every frame. Both parts
    are ``PolyData`` with the point array ``v`` (``values`` interpolated) and ``cut`` (the
    reference y, mm); the cut face's points have ``cut == y0``.
    """
    ref = mesh.check_positions(reference)
    reference_y = ref[:, 1]
    plane = cut_plane(ref) if y0 is None else float(y0)
    grid = mesh.grid(positions, {"v": values, "cut": reference_y})
    half = grid.clip_scalar(scalars="cut", value=plane, invert=False)
    surface = half.extract_surface(algorithm="dataset_surface").triangulate()
    if surface.n_cells == 0:
        return surface, surface
    tolerance = 1e-4 * mesh.dp
    on_plane = np.abs(np.asarray(surface.point_data["cut"]) - plane) <= tolerance
    faces = surface.faces.reshape(-1, 4)[:, 1:]
    flat = on_plane[faces].all(axis=1)
    outer = surface.extract_cells(~flat).extract_surface(algorithm="dataset_surface")
    face = surface.extract_cells(flat).extract_surface(algorithm="dataset_surface")
    return outer, face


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
class _PanelView:
    """How a panel is drawn: the mesh, where it is cut, the cameras and the colours."""

    mesh: ParticleMesh
    reference: NDArray[np.float32]
    y0: float
    cameras: _Cameras
    scale: ColourScale

    def draw(
        self, plotter: Any, at: tuple[int, int], positions: ArrayLike, values: ArrayLike
    ) -> None:
        """The three views of one panel at (row, column) of panels. Its actors are named, so
        drawing into the same panel again replaces them (a video's next frame)."""
        row, column = at
        colours = (_colormap(self.scale.cmap), self.scale.clim)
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

        from mech2ep.analysis.scene import add_overlay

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
        _Panel(x, values, DIFFERENCE_SCALE if is_difference else VOLTAGE_SCALE)
        for x, (values, is_difference) in zip(positions_per_panel, values_per_panel, strict=True)
    ]
    image, _ = _render_panels(
        mesh, panels, shape[1], reference=reference, view_size=view_size, fit=fit
    )
    return image


@dataclass(frozen=True)
class _Panel:
    """One panel of a grid: positions (N, 3) mm, values (N,) in ``scale``'s units (NaN grey),
    and optionally a reference point (3,) mm marked in it (a focal origin) and arrows
    (starts, vectors (M, 3) mm) over its outer views."""

    positions: NDArray[np.float32]
    values: NDArray[Any]
    scale: ColourScale
    marker: NDArray[np.float64] | None = None
    arrows: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None


def _render_panels(
    mesh: ParticleMesh,
    panels: Sequence[_Panel],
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
    cameras = _Cameras(fitted, width / height)
    y0 = cut_plane(reference)
    plotter = make_plotter(
        (width * n_views * columns, height * rows), shape=(rows, n_views * columns), border=False
    )
    try:
        views = []
        for number, panel in enumerate(panels):
            view = _PanelView(mesh, reference, y0, cameras, panel.scale)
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
    shown = _check_frames(mesh, frames)
    columns = _columns(shown[0])
    panels = [
        _Panel(frame.positions, _values(frame, kind), _scale_of(kind), arrows=frame.arrows)
        for frame in shown
        for _, kind in columns
    ]
    image, _ = _render_panels(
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
    return _png_bytes(_frames_layout(image, frames, columns, view_size, title, mae_curve))


def _png_bytes(laid_out: _Layout) -> bytes:
    """A laid-out figure as PNG bytes (the figure is closed)."""
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    laid_out.figure.savefig(buffer, dpi=DPI, format="png")
    plt.close(laid_out.figure)
    return buffer.getvalue()


@dataclass(frozen=True)
class _Layout:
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


def _row_caption(frame: SurfaceFrame) -> str:
    """Time (ms) and, with truth and prediction, the MAE of a row."""
    caption = f"t = {frame.time:g} ms"
    if frame.mae is not None:
        caption += f"\nMAE {frame.mae:.3f}"
    return caption


def _scale_of(kind: str) -> ColourScale:
    """The colours of a column kind ("truth", "prediction" or "difference")."""
    return DIFFERENCE_SCALE if kind == "difference" else VOLTAGE_SCALE


def _frames_layout(
    image: NDArray[np.uint8],
    frames: Sequence[SurfaceFrame],
    columns: Sequence[tuple[str, str]],
    view_size: tuple[int, int],
    title: str,
    mae_curve: tuple[ArrayLike, ArrayLike] | None,
) -> _Layout:
    """The grid of voltage frames laid out: time and MAE per row, the voltage's bar (and the
    difference's), the MAE curve with the frames shown marked."""
    scales = list(dict.fromkeys(_scale_of(kind) for _, kind in columns))
    return _layout_figure(
        image,
        _Grid([_row_caption(f) for f in frames], [name for name, _ in columns], view_size),
        scales,
        title,
        None if mae_curve is None else (mae_curve, [f.time for f in frames]),
    )


@dataclass(frozen=True)
class _Grid:
    """The rows and columns of a grid of panels: captions beside the rows, titles above the
    columns, and the size of one of a panel's three views, pixels (width, height)."""

    captions: Sequence[str]
    names: Sequence[str]
    view_size: tuple[int, int]


def _layout_figure(
    image: NDArray[np.uint8],
    grid: _Grid,
    scales: Sequence[ColourScale],
    title: str,
    mae_curve: tuple[tuple[ArrayLike, ArrayLike], Sequence[float]] | None = None,
) -> _Layout:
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
    return _Layout(fig, views, captions, heading)


def _colour_bar(fig: Any, cax: Any, scale: ColourScale) -> None:
    """A horizontal colour bar of ``scale`` in the axes ``cax``, its label above."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    mappable = ScalarMappable(norm=Normalize(*scale.clim), cmap=_colormap(scale.cmap))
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


def mesh_for_store(store: SimulationStore) -> ParticleMesh:
    """The particle mesh of a store's reference positions, at its spacing
    (:func:`~mech2ep.analysis.frames.store_spacing`)."""
    from mech2ep.analysis.frames import store_spacing

    return build_particle_mesh(store.reference("positions"), store_spacing(store))


def spread_frames(available: ArrayLike, panels: int) -> NDArray[np.int64]:
    """At most ``panels`` frame numbers spread evenly over ``available`` (first and last)."""
    frames = np.asarray(available, dtype=np.int64)
    if isinstance(panels, bool) or not isinstance(panels, int | np.integer) or panels < 1:
        raise Mech2epError(f"panels = {panels!r}: must be a whole number ≥ 1")
    if len(frames) == 0:
        return frames
    picks = np.linspace(0, len(frames) - 1, min(int(panels), len(frames)))
    return frames[np.unique(np.round(picks).astype(np.int64))]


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
    from mech2ep.analysis.frames import ARROW_SEED, _arrow_scale, arrow_subsample

    x = mesh.check_positions(positions)
    step = x - mesh.check_positions(previous)
    on_surface = np.zeros(mesh.n_points, dtype=bool)
    on_surface[mesh.surface_ids] = True
    chosen = arrow_subsample(step, on_surface, n_max, ARROW_SEED)
    biggest = float(np.linalg.norm(step, axis=1).max(initial=0.0)) if largest is None else largest
    scale = _arrow_scale(mesh.dp, biggest)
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


def write_surface_video(
    store: str | Path | SimulationStore,
    mp4: str | Path,
    *,
    fps: int = 10,
    view_size: tuple[int, int] = VIDEO_VIEW_SIZE,
    progress: Progress | None = None,
) -> Path:
    """Every frame of a simulation store as an H.264 MP4: its voltage on the lit surface.

    Each video frame is :func:`render_store_frame`'s picture: the three views, the time and
    the colour bar. The mesh is built once (its vertices are the particles, so a frame only
    moves them), the cameras fit the heart in every frame, and one render window and one
    figure serve all frames. The particle video is
    :func:`~mech2ep.analysis.frames.write_video`; truth beside prediction is
    :func:`write_comparison_video`.

    Parameters
    ----------
    store : a complete simulation store (path or fsspec URL), or an opened one
    mp4 : output file; must end in ``.mp4``; written beside it and renamed when complete
    fps : video frames per second (one saved frame each)
    view_size : (width, height) of one of the three views, pixels; the video is padded to
        multiples of 16 pixels
    progress : ``progress(done, total)`` with the frames written so far; None: quiet

    Returns
    -------
    Path
        The path written.
    """
    from mech2ep.analysis.frames import _open, check_video_output, frame_positions

    path = check_video_output(mp4, fps)
    size = check_window_size(view_size)
    opened = _open(store)
    n_frames = len(opened.time)
    reference = opened.reference("positions").astype(np.float32)
    motion = frame_positions(opened).astype(np.float32, copy=False)
    name = Path(str(opened.where)).name

    def frames() -> Iterator[tuple[SurfaceFrame, str]]:
        for index in range(n_frames):
            time = float(opened.time[index])
            values = _checked(opened.voltage(index), len(reference), "the voltage", time)
            yield (
                SurfaceFrame(time, motion[index], truth=values),
                f"{name}: frame {index} of {n_frames}",
            )

    scene = _VideoScene(
        mesh_for_store(opened), reference, motion.reshape(-1, 3), [("voltage", "truth")], size
    )
    return _write_video(path, fps, scene, frames(), n_frames, progress)


def write_comparison_video(
    reference: ArrayLike,
    positions: ArrayLike,
    time: ArrayLike,
    prediction: ArrayLike,
    mp4: str | Path,
    *,
    truth: ArrayLike | None = None,
    frames: int | None = None,
    dp: float | None = None,
    mesh: ParticleMesh | None = None,
    fps: int = 10,
    view_size: tuple[int, int] = VIDEO_VIEW_SIZE,
    title: str = "",
    progress: Progress | None = None,
) -> Path:
    """Truth beside prediction on the lit surface, as an H.264 MP4 of the predicted frames.

    Each video frame shows the deformed heart of one predicted frame in the three views of
    :func:`render_heart_grid`, the true voltage (left) and the predicted one (right), or the
    prediction alone without ``truth``, with the time and the frame's MAE beside them. One
    mesh, one render window and one figure serve every frame; the cameras fit the heart in
    all frames drawn, so the view holds still while it moves.

    Parameters
    ----------
    reference : (N, 3) reference particle positions, mm
    positions : (T, N, 3) positions of every frame, mm
    time : (T,) ms
    prediction : (T, N) predicted voltage; frames with NaN are not predicted and not drawn
    mp4 : output file; must end in ``.mp4``; written beside it and renamed when complete
    truth : (T, N) true voltage, or None (prediction only, no MAE)
    frames : at most this many predicted frames, spread evenly (first and last); None: all
    dp : particle spacing, mm (default: measured); ignored with ``mesh``
    mesh : the particles' mesh, if already built
    fps : video frames per second (one drawn frame each)
    view_size : (width, height) of one of a panel's three views, pixels; the video is
        padded to multiples of 16 pixels
    title : a line above the panels; the frame's number is added to it
    progress : ``progress(done, total)`` with the frames written so far; None: quiet

    Returns
    -------
    Path
        The path written.
    """
    from mech2ep.analysis.frames import check_video_output

    path = check_video_output(mp4, fps)
    size = check_window_size(view_size)
    x, t, pred, true, predicted = _comparison_inputs(positions, time, prediction, truth)
    chosen = predicted if frames is None else spread_frames(predicted, frames)
    mesh = mesh if mesh is not None else build_particle_mesh(reference, dp)
    ref = mesh.check_positions(reference)
    lead = f"{title}: " if title else ""

    def shown() -> Iterator[tuple[SurfaceFrame, str]]:
        for k in chosen:
            frame = SurfaceFrame(float(t[k]), x[k], None if true is None else true[k], pred[k])
            yield _check_frames(mesh, [frame])[0], f"{lead}frame {k} of {len(t)}"

    columns = [("true", "truth"), ("predicted", "prediction")] if true is not None else []
    scene = _VideoScene(
        mesh, ref, x[chosen].reshape(-1, 3), columns or [("predicted", "prediction")], size
    )
    return _write_video(path, fps, scene, shown(), len(chosen), progress)


def _write_video(
    path: Path,
    fps: int,
    scene: _VideoScene,
    frames: Iterable[tuple[SurfaceFrame, str]],
    total: int,
    progress: Progress | None,
) -> Path:
    """Draw (frame, title) pairs in ``scene`` into an H.264 MP4 at ``path`` (written beside
    it, renamed when complete); the scene is closed."""
    from mech2ep._atomic import atomic_path
    from mech2ep.analysis.frames import _open_video_writer, _pad

    try:
        with atomic_path(path) as temp:
            writer = _open_video_writer(temp, int(fps))
            try:
                for done, (frame, title) in enumerate(frames, start=1):
                    writer.append_data(_pad(scene.image(frame, title)))
                    if progress is not None:
                        progress(done, total)
            finally:
                writer.close()
    finally:
        scene.close()
    return path


class _VideoScene:
    """Frames drawn as one row of :func:`render_heart_grid` (a panel per column), from one
    particle mesh, one render window and one figure, each reused for every frame."""

    def __init__(
        self,
        mesh: ParticleMesh,
        reference: NDArray[np.float32],
        fit: NDArray[np.float32],
        columns: Sequence[tuple[str, str]],
        view_size: tuple[int, int],
    ) -> None:
        width, height = view_size
        cameras = _Cameras([fit], width / height)  # fits every frame drawn
        y0 = cut_plane(reference)
        self.columns = list(columns)
        self.view_size = view_size
        self.views = [
            _PanelView(mesh, reference, y0, cameras, _scale_of(kind)) for _, kind in columns
        ]
        n_views = len(VIEWS) * len(self.columns)
        self.plotter = make_plotter((width * n_views, height), shape=(1, n_views), border=False)
        self.layout: _Layout | None = None

    def image(self, frame: SurfaceFrame, title: str) -> NDArray[np.uint8]:
        """One frame drawn: the panels, its time (and MAE), the colour bars and ``title``,
        (H, W, 3) RGB."""
        for column, (view, (_, kind)) in enumerate(zip(self.views, self.columns, strict=True)):
            view.draw(self.plotter, (0, column), frame.positions, _values(frame, kind))
        self.plotter.render()  # once for all actors (a screenshot renders the first frame only)
        views = np.asarray(self.plotter.screenshot(return_img=True), np.uint8)[..., :3]
        if self.layout is None:
            self.layout = _frames_layout(views, [frame], self.columns, self.view_size, title, None)
        return self.layout.show(views, [_row_caption(frame)], title)

    def close(self) -> None:
        """Release the render window and the figure."""
        import matplotlib.pyplot as plt

        self.plotter.close()
        if self.layout is not None:
            plt.close(self.layout.figure)


def _comparison_inputs(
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
    x, t, pred, true, predicted = _comparison_inputs(positions, time, prediction, truth)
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

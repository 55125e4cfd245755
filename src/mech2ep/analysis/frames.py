"""Pictures and videos of a simulation: the deforming heart by voltage, with motion arrows.

As in the paper's Fig. 2: particles at their positions in a frame, grey by normalised
voltage (light: resting, dark: depolarised), and red arrows of the motion since the previous
saved frame (frame 0: since the reference configuration) on a subsample of the particles
that move. :func:`render_frame` writes one frame as a PNG, :func:`write_video` all frames as
an H.264 MP4. Both render off screen with pyvista in the scene of
:mod:`mech2ep.analysis.scene`, like the fibre render (:mod:`mech2ep.analysis.render`).
"""

from __future__ import annotations

import io
import itertools
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from mech2ep._atomic import atomic_path
from mech2ep.analysis.mp4 import check_video_output, pad_to_macro_block
from mech2ep.analysis.mp4 import open_video_writer as _open_video_writer  # replaceable in tests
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
from mech2ep.data.schema import read_attrs
from mech2ep.data.store import SimulationStore, open_store
from mech2ep.errors import Mech2epError
from mech2ep.progress import Progress

#: Voltage colours from rest (0) to plateau (1): light to dark grey, as in the paper's Fig. 2a.
VOLTAGE_COLOURS: Final = ("#e6e6e6", "#2b2b2b")
#: Colour range of the normalised voltage.
CLIM = (0.0, 1.0)
#: Title of the colour bar.
BAR_TITLE = "voltage (normalised)"
ARROW_COLOUR = "red"
#: At most this many arrows are drawn (a seeded subsample of the moving particles).
N_ARROWS = 1500
#: Length of the longest arrow, in particle spacings.
ARROW_SPACINGS = 5.0
#: No arrow for motion below this fraction of the frame's largest motion ...
MOVE_FRACTION = 0.01
#: ... or below this distance, mm.
MIN_MOVE_MM = 1e-3
#: Seed of the arrow subsample (the same particles in every frame, where they move).
ARROW_SEED = 0
#: (camera direction, up) of the view: the x–z plane seen from −y (RV on the right).
VIEW = VIEWS[2][1:]
#: Fractions of the height kept free above the heart (caption) and below it (colour bar).
TEXT_ROOM = 0.1
BAR_ROOM = 0.17
#: On-screen sphere diameter of a particle, in particle spacings.
POINT_FACTOR = 0.9
#: Window size the font sizes below are chosen for, pixels.
_BASE_SIZE = (1200, 900)


@dataclass(frozen=True)
class Frame:
    """What one picture shows.

    Attributes
    ----------
    index : frame number in the store
    time : ms
    positions : (N, 3) particle positions, mm
    voltage : (N,) normalised voltage
    step : (N, 3) motion since the previous saved frame (frame 0: since the reference), mm
    max_displacement : largest distance from the reference position, mm
    """

    index: int
    time: float
    positions: NDArray[np.float32]
    voltage: NDArray[np.float32]
    step: NDArray[np.float32]
    max_displacement: float

    @property
    def max_step(self) -> float:
        """Largest motion since the previous saved frame, mm."""
        return float(np.linalg.norm(self.step, axis=1).max(initial=0.0))


def render_frame(
    store_path_or_store: str | Path | SimulationStore,
    frame: int,
    png: str | Path,
    *,
    arrows: bool = True,
    window_size: tuple[int, int] = (1200, 900),
) -> Path:
    """Render one frame of a simulation store to a PNG.

    Parameters
    ----------
    store_path_or_store : a complete simulation store (path or fsspec URL), or an opened one
    frame : frame number (negative counts from the end)
    png : output file; must end in ``.png``; replaced atomically
    arrows : draw the motion since the previous saved frame as red arrows, the longest
        five particle spacings long
    window_size : (width, height) of the image, pixels

    Returns
    -------
    Path
        The path written.
    """
    path = check_png_path(png)
    size = check_window_size(window_size)
    store = open_with_frames(store_path_or_store)
    n_frames = len(store.time)
    if not -n_frames <= frame < n_frames:
        raise Mech2epError(f"frame {frame}: the store has frames 0..{n_frames - 1}")
    index = frame % n_frames
    reference = store.reference("positions").astype(np.float32)
    previous = _positions(store, index - 1, reference) if index > 0 else reference
    shown = _frame(store, index, reference, previous)
    scale = arrow_scale(particle_spacing(reference), shown.max_step) if arrows else None
    scene = _Scene(store, reference, _corners(_drawn_points(shown, scale)), size, n_frames)
    try:
        scene.draw(shown, scale)
        buffer = io.BytesIO()
        scene.plotter.screenshot(buffer, return_img=False)
    finally:
        scene.close()
    write_atomically(path, buffer.getvalue())
    return path


def write_video(
    store_path_or_store: str | Path | SimulationStore,
    mp4: str | Path,
    *,
    fps: int = 10,
    window_size: tuple[int, int] = (960, 720),
    arrows: bool = True,
    progress: Progress | None = None,
    compare: bool = False,
    field: str = "voltage",
) -> Path:
    """Render every frame of a simulation store to an H.264 MP4 video.

    The view and the arrow scale are the same in every frame: the camera fits the heart in
    all frames, and the largest motion between saved frames is five particle spacings long.

    Parameters
    ----------
    store_path_or_store : a complete simulation store (path or fsspec URL), or an opened one
    mp4 : output file; must end in ``.mp4``; written beside it and renamed when complete
    fps : video frames per second (one saved frame each)
    window_size : (width, height) of the rendering, pixels; the video is padded to multiples
        of 16 pixels
    arrows : draw the motion since the previous saved frame as red arrows
    progress : ``progress(done, total)``, called with the frames rendered so far after each
        one; None: quiet
    compare : a prediction store (``frames/voltage_pred``): the true voltage on the left, the
        predicted one on the right (at rest before the first predicted frame), same view
    field : the per-frame array drawn when not comparing (``voltage``, or ``voltage_pred``)

    Returns
    -------
    Path
        The path written.
    """
    path = check_video_output(mp4, fps)
    size = check_window_size(window_size)
    store = open_with_frames(store_path_or_store)
    n_frames = len(store.time)
    reference = store.reference("positions").astype(np.float32)

    # Two passes before drawing: the largest motion (the arrow scale), then the extent of
    # the heart and its arrows over all frames (the camera).
    largest = max(shown.max_step for shown in _frames(store, reference))
    scale = arrow_scale(particle_spacing(reference), largest) if arrows else None
    lo, hi = reference.min(axis=0), reference.max(axis=0)
    for shown in _frames(store, reference):
        drawn = _drawn_points(shown, scale)
        lo, hi = np.minimum(lo, drawn.min(axis=0)), np.maximum(hi, drawn.max(axis=0))

    fit = _corners(np.stack([lo, hi]))
    fields = ["voltage", "voltage_pred"] if compare else [field]
    for name in fields:
        if name != "voltage":
            store.frames_array(name, 0)  # a store without the array fails here, before drawing
    labels = ["true", "predicted"] if compare else ["predicted" if field != "voltage" else ""]
    scenes = [_Scene(store, reference, fit, size, n_frames, label) for label in labels]
    try:
        with atomic_path(path) as temp:
            writer = _open_video_writer(temp, int(fps))
            try:
                streams = [_frames(store, reference, name) for name in fields]
                for done, side_by_side in enumerate(zip(*streams, strict=True), 1):
                    images = []
                    for scene, one in zip(scenes, side_by_side, strict=True):
                        scene.draw(one, scale)
                        images.append(scene.image())
                    writer.append_data(pad_to_macro_block(np.hstack(images)))
                    if progress is not None:
                        progress(done, n_frames)
            finally:
                writer.close()
    finally:
        for scene in scenes:
            scene.close()
    return path


def store_spacing(store: SimulationStore) -> float:
    """A store's particle spacing, mm: its recorded ``dp_mm`` or its scenario's ``dp``
    (:func:`~mech2ep.data.schema.read_attrs`), else measured from the reference positions
    (:func:`particle_spacing`)."""
    info = read_attrs(store.attrs, store.where)
    for value in (info.dp, info.parameters.get("dp")):
        if isinstance(value, int | float) and not isinstance(value, bool) and value > 0:
            return float(value)
    return particle_spacing(store.reference("positions"))


def frame_positions(store: SimulationStore) -> NDArray[Any]:
    """A store's particle positions in every frame, (T, N, 3) mm: its motion, or the
    reference positions held still in every frame (a read-only view) for a store without."""
    if store.has_positions:
        return store.positions()
    reference = store.reference("positions")
    return np.broadcast_to(reference, (len(store.time), *reference.shape))


def particle_spacing(positions: NDArray[Any]) -> float:
    """Median distance from each particle to its nearest neighbour, mm (1 for < 2 particles)."""
    from scipy.spatial import cKDTree

    points = np.asarray(positions, dtype=np.float64)
    if len(points) < 2:
        return 1.0
    distance, _ = cKDTree(points).query(points, k=2)
    spacing = float(np.median(distance[:, 1]))
    return spacing if spacing > 0 else 1.0


def arrow_subsample(
    step: NDArray[Any],
    among: NDArray[np.bool_] | None = None,
    n_max: int = N_ARROWS,
    seed: int = ARROW_SEED,
) -> NDArray[np.int64]:
    """Indices of at most ``n_max`` particles whose motion is worth an arrow.

    A particle moves if ``|step|`` exceeds both :data:`MIN_MOVE_MM` and
    :data:`MOVE_FRACTION` of the largest ``|step|``; the subsample follows one seeded
    permutation, so the same particles carry arrows in every frame where they move.

    Parameters
    ----------
    step : (N, 3) motion, mm
    among : (N,) mask of the particles that may carry an arrow (default: all)
    n_max : most arrows
    seed : seed of the permutation
    """
    length = np.linalg.norm(np.asarray(step, dtype=np.float64), axis=1)
    threshold = max(MIN_MOVE_MM, MOVE_FRACTION * float(length.max(initial=0.0)))
    moving = length > threshold
    if among is not None:
        moving &= np.asarray(among, dtype=bool)
    order = np.random.default_rng(seed).permutation(len(length))
    return np.sort(order[moving[order]][:n_max])


def facing_half(
    positions: NDArray[Any], direction: tuple[float, float, float]
) -> NDArray[np.bool_]:
    """(N,) mask of the particles on the camera's side of the middle of the heart.

    ``direction`` points from the heart towards the camera; arrows drawn only there do not
    mix the near wall's motion with the far wall's.
    """
    depth = np.asarray(positions, dtype=np.float64) @ np.asarray(direction, dtype=np.float64)
    return depth >= 0.5 * (float(depth.min()) + float(depth.max()))


def caption(attrs: dict[str, Any], shown: Frame, n_frames: int) -> str:
    """Two lines: time (ms), frame, ionic model and protocol if recorded; displacement (mm).

    The model and protocol are read through the store's schema
    (:func:`~mech2ep.data.schema.read_attrs`: any schema version).
    """
    first = [f"t = {shown.time:g} ms", f"frame {shown.index} of {n_frames}"]
    info = read_attrs(attrs)
    named = [str(value) for value in (info.model, info.protocol) if value is not None]
    if named:
        first.append(" ".join(named))
    second = (
        f"max displacement {shown.max_displacement:.2f} mm, "
        f"{shown.max_step:.2f} mm since the previous frame"
    )
    return ", ".join(first) + "\n" + second


class _Scene:
    """One off-screen plotter, reused for every frame: the particles, arrows and caption."""

    def __init__(
        self,
        store: SimulationStore,
        reference: NDArray[np.float32],
        fit: NDArray[Any],
        window_size: tuple[int, int],
        n_frames: int,
        label: str = "",
    ) -> None:
        import pyvista as pv
        from matplotlib.colors import LinearSegmentedColormap

        width, height = window_size
        self.label = label
        self.attrs = store.attrs
        self.n_frames = n_frames
        self.font = min(width / _BASE_SIZE[0], height / _BASE_SIZE[1])
        self.plotter = make_plotter(window_size)
        self.cloud = pv.PolyData(reference.copy())
        self.cloud.point_data["voltage"] = np.zeros(len(reference), dtype=np.float32)
        direction, up = VIEW
        set_camera(self.plotter, fit, direction, up, width / height, top=TEXT_ROOM, bottom=BAR_ROOM)
        # Parallel scale is half the window height in mm: a spacing's size on screen, pixels.
        pixels_per_mm = height / (2.0 * self.plotter.camera.parallel_scale)
        self.plotter.add_mesh(
            self.cloud,
            scalars="voltage",
            cmap=LinearSegmentedColormap.from_list("voltage", VOLTAGE_COLOURS),
            clim=CLIM,
            render_points_as_spheres=True,
            ambient=0.45,
            diffuse=0.6,
            specular=0.0,
            point_size=max(2.0, POINT_FACTOR * particle_spacing(reference) * pixels_per_mm),
            show_scalar_bar=False,
            pickable=False,
            reset_camera=False,
        )
        bar = self.plotter.add_scalar_bar(
            title=BAR_TITLE,
            n_labels=6,
            fmt="%.1f",
            vertical=False,
            interactive=False,
            position_x=0.25,
            position_y=0.02,
            width=0.5,
            height=0.12,
            title_font_size=self._font(22),
            label_font_size=self._font(18),
            color=TEXT_COLOUR,
            font_family=FONT,
            unconstrained_font_size=True,
        )
        bar.SetTextPositionToPrecedeScalarBar()  # tick labels and title below the bar
        bar.SetVerticalTitleSeparation(self._font(4))
        self.caption = self.plotter.add_text(
            "", position=(0.5, 0.985), viewport=True, font_size=self._font(14), font=FONT
        )
        self.caption.prop.color = TEXT_COLOUR
        self.caption.prop.SetJustificationToCentered()
        self.caption.prop.SetVerticalJustificationToTop()
        self.arrows = pv.PolyData()
        self.arrow_actor = self._overlay(self.arrows)

    def _overlay(self, mesh: Any) -> Any:
        """An unlit red actor for ``mesh`` in a renderer on top, sharing the camera.

        The arrows start inside the particles' spheres, which would hide most of them.
        """
        import pyvista as pv

        actor = pv.Actor(mapper=pv.DataSetMapper(mesh))
        actor.mapper.scalar_visibility = False
        actor.prop.color = ARROW_COLOUR
        actor.prop.lighting = False
        self.overlay = add_overlay(self.plotter, share_camera=True)
        self.overlay.AddActor(actor)
        return actor

    def _font(self, size: float) -> int:
        """A font size in points at 1200 × 900 pixels, scaled to this window."""
        return max(6, round(size * self.font))

    def draw(self, shown: Frame, arrow_scale: float | None) -> None:
        """Show one frame; ``arrow_scale`` (arrow length per mm of motion) None: no arrows."""
        import pyvista as pv

        self.cloud.points = shown.positions
        self.cloud.point_data["voltage"] = shown.voltage
        chosen = _arrow_particles(shown) if arrow_scale is not None else np.zeros(0, np.int64)
        if arrow_scale is not None and len(chosen):
            starts = pv.PolyData(shown.positions[chosen])
            starts.point_data["step"] = shown.step[chosen]
            glyphs = starts.glyph(
                orient="step",
                scale="step",
                factor=arrow_scale,
                geom=pv.Arrow(tip_length=0.25, tip_radius=0.07, shaft_radius=0.025),
            )
            self.arrows.copy_from(glyphs)
        self.arrow_actor.visibility = bool(len(chosen))
        text = caption(self.attrs, shown, self.n_frames)
        self.caption.input = f"{self.label}: {text}" if self.label else text
        self.overlay.ResetCameraClippingRange()
        self.plotter.render()

    def image(self) -> NDArray[np.uint8]:
        """The current picture, (H, W, 3) RGB."""
        return np.asarray(self.plotter.screenshot(return_img=True), dtype=np.uint8)

    def close(self) -> None:
        """Release the render window."""
        self.plotter.close()


def open_with_frames(store: str | Path | SimulationStore) -> SimulationStore:
    """An opened store with at least one frame (a path or URL is opened; an incomplete store
    or one without frames is refused)."""
    opened = store if isinstance(store, SimulationStore) else open_store(store)
    if len(opened.time) == 0:
        raise Mech2epError(f"{opened.where}: the store has no frames")
    return opened


def _positions(
    store: SimulationStore, index: int, reference: NDArray[np.float32]
) -> NDArray[np.float32]:
    """Positions of one frame, mm: deformed where recorded, else the reference ones."""
    if store.has_positions:
        return np.asarray(store.positions(index), dtype=np.float32)
    return reference


def _frame(
    store: SimulationStore,
    index: int,
    reference: NDArray[np.float32],
    previous: NDArray[np.float32],
    field: str = "voltage",
) -> Frame:
    positions = _positions(store, index, reference)
    values = store.voltage(index) if field == "voltage" else store.frames_array(field, index)
    return Frame(
        index=index,
        time=float(store.time[index]),
        positions=positions,
        # unpredicted frames (NaN) are drawn at rest
        voltage=np.nan_to_num(np.asarray(values, dtype=np.float32), nan=0.0),
        step=positions - previous,
        max_displacement=float(np.linalg.norm(positions - reference, axis=1).max(initial=0.0)),
    )


def _frames(
    store: SimulationStore, reference: NDArray[np.float32], field: str = "voltage"
) -> Iterator[Frame]:
    """Every frame in order, each with its motion since the one before."""
    previous = reference
    for index in range(len(store.time)):
        shown = _frame(store, index, reference, previous, field)
        previous = shown.positions
        yield shown


def arrow_scale(spacing: float, largest: float) -> float:
    """Arrow length per mm of motion (``spacing``, ``largest``: the particle spacing and the
    largest motion, mm): the largest motion is :data:`ARROW_SPACINGS` spacings long."""
    return ARROW_SPACINGS * spacing / largest if largest > 0 else 1.0


def _arrow_particles(shown: Frame) -> NDArray[np.int64]:
    """The particles of a frame that carry arrows: moving ones on the camera's side."""
    return arrow_subsample(shown.step, facing_half(shown.positions, VIEW[0]))


def _drawn_points(shown: Frame, arrow_scale: float | None) -> NDArray[np.float32]:
    """The particles and, with ``arrow_scale``, the tips of their arrows, mm."""
    if arrow_scale is None:
        return shown.positions
    chosen = _arrow_particles(shown)
    tips = shown.positions[chosen] + arrow_scale * shown.step[chosen]
    return np.concatenate([shown.positions, tips.astype(np.float32)])


def _corners(positions: NDArray[Any]) -> NDArray[np.float64]:
    """The eight corners of the points' bounding box, mm (what the camera fits)."""
    points = np.asarray(positions, dtype=np.float64)
    lo, hi = points.min(axis=0), points.max(axis=0)
    return np.array(list(itertools.product(*zip(lo, hi, strict=True))), dtype=np.float64)

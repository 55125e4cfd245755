"""Surface videos (H.264 MP4): a store's voltage, or truth beside prediction, frame by frame.

One particle mesh, one render window and one figure serve every frame (:class:`_VideoScene`);
each frame is one row of :func:`~mech2ep.analysis.surface.grid.render_heart_grid`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mech2ep._atomic import atomic_path
from mech2ep.analysis.frames import frame_positions, open_with_frames
from mech2ep.analysis.mp4 import check_video_output, open_video_writer, pad_to_macro_block
from mech2ep.analysis.particle_mesh import ParticleMesh, build_particle_mesh
from mech2ep.analysis.scene import check_window_size, make_plotter
from mech2ep.analysis.surface.cameras import VIEWS, Cameras
from mech2ep.analysis.surface.colours import scale_of
from mech2ep.analysis.surface.cut import cut_plane
from mech2ep.analysis.surface.grid import (
    SurfaceFrame,
    check_frames,
    checked_values,
    comparison_inputs,
    frames_layout,
    row_caption,
    spread_frames,
    values_of,
)
from mech2ep.analysis.surface.layout import Layout
from mech2ep.analysis.surface.panels import PanelView
from mech2ep.analysis.surface.stores import mesh_for_store
from mech2ep.data.store import SimulationStore
from mech2ep.progress import Progress

__all__ = ["VIDEO_VIEW_SIZE", "write_comparison_video", "write_surface_video"]


#: Default size of one 3-D view of a surface video's frame, pixels (width, height).
VIDEO_VIEW_SIZE: Final = (320, 320)


def write_surface_video(
    store: str | Path | SimulationStore,
    mp4: str | Path,
    *,
    fps: int = 10,
    view_size: tuple[int, int] = VIDEO_VIEW_SIZE,
    progress: Progress | None = None,
) -> Path:
    """Every frame of a simulation store as an H.264 MP4: its voltage on the lit surface.

    Each video frame is :func:`~.stores.render_store_frame`'s picture: the three views, the
    time and the colour bar. The mesh is built once (its vertices are the particles, so a frame only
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
    path = check_video_output(mp4, fps)
    size = check_window_size(view_size)
    opened = open_with_frames(store)
    n_frames = len(opened.time)
    reference = opened.reference("positions").astype(np.float32)
    motion = frame_positions(opened).astype(np.float32, copy=False)
    name = Path(str(opened.where)).name

    def frames() -> Iterator[tuple[SurfaceFrame, str]]:
        for index in range(n_frames):
            time = float(opened.time[index])
            values = checked_values(opened.voltage(index), len(reference), "the voltage", time)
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
    :func:`~.grid.render_heart_grid`, the true voltage (left) and the predicted one (right), or
    the prediction alone without ``truth``, with the time and the frame's MAE beside them. One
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
    path = check_video_output(mp4, fps)
    size = check_window_size(view_size)
    x, t, pred, true, predicted = comparison_inputs(positions, time, prediction, truth)
    chosen = predicted if frames is None else spread_frames(predicted, frames)
    mesh = mesh if mesh is not None else build_particle_mesh(reference, dp)
    ref = mesh.check_positions(reference)
    lead = f"{title}: " if title else ""

    def shown() -> Iterator[tuple[SurfaceFrame, str]]:
        for k in chosen:
            frame = SurfaceFrame(float(t[k]), x[k], None if true is None else true[k], pred[k])
            yield check_frames(mesh, [frame])[0], f"{lead}frame {k} of {len(t)}"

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
    try:
        with atomic_path(path) as temp:
            writer = open_video_writer(temp, int(fps))
            try:
                for done, (frame, title) in enumerate(frames, start=1):
                    writer.append_data(pad_to_macro_block(scene.image(frame, title)))
                    if progress is not None:
                        progress(done, total)
            finally:
                writer.close()
    finally:
        scene.close()
    return path


class _VideoScene:
    """Frames drawn as one row of :func:`~.grid.render_heart_grid` (a panel per column), from one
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
        cameras = Cameras([fit], width / height)  # fits every frame drawn
        y0 = cut_plane(reference)
        self.columns = list(columns)
        self.view_size = view_size
        self.views = [
            PanelView(mesh, reference, y0, cameras, scale_of(kind)) for _, kind in columns
        ]
        n_views = len(VIEWS) * len(self.columns)
        self.plotter = make_plotter((width * n_views, height), shape=(1, n_views), border=False)
        self.layout: Layout | None = None

    def image(self, frame: SurfaceFrame, title: str) -> NDArray[np.uint8]:
        """One frame drawn: the panels, its time (and MAE), the colour bars and ``title``,
        (H, W, 3) RGB."""
        for column, (view, (_, kind)) in enumerate(zip(self.views, self.columns, strict=True)):
            view.draw(self.plotter, (0, column), frame.positions, values_of(frame, kind))
        self.plotter.render()  # once for all actors (a screenshot renders the first frame only)
        views = np.asarray(self.plotter.screenshot(return_img=True), np.uint8)[..., :3]
        if self.layout is None:
            self.layout = frames_layout(views, [frame], self.columns, self.view_size, title, None)
        return self.layout.show(views, [row_caption(frame)], title)

    def close(self) -> None:
        """Release the render window and the figure."""
        import matplotlib.pyplot as plt

        self.plotter.close()
        if self.layout is not None:
            plt.close(self.layout.figure)

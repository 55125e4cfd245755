"""``mech2ep export``: a simulation store as a ParaView time series (VTU + PVD), a PNG, an MP4."""

from __future__ import annotations

from pathlib import Path

import typer

from mech2ep.errors import Mech2epError


def export(
    store: str = typer.Argument(..., help="Simulation store (a *.zarr directory or fsspec URL)."),
    vtu: Path | None = typer.Option(
        None, "--vtu", help="Output directory: <store>.pvd and one <store>_<frame>.vtu per frame."
    ),
    every: int = typer.Option(1, "--every", help="Write every K-th saved frame (from the first)."),
    png: Path | None = typer.Option(
        None, "--png", help="Render one frame: voltage on the deformed heart (see --style)."
    ),
    frame: int = typer.Option(-1, "--frame", help="Frame for --png (negative: from the end)."),
    style: str = typer.Option(
        "surface",
        "--style",
        help="--png picture and --mp4 frames: surface (lit surface from two sides and a "
        "long-axis cut) or particles (particles seen from one side with motion arrows, paper "
        "Fig. 2) [surface].",
    ),
    arrows: bool = typer.Option(
        False,
        "--arrows",
        help="--png --style surface: also arrows of the motion since the previous saved frame "
        "on a seeded subsample of the surface (the particle picture always has them).",
    ),
    mp4: Path | None = typer.Option(
        None, "--mp4", help="Render every frame into an MP4 video (see --style)."
    ),
    fps: int = typer.Option(10, "--fps", help="Frames per second of --mp4."),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace a non-empty --vtu directory once the new one is done."
    ),
) -> None:
    """Export a simulation store: ParaView files (--vtu), a picture (--png), a video (--mp4)."""
    from mech2ep.cli.progress import count_bar
    from mech2ep.data import export_vtu, open_store

    if vtu is None and png is None and mp4 is None:
        raise Mech2epError("nothing to write: give --vtu DIR, --png FILE and/or --mp4 FILE")
    if fps < 1:
        raise Mech2epError(f"--fps {fps}: must be ≥ 1")
    if style not in ("surface", "particles"):
        raise Mech2epError(f"--style {style}: choose surface or particles")
    _check_outputs(vtu=vtu, png=png, mp4=mp4, overwrite=overwrite)
    opened = open_store(store)  # refuse a foreign or incomplete store before the progress bar
    if png is not None:
        from mech2ep.analysis.frames import render_frame
        from mech2ep.analysis.heart_render import render_store_frame

        n_frames = len(opened.time)
        if not -n_frames <= frame < n_frames:
            raise Mech2epError(f"--frame {frame}: the store has {n_frames} frames")
        if style == "surface":
            written = render_store_frame(opened, frame % n_frames, png, arrows=arrows)
        else:
            written = render_frame(opened, frame % n_frames, png)
        typer.echo(f"wrote {written}: frame {frame % n_frames} at {opened.time[frame]:g} ms")
    if mp4 is not None:
        from mech2ep.analysis.frames import write_video
        from mech2ep.analysis.heart_render import write_surface_video

        video = write_surface_video if style == "surface" else write_video
        with count_bar("rendering frames") as report:
            written = video(opened, mp4, fps=fps, progress=report)
        typer.echo(f"wrote {written}: {len(opened.time)} frames at {fps} fps")
    if vtu is None:
        return
    frames = 0
    with count_bar("writing VTU files") as bar:

        def report(done: int, total: int) -> None:
            nonlocal frames
            frames = done
            bar(done, total)

        pvd = export_vtu(opened, vtu, every=every, overwrite=overwrite, progress=report)
    typer.echo(f"wrote {frames} frames to {vtu}: open {pvd} in ParaView")


def _check_outputs(
    *, vtu: Path | None, png: Path | None, mp4: Path | None, overwrite: bool
) -> None:
    """Every output's place, before the store is read and anything is drawn: the picture and
    the video are replaced (as before), a non-empty --vtu folder only with --overwrite."""
    from mech2ep.analysis.scene import check_png_path
    from mech2ep.cli.checks import check_output, is_empty_folder

    if png is not None:
        check_output(check_png_path(png), what="--png", overwrite=None)
    if mp4 is not None:
        if mp4.suffix.lower() != ".mp4":
            raise Mech2epError(f"--mp4 {mp4}: the video file must end in .mp4")
        check_output(mp4, what="--mp4", overwrite=None)
    if vtu is not None:
        check_output(vtu, what="--vtu", overwrite=None, folder=True)
        if vtu.is_dir() and not overwrite and not is_empty_folder(vtu):  # an empty one is filled
            raise Mech2epError(
                f"--vtu {vtu}: exists and is not empty; choose another --vtu or pass --overwrite"
            )

"""``mech2ep export``: a simulation store as a ParaView time series (VTU + PVD), a PNG, an MP4,
or as an imager would see its motion (``--observe KIND --npz FILE``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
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
        False,
        "--overwrite",
        help="Replace a non-empty --vtu directory once the new one is done, or an --npz file.",
    ),
    observe: str | None = typer.Option(
        None,
        "--observe",
        help="Motion as an imager records it, written to --npz (a motion file predict reads): "
        "grid (volumetric tracking on a regular grid), walls (surface points only) or slices "
        "(a stack of planes, in-plane motion) (docs/imaging.md).",
    ),
    npz: Path | None = typer.Option(None, "--npz", help="--observe: the motion file (.npz)."),
    spacing: float | None = typer.Option(
        None, "--spacing", help="--observe grid: node spacing, mm [4]; slices: plane spacing [8]."
    ),
    smoothing: float | None = typer.Option(
        None, "--smoothing", help="--observe grid: Gaussian kernel std, mm (at least dp/2) [2]."
    ),
    noise: float = typer.Option(
        0.0, "--noise", help="--observe: Gaussian noise per component, mm [0]."
    ),
    interval: float | None = typer.Option(
        None, "--interval", help="--observe: frame interval, ms [the store's saved frames]."
    ),
    thickness: float | None = typer.Option(
        None, "--thickness", help="--observe slices: slice thickness, mm [the particle spacing]."
    ),
    axis: str | None = typer.Option(
        None, "--axis", help="--observe slices: plane normal x, y or z (z: short-axis) [z]."
    ),
    seed: int = typer.Option(0, "--seed", help="--observe: the noise's seed."),
) -> None:
    """Export a simulation store: ParaView files (--vtu), a picture (--png), a video (--mp4),
    the motion an imager would record (--observe KIND --npz FILE)."""
    from mech2ep.cli.progress import count_bar
    from mech2ep.data import export_vtu, open_store

    observation = _observation_options(
        observe, npz, overwrite, spacing=spacing, smoothing=smoothing, noise=noise,
        interval=interval, thickness=thickness, axis=axis, seed=seed,
    )  # fmt: skip
    if vtu is None and png is None and mp4 is None and observe is None:
        raise Mech2epError(
            "nothing to write: give --vtu DIR, --png FILE, --mp4 FILE and/or --observe KIND "
            "--npz FILE"
        )
    if fps < 1:
        raise Mech2epError(f"--fps {fps}: must be ≥ 1")
    if style not in ("surface", "particles"):
        raise Mech2epError(f"--style {style}: choose surface or particles")
    _check_outputs(vtu=vtu, png=png, mp4=mp4, overwrite=overwrite)
    opened = open_store(store)  # refuse a foreign or incomplete store before the progress bar
    if observe is not None and npz is not None:
        _write_observation(opened, observe, npz, observation)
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


#: The options each observation model takes (besides --noise, --interval, --seed).
OBSERVE_OPTIONS = {"grid": ("spacing", "smoothing"), "walls": (),
                   "slices": ("spacing", "thickness", "axis")}  # fmt: skip


def _observation_options(
    kind: str | None, npz: Path | None, overwrite: bool, **given: Any
) -> dict[str, Any]:
    """The observation model's parameters, checked before the store is read."""
    from mech2ep.cli.checks import check_output

    if kind is None:
        if npz is not None:
            raise Mech2epError("--npz: give --observe grid|walls|slices (what to record)")
        used = [f"--{k}" for k in ("spacing", "smoothing", "thickness", "axis", "interval")
                if given[k] is not None]  # fmt: skip
        used += [f"--{k}" for k in ("noise", "seed") if given[k]]
        if used:
            raise Mech2epError(f"{', '.join(used)}: options of --observe; give --observe KIND")
        return {}
    if kind not in OBSERVE_OPTIONS:
        raise Mech2epError(f"--observe {kind}: choose one of {', '.join(OBSERVE_OPTIONS)}")
    if npz is None:
        raise Mech2epError(f"--observe {kind}: give --npz FILE for the motion file")
    if npz.suffix.lower() != ".npz":
        raise Mech2epError(f"--npz {npz}: the motion file must end in .npz")
    check_output(npz, what="--npz", overwrite=overwrite)
    foreign = [
        f"--{k}" for k in ("spacing", "smoothing", "thickness", "axis")
        if given[k] is not None and k not in OBSERVE_OPTIONS[kind]
    ]  # fmt: skip
    if foreign:
        raise Mech2epError(f"{', '.join(foreign)}: not an option of --observe {kind}")
    for name in ("spacing", "interval", "thickness"):
        value = given[name]
        if value is not None and not (np.isfinite(value) and value > 0):
            raise Mech2epError(f"--{name} {value:g}: must be > 0")
    if given["smoothing"] is not None and not given["smoothing"] >= 0:
        raise Mech2epError(f"--smoothing {given['smoothing']:g}: must be ≥ 0")
    if not given["noise"] >= 0:
        raise Mech2epError(f"--noise {given['noise']:g}: must be ≥ 0 mm")
    if given["axis"] is not None and given["axis"] not in ("x", "y", "z"):
        raise Mech2epError(f"--axis {given['axis']}: choose x, y or z")
    keep = ("noise", "interval", "seed", *OBSERVE_OPTIONS[kind])
    return {k: v for k, v in given.items() if k in keep and v is not None}


def _write_observation(store: Any, kind: str, npz: Path, parameters: dict[str, Any]) -> None:
    """Record ``store``'s motion with the observation model and write the motion file."""
    from mech2ep._atomic import atomic_path
    from mech2ep.data.imaging import observe

    imaged = observe(store, kind, **parameters)
    with atomic_path(npz) as temp:
        savez: Any = np.savez  # its stub takes **arrays for allow_pickle's bool
        savez(temp, **imaged.as_npz())
    points = imaged.observation
    typer.echo(
        f"wrote {npz}: {kind}, {points.n_points} points × {points.n_frames} frames "
        f"(of {len(store.reference('positions'))} particles × {len(store.time)} frames)"
    )

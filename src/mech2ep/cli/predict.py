"""``mech2ep predict``: a trained model + motion (store, NPZ, VTU, PVD) → a prediction store."""

from __future__ import annotations

import sys
from contextlib import ExitStack
from pathlib import Path
from typing import TYPE_CHECKING

import typer

if TYPE_CHECKING:
    from mech2ep.data.pose import Pose


def predict(
    model: str = typer.Option(
        "pretrained",
        "--model",
        help="Checkpoint (e.g. RUN/best.pt) or a shipped model's name [pretrained].",
    ),
    motion: str = typer.Option(
        ...,
        "--input",
        help="Motion: a simulation store (*.zarr), an .npz with positions (T, N, 3) mm "
        "(optionally time (T,) ms), a directory of .vtu files or a .pvd file.",
    ),
    out: Path = typer.Option(..., "--out", help="Prediction store to write (PRED.zarr)."),
    points: Path | None = typer.Option(
        None,
        "--points",
        help="Predict at these points (a mesh: .vtu, .vtk, ...; or an .npz with points (M, 3) "
        "mm), given at rest in the motion's coordinates, instead of at the tracked points: "
        "motion observed elsewhere (a grid, walls, slices). Needs a model trained with "
        "imaging augmentation (docs/imaging.md).",
    ),
    uncertainty: bool = typer.Option(
        False,
        "--uncertainty",
        help="Also write voltage_std, the predicted standard deviation of the voltage (a model "
        "trained with the gaussian_nll loss; docs/imaging.md, Confidence).",
    ),
    device: str = typer.Option("cpu", "--device", help="cpu or cuda."),
    batch_size: int = typer.Option(4, "--batch-size", help="Windows per network call."),
    backend: str = typer.Option(
        "auto",
        "--backend",
        help="auto (dense on the CPU, sparse on CUDA) | sparse (ocnn) | dense (conv3d grids: "
        "the same prediction, 3-4x faster on the CPU) [auto].",
    ),
    align: str = typer.Option(
        "auto",
        "--align",
        help="auto (estimate the heart's pose and predict in the training frame: long axis z, "
        "RV toward +x; docs/predict.md, Pose) | none (predict from the motion as given) "
        "[auto].",
    ),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace an existing --out once the new store is complete."
    ),
    png: Path | None = typer.Option(
        None, "--png", help="Also draw predicted (and true) voltage at a few frames, and the MAE."
    ),
    activation_png: Path | None = typer.Option(
        None,
        "--activation-png",
        help="Also the activation maps of the true and the predicted voltage (needs the input's "
        "voltage).",
    ),
    mp4: Path | None = typer.Option(
        None,
        "--mp4",
        help="Also a video of the predicted frames: true beside predicted voltage (predicted "
        "alone if the input has no voltage), see --style.",
    ),
    style: str = typer.Option(
        "surface",
        "--style",
        help="--mp4 frames: surface (lit surface from two sides and a long-axis cut, as --png) "
        "or particles (particles seen from one side with motion arrows, every frame) "
        "[surface].",
    ),
) -> None:
    """Predict the voltage of every frame from the heart's motion; write a store (PRED.zarr)."""
    from mech2ep.cli.progress import count_bar
    from mech2ep.data.pose import check_align
    from mech2ep.nn.predict import predict as run_prediction

    check_align(align, "--align")
    _check_outputs(out, overwrite, png=png, activation_png=activation_png, mp4=mp4)
    if style not in ("surface", "particles"):
        from mech2ep.errors import Mech2epError

        raise Mech2epError(f"--style {style}: choose surface or particles")

    with ExitStack() as stack:
        # a bar only on a terminal; logs get the summary alone
        report = (
            stack.enter_context(count_bar("predicting", stderr=False))
            if sys.stdout.isatty()
            else None
        )
        result = run_prediction(
            model,
            motion,
            out,
            device=device,
            batch_size=batch_size,
            overwrite=overwrite,
            progress=report,
            backend=backend,
            align=align,
            points=points,
            uncertainty=uncertainty,
        )
    summary = (
        f"wrote {result.path}: {result.n_frames} frames × {result.n_points} points, "
        f"{result.predicted} frames predicted in {result.wall_s:.1f} s"
    )
    if result.mae is not None:
        summary += f", MAE {result.mae:.4f} against the input's voltage"
    typer.echo(summary)
    if result.alignment is not None:
        typer.echo(_alignment_line(result.alignment))
    if png is not None:
        from mech2ep.analysis.prediction import render_prediction

        typer.echo(f"wrote {render_prediction(result.path, png)}")
    if activation_png is not None:
        from mech2ep.analysis.prediction import render_activation_maps

        typer.echo(f"wrote {render_activation_maps(result.path, activation_png)}")
    if mp4 is not None:
        typer.echo(f"wrote {_video(result.path, mp4, style)}")


def _alignment_line(pose: Pose) -> str:
    """One line on the pose the motion was predicted in (``--align auto``)."""
    if pose.ambiguous:
        return "alignment: kept the input's orientation; " + "; ".join(pose.warnings[:-1])
    if pose.is_identity:
        return f"alignment: already in the training frame (estimate {pose.angle_deg:.1f}° from it)"
    return f"alignment: turned {pose.angle_deg:.1f}° into the training frame"


def _check_outputs(
    out: Path,
    overwrite: bool,
    *,
    png: Path | None,
    activation_png: Path | None,
    mp4: Path | None,
) -> None:
    """Every output's place, before the motion is read or the model loaded: the store only
    with --overwrite if it exists, the pictures and the video replaced (as before)."""
    from mech2ep.analysis.scene import check_png_path
    from mech2ep.cli.checks import check_output
    from mech2ep.errors import Mech2epError

    check_output(out, what="--out", overwrite=overwrite, folder=True)
    for option, picture in (("--png", png), ("--activation-png", activation_png)):
        if picture is not None:
            check_output(check_png_path(picture), what=option, overwrite=None)
    if mp4 is not None:
        if mp4.suffix.lower() != ".mp4":
            raise Mech2epError(f"--mp4 {mp4}: the video file must end in .mp4")
        check_output(mp4, what="--mp4", overwrite=None)


def _video(store: Path, mp4: Path, style: str) -> Path:
    """The prediction store's video: lit surface (predicted frames) or particles (all)."""
    from mech2ep.analysis.frames import write_video
    from mech2ep.analysis.prediction import write_prediction_video
    from mech2ep.cli.progress import count_bar
    from mech2ep.data.store import open_store

    opened = open_store(store)
    with count_bar("rendering") as report:
        if style == "surface":
            return write_prediction_video(opened, mp4, progress=report)
        truth = bool(opened.attrs.get("ground_truth", False))
        return write_video(opened, mp4, compare=truth, field="voltage_pred", progress=report)

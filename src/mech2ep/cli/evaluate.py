"""``mech2ep evaluate``: a model's scores on simulations, beside the mean predictor's."""

from __future__ import annotations

from pathlib import Path

import typer


def evaluate(
    data: list[str] = typer.Option(
        ..., "--data", help="Dataset directories, directories of stores or stores (repeatable)."
    ),
    model: str = typer.Option(
        "pretrained",
        "--model",
        help="Checkpoint (e.g. RUN/best.pt) or a shipped model's name [pretrained].",
    ),
    out: Path = typer.Option(..., "--out", help="Report directory (metrics.json, metrics.csv)."),
    mean: float | None = typer.Option(
        None,
        "--mean",
        help="The mean predictor's voltage (default: the training mean the checkpoint holds).",
    ),
    batch_size: int = typer.Option(4, "--batch-size", help="Windows per network call."),
    viewer: int = typer.Option(
        8, "--viewer", help="Simulations shown in the page's 3-D viewer (0: none) [8]."
    ),
    figures: int = typer.Option(
        4,
        "--figures",
        help="Simulations drawn as truth | prediction | difference and as activation maps on "
        "the lit heart, each with a video unless --no-videos (0: none) [4].",
    ),
    videos: bool = typer.Option(
        True,
        "--videos/--no-videos",
        help="An MP4 of truth beside prediction on the lit heart for each drawn simulation "
        "(up to 60 frames; about 20 s each on two busy cores) [--videos].",
    ),
    workers: int = typer.Option(
        1,
        "--workers",
        help="Processes predicting and scoring simulations at once, each with an equal share "
        "of the cores and its own copy of the model [1].",
    ),
    backend: str = typer.Option(
        "auto",
        "--backend",
        help="auto (dense: evaluation runs on the CPU) | sparse (ocnn) | dense (conv3d grids: "
        "the same scores, 3-4x faster on the CPU) [auto].",
    ),
) -> None:
    """Predict every simulation from its motion and score it: MAE (all frames and frames with a
    wave) beside the mean predictor's, activation-map correlation, focal-origin distance."""
    import torch

    from mech2ep.analysis.evaluate import evaluate as run_evaluation
    from mech2ep.analysis.evaluate import write_report
    from mech2ep.analysis.metrics import aggregate
    from mech2ep.cli.checks import check_output, made_folder
    from mech2ep.cli.progress import count_bar
    from mech2ep.data.collect import collect_stores
    from mech2ep.errors import Mech2epError
    from mech2ep.nn.checkpoint import read_checkpoint
    from mech2ep.nn.model import resolve_backend

    _check_counts(viewer=viewer, figures=figures, workers=workers)
    # before any work, not in each worker; evaluation runs on the CPU
    backend = resolve_backend(backend, torch.device("cpu"), "--backend")
    check_output(out, what="--out", overwrite=None, folder=True)  # the report is rewritten
    stores = collect_stores(data)
    recorded = read_checkpoint(model).get("data") or {}
    trained_on = set(recorded.get("train_stores") or [])
    seen = [s for s in stores if s in trained_on]
    if seen:
        raise Mech2epError(f"{seen[0]}: the model was trained on it; evaluate held-out data")
    if mean is None:
        if recorded.get("target_mean") is None:
            raise Mech2epError(f"{model}: no training mean recorded; pass --mean")
        mean = float(recorded["target_mean"])
    # the folder only now, after the inputs; one this run made goes again if the run fails
    with made_folder(out, "--out"), count_bar("evaluating") as report:
        rows = run_evaluation(
            model,
            stores,
            mean,
            batch_size=batch_size,
            progress=report,
            viewer_folder=out,
            viewer_count=viewer,
            figure_folder=out,
            figure_count=figures,
            videos=videos,
            workers=workers,
            backend=backend,
        )
        context = {"model": model, "data": ", ".join(data), "mean predictor": f"{mean:.4f}"}
        folder = write_report(rows, out, context)
    typer.echo(
        f"{len(rows)} simulations, mean predictor {mean:.3f}; wrote {folder}/index.html, "
        "metrics.json, metrics.csv and figures"
    )
    typer.echo(
        f"{'model':6} {'protocol':8} {'scar':5} {'n':>3} {'MAE':>7} {'mean':>7} {'ratio':>6} "
        f"{'MAE wave':>9} {'mean wave':>9} {'act r':>6} {'origin':>7}"
    )
    for row in aggregate(rows, ("model", "protocol", "scar")) + aggregate(rows, ()):
        typer.echo(
            f"{_text(row, 'model', 'all'):6} {_text(row, 'protocol', ''):8} "
            f"{_yes(row.get('scar')):5} {row['n']:3d} {_f(row['mae'])} {_f(row['mae_mean'])} "
            f"{_f(row.get('ratio_to_mean'), 6, 2)} {_f(row['mae_wave'], 9)} "
            f"{_f(row['mae_mean_wave'], 9)} {_f(row['activation_correlation'], 6, 2)} "
            f"{_f(row['origin_distance_mm'], 7, 1)}"
        )


def _check_counts(*, viewer: int, figures: int, workers: int) -> None:
    """One-line errors for counts out of range, before any work."""
    from mech2ep.errors import Mech2epError

    for option, value in (("--viewer", viewer), ("--figures", figures)):
        if value < 0:
            raise Mech2epError(f"{option} {value}: must be ≥ 0 (0: none)")
    if workers < 1:
        raise Mech2epError(f"--workers {workers}: must be ≥ 1 (1: evaluate in this process)")


def _f(value: float | None, width: int = 7, digits: int = 3) -> str:
    return f"{'—':>{width}}" if value is None else f"{value:{width}.{digits}f}"


def _text(row: dict[str, object], key: str, absent: str) -> str:
    """The row's ``key`` as text: ``absent`` for the overall row, "—" where unknown."""
    if key not in row:
        return absent
    return "—" if row[key] is None else str(row[key])


def _yes(value: object) -> str:
    return "" if value is None else ("yes" if value else "no")

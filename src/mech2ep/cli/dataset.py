"""``mech2ep dataset build | spec | info``: the paper's parameter space, built on Dask."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

dataset_app = typer.Typer(
    help="Datasets of simulations: the Table 3 parameter space, built in parallel on Dask.",
    no_args_is_help=True,
)


def _opt(help_text: str, *names: str) -> Any:
    return typer.Option(None, *names, help=help_text, show_default=False)


@dataset_app.command("build")
def build_command(
    out: str = typer.Option(
        ...,
        "--out",
        "-o",
        help="Dataset directory (created or resumed): a local path or an fsspec URL "
        "(s3://bucket/ds, gcs://bucket/ds, file:///path; s3 needs s3fs, gcs gcsfs) that the "
        "client and every worker can write.",
    ),
    spec: Path | None = _opt(
        "Dataset spec YAML (`mech2ep dataset spec`); default: the recorded one when resuming, "
        "else Table 3.",
        "--spec",
    ),
    n: int | None = _opt("Number of simulations (default: the spec's n, 1000).", "--n"),
    seed: int | None = _opt("Dataset seed: draw i comes from (seed, i) [0].", "--seed", "-s"),
    scheduler: str | None = _opt(
        "Address of a running Dask scheduler (tcp://host:8786); default: a LocalCluster.",
        "--scheduler",
    ),
    workers: int = typer.Option(2, "--workers", "-j", help="LocalCluster worker processes."),
    dp: float | None = _opt("Override the particle spacing, mm (coarse test sets).", "--dp"),
    duration: float | None = _opt("Override every simulation's duration, ms.", "--duration"),
    device: str = typer.Option(
        "auto", "--device", help="Simulation device: auto, numpy, cpu, cuda (see simulate)."
    ),
) -> None:
    """Simulate every index not yet complete; rerun the same command to resume."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from mech2ep.data.build import build_dataset
    from mech2ep.data.spec import load_spec

    the_spec = load_spec(spec) if spec is not None else None
    console = Console(stderr=True)
    columns = (
        TextColumn("simulations"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[failed]} failed"),
        TimeElapsedColumn(),
    )
    with Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task("build", total=None, failed=0)

        def progress(done: int, failed: int, total: int) -> None:
            bar.update(task, total=total, completed=done + failed, failed=failed)

        summary = build_dataset(
            the_spec,
            out,
            n=n,
            seed=seed,
            scheduler=scheduler,
            workers=workers,
            dp=dp,
            duration=duration,
            device=device,
            progress=progress,
        )
    table = Table(title=f"{out}: {summary.n} simulations")
    table.add_column("")
    table.add_column("count", justify="right")
    complete = sum(1 for r in summary.rows if r.get("status") == "complete")
    for label, value in (
        ("already complete (skipped)", summary.skipped),
        ("run now", summary.ran),
        ("  completed", summary.completed),
        ("  failed", summary.failed),
        ("complete in the dataset", complete),
        ("wall time, s", f"{summary.wall_s:.1f}"),
    ):
        table.add_row(label, str(value))
    Console().print(table)
    failures = [r for r in summary.rows if r.get("status") != "complete"]
    for row in failures[:20]:
        typer.echo(f"failed {row['index']:05d}: {row.get('error')}", err=True)
    if failures:
        typer.echo(f"{len(failures)} failed; rerun the same command to retry them", err=True)


@dataset_app.command("spec")
def spec_command(
    scar: bool = typer.Option(False, "--scar", help="The variant with scars (p_scar drawn)."),
    n: int | None = _opt("Number of simulations [1000].", "--n"),
) -> None:
    """Print the default dataset spec (paper Table 3) as YAML."""
    from mech2ep.data.spec import parse_spec, spec_to_yaml

    spec = parse_spec({"scar": scar, **({} if n is None else {"n": n})})
    typer.echo(spec_to_yaml(spec), nl=False)


@dataset_app.command("info")
def info_command(
    directory: str = typer.Argument(
        ..., help="A dataset directory or URL (s3://..., file://...) from `dataset build`."
    ),
    png: Path | None = _opt("Also write a PNG of the parameter histograms.", "--png"),
) -> None:
    """Counts by model × protocol × scar, frames, samples, disk size and failures."""
    from rich.console import Console
    from rich.table import Table

    from mech2ep.data.build import dataset_info

    info = dataset_info(directory)
    # Plain lines, not a table title: rich wraps titles to the table's width, which split the
    # count phrase whenever the path was long.
    typer.echo(f"dataset {directory}")
    typer.echo(f"{info['complete']} of {info['n']} complete (seed {info['seed']})")
    table = Table()
    for col in ("model", "protocol", "scar", "complete", "failed"):
        table.add_column(col, justify="right" if col in ("complete", "failed") else "left")
    for c in info["counts"]:
        table.add_row(
            c["model"],
            c["protocol"],
            "yes" if c["scar"] else "no",
            str(c["complete"]),
            str(c["failed"]),
        )
    console = Console()
    console.print(table)
    overrides = ", ".join(f"--{k} {v}" for k, v in info["overrides"].items() if v is not None)
    typer.echo(
        f"frames {info['frames']}, samples (6-frame windows, stride 1) {info['samples']}, "
        f"disk {info['disk_bytes'] / 1e6:.1f} MB"
        + (f", overrides {overrides}" if overrides else "")
    )
    if info["missing"]:
        typer.echo(f"not yet run: {len(info['missing'])} simulations")
    if info["leftovers"]:
        typer.echo(f"temporary stores of an interrupted build: {info['leftovers']}")
    for failure in info["failures"]:
        typer.echo(f"failed {failure['index']:05d}: {failure['error']}")
    if png is not None:
        from mech2ep.analysis.dataset_figure import plot_parameter_histograms

        typer.echo(f"wrote {plot_parameter_histograms(directory, png)}")


@dataset_app.command("samples")
def samples_command(
    directory: Path = typer.Argument(..., help="Dataset directory (from `dataset build`)."),
    png: Path = typer.Option(
        ..., "--png", help="Output PNG of a few samples, augmented as `mech2ep train` does."
    ),
    n: int = typer.Option(4, "--n", help="Number of samples to draw."),
    seed: int = typer.Option(0, "--seed", "-s", help="Seed of the augmentation draws."),
    plain: bool = typer.Option(False, "--plain", help="Without augmentation."),
) -> None:
    """Render a few (augmented) training samples: displacement arrows, target voltage."""
    from mech2ep.analysis.samples_figure import render_samples
    from mech2ep.analysis.scene import check_png_path
    from mech2ep.data.augment import TRAINING_DEFAULT, Augmentation
    from mech2ep.data.samples import SampleDataset
    from mech2ep.errors import Mech2epError

    if n < 1:
        raise Mech2epError(f"--n {n}: must be ≥ 1")
    stores: list[Any] = sorted((directory / "sims").glob("*.zarr"))
    if not stores:
        raise Mech2epError(f"{directory}: no simulation stores under sims/ (build it first)")
    augment = None if plain else Augmentation(**TRAINING_DEFAULT)
    dataset = SampleDataset(stores, augment=augment, seed=seed)
    if len(dataset) == 0:
        raise Mech2epError(f"{directory}: no store has 6 frames (the window of a sample)")
    written = render_samples(dataset, check_png_path(png), n=min(n, len(dataset)), seed=seed)
    typer.echo(f"wrote {written}: {min(n, len(dataset))} of {len(dataset)} samples")

"""``mech2ep dataset build | spec | info | samples | verify``: the paper's parameter space, built
on Dask, and its stores checked."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from mech2ep.registry import DEFAULT_SIMULATOR, SIMULATORS, choices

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
    allow_failures: bool = typer.Option(
        False,
        "--allow-failures",
        help="Exit 0 even if some simulations failed (they stay recorded as failed).",
    ),
    simulator: str | None = _opt(
        f"The simulator of every simulation: {choices(SIMULATORS)} "
        f"\\[the spec's; its default {DEFAULT_SIMULATOR}].",
        "--simulator",
    ),
) -> None:
    """Simulate every index not yet complete; rerun the same command to resume.

    Exits 1 when a simulation failed, unless --allow-failures.
    """
    from rich.console import Console
    from rich.table import Table

    from mech2ep.cli.checks import check_output
    from mech2ep.data.build import build_dataset
    from mech2ep.data.remote import is_url
    from mech2ep.data.spec import load_spec

    if not is_url(out):  # a folder to create or resume: not a file, not under one, writable
        check_output(out, what="--out", overwrite=None, folder=True)
    if simulator is not None:  # an unknown name fails in one line naming the flag
        from mech2ep.data.simulator import get_simulator

        get_simulator(simulator, "--simulator")
    the_spec = load_spec(spec) if spec is not None else None
    bar = _BuildBar()
    try:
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
            progress=bar,
            simulator=simulator,
        )
    finally:
        bar.close()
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
    _report_failures(summary.rows, summary.n, allow=allow_failures)


class _BuildBar:
    """The build's transient progress bar, a ``progress(done, failed, total)`` callback.

    It opens at the first report, after every check of the build, and draws only on a
    terminal, so an error before, during or after it prints as one line of its own.
    """

    def __init__(self) -> None:
        self._bar: Any = None
        self._task: Any = None

    def __call__(self, done: int, failed: int, total: int) -> None:
        if self._bar is None:
            self._open()
        self._bar.update(self._task, total=total, completed=done + failed, failed=failed)

    def _open(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        console = Console(stderr=True)
        columns = (
            TextColumn("simulations"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[failed]} failed"),
            TimeElapsedColumn(),
        )
        self._bar = Progress(
            *columns, console=console, transient=True, disable=not console.is_terminal
        )
        self._bar.start()
        self._task = self._bar.add_task("build", total=None, failed=0)

    def close(self) -> None:
        """Erase the bar (if it opened)."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


#: What to do about each kind of failure (mech2ep.data.build.failure_kind).
_ADVICE = {
    "deterministic": "the simulation raised, so the same spec, seed and index fail the same "
    "way on a rerun: change what the error names (in a spec for a new --out)",
    "transient": "a worker was killed or ran out of memory or time, or a disk or connection "
    "failed: rerun the same command to retry them",
}


def _report_failures(rows: list[dict[str, Any]], n: int, *, allow: bool) -> None:
    """One line per failed simulation of the ``n`` (the first 20), then one line of advice
    per kind of failure, an error unless ``allow``."""
    from mech2ep.data.build import row_failure
    from mech2ep.errors import Mech2epError

    every = {int(r["index"]): row_failure(r) for r in rows}
    kinds = {index: kind for index, kind in every.items() if kind is not None}
    if not kinds:
        return
    errors = {int(r["index"]): r.get("error") for r in rows}
    for index in sorted(kinds)[:20]:
        typer.echo(f"failed {index:05d} ({kinds[index]}): {errors[index]}", err=True)
    counts = {k: sum(v == k for v in kinds.values()) for k in _ADVICE}
    advice = "; ".join(f"{c} {k}: {_ADVICE[k]}" for k, c in counts.items() if c)
    line = f"{len(kinds)} of {n} simulations failed ({advice})"
    if not allow:
        raise Mech2epError(f"{line}; --allow-failures accepts them")
    typer.echo(f"{line}; accepted (--allow-failures)", err=True)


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

    from mech2ep.cli.checks import check_output
    from mech2ep.data.build import dataset_info

    if png is not None:  # a bad place fails before the dataset is read
        from mech2ep.analysis.scene import check_png_path

        check_output(check_png_path(png), what="--png", overwrite=None)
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
    directory: str = typer.Argument(
        ..., help="A dataset directory or URL (from `dataset build`), or a folder of stores."
    ),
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
    from mech2ep.cli.checks import check_output
    from mech2ep.data.augment import TRAINING_DEFAULT, Augmentation
    from mech2ep.data.collect import collect_stores
    from mech2ep.data.samples import SampleDataset
    from mech2ep.errors import Mech2epError

    if n < 1:
        raise Mech2epError(f"--n {n}: must be ≥ 1")
    check_output(check_png_path(png), what="--png", overwrite=None)
    stores: list[Any] = list(collect_stores([directory]))
    augment = None if plain else Augmentation(**TRAINING_DEFAULT)
    dataset = SampleDataset(stores, augment=augment, seed=seed)
    if len(dataset) == 0:
        raise Mech2epError(f"{directory}: no store has 6 frames (the window of a sample)")
    written = render_samples(dataset, check_png_path(png), n=min(n, len(dataset)), seed=seed)
    typer.echo(f"wrote {written}: {min(n, len(dataset))} of {len(dataset)} samples")


@dataset_app.command("verify")
def verify_command(
    target: str = typer.Argument(
        ...,
        help="A store (*.zarr), a dataset directory (its sims/), any folder of stores, or a URL.",
    ),
) -> None:
    """Check every store fully: each file's size and CRC-32 against the store's integrity
    record, its metadata, no stray chunks; exit 1 if any store is damaged."""
    from mech2ep.data.integrity import stores_under, verify_store
    from mech2ep.errors import Mech2epError

    stores = stores_under(target)
    verdicts = [verify_store(store) for store in stores]
    for verdict in verdicts:
        typer.echo(f"{verdict.state:<10}  {_shown(verdict.where, target)}  {verdict.line}")
    counts = {s: sum(v.state == s for v in verdicts) for s in ("ok", "unverified", "damaged")}
    noun = "store" if len(verdicts) == 1 else "stores"
    typer.echo(f"{len(verdicts)} {noun}: " + ", ".join(f"{n} {s}" for s, n in counts.items()))
    if counts["damaged"]:
        which = (
            f"{target}: the store is damaged"
            if len(verdicts) == 1
            else f"{counts['damaged']} of {len(verdicts)} stores under {target} are damaged"
        )
        raise Mech2epError(
            f"{which}; write them again or remove them (`mech2ep dataset build` resumed on "
            "their dataset simulates them again)"
        )


def _shown(store: str, target: str) -> str:
    """A store's name relative to the verified folder (the store itself when it was named)."""
    prefix = target.rstrip("/") + "/"
    return store[len(prefix) :] if store.startswith(prefix) else store

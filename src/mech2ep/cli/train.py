"""``mech2ep train``: train the ResUNet on simulation stores (the paper's defaults)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from mech2ep.config import validate
from mech2ep.registry import DEFAULT_SIZE, NETWORK_SIZES


def train(
    data: list[str] | None = typer.Option(
        None,
        "--data",
        help="Dataset directory (its sims/*.zarr), store directory or store; repeat (required "
        "unless --config names them).",
    ),
    out: str | None = typer.Option(
        None, "--out", "-o", help="Run directory (checkpoints, metrics; required unless --config)."
    ),
    val: list[str] | None = typer.Option(
        None, "--val", help="Validation data (default: --val-fraction of the simulations)."
    ),
    config: Path | None = typer.Option(
        None, "--config", help="YAML with any TrainConfig keys; flags override it."
    ),
    size: str | None = typer.Option(
        None, "--size", help=f"{' | '.join(NETWORK_SIZES)} \\[{DEFAULT_SIZE}]."
    ),
    epochs: int | None = typer.Option(None, "--epochs", help="Epochs [64]."),
    batch_size: int | None = typer.Option(None, "--batch-size", help="Samples per step [32]."),
    lr: float | None = typer.Option(None, "--lr", help="AdamW learning rate [0.001]."),
    weight_decay: float | None = typer.Option(None, "--weight-decay", help="AdamW decay [0.01]."),
    samples_per_epoch: int | None = typer.Option(
        None, "--samples-per-epoch", help="Random subset of the samples each epoch \\[all]."
    ),
    voxel_size: float | None = typer.Option(
        None, "--voxel-size", help="Voxel edge, mm \\[the stores' particle spacing]."
    ),
    stride: int | None = typer.Option(None, "--stride", help="Frames between windows [1]."),
    val_fraction: float | None = typer.Option(
        None, "--val-fraction", help="Held-out simulations when no --val [0.1]."
    ),
    no_augment: bool = typer.Option(False, "--no-augment", help="Train without augmentation."),
    seed: int | None = typer.Option(None, "--seed", "-s", help="Seed of weights, order, augment."),
    device: str | None = typer.Option(None, "--device", help="auto | cpu | cuda\\[:K] \\[auto]."),
    workers: int | None = typer.Option(None, "--workers", help="Data-loader processes [0]."),
    amp: bool | None = typer.Option(
        None,
        "--amp/--no-amp",
        help="bfloat16 autocast where the device has it natively (CUDA, AVX512-BF16/AMX "
        "CPUs) [on].",
    ),
    backend: str | None = typer.Option(
        None,
        "--backend",
        help="sparse (ocnn, the default) | dense (conv3d grids: same function and checkpoints).",
    ),
    resume: bool = typer.Option(False, "--resume", help="Continue --out from its last.pt."),
    init: str | None = typer.Option(
        None, "--init", help="Start from this checkpoint's weights (fine-tuning; fresh optimiser)."
    ),
) -> None:
    """Train the sparse ResUNet: MSE, AdamW; checkpoints every epoch, best by validation MAE.

    Multi-GPU: torchrun --nproc-per-node G -m mech2ep train ... (batch size per GPU).
    """
    from mech2ep.cli.checks import refuse_empty_config
    from mech2ep.cli.progress import TrainingDisplay
    from mech2ep.nn.training import TrainConfig, load_config
    from mech2ep.nn.training import train as run_training

    flags: dict[str, Any] = {
        "data": data or None,  # the config's stores unless given here
        "out": out,
        "val": val or None,
        "size": size,
        "epochs": epochs,
        "batch_size": batch_size,
        "lr": lr,
        "weight_decay": weight_decay,
        "samples_per_epoch": samples_per_epoch,
        "voxel_size": voxel_size,
        "stride": stride,
        "val_fraction": val_fraction,
        "seed": seed,
        "device": device,
        "workers": workers,
        "amp": amp,
        "backend": backend,
        "augment": False if no_augment else None,
        "init": init,
    }
    refuse_empty_config(config)
    if config is not None:
        settings = load_config(config, **flags)
    else:
        given = {k: v for k, v in flags.items() if v is not None}
        names = {key: "--" + key.replace("_", "-") for key in flags}
        names["augment"] = "--no-augment"
        names["amp"] = "--amp/--no-amp"
        settings = validate(TrainConfig, given, flags=names)
    _check_run_folder(Path(settings.out), resume)
    display = TrainingDisplay(settings.epochs)
    try:
        history = run_training(
            settings, resume=resume, progress=display.progress, on_epoch=display.on_epoch
        )
    finally:
        display.close()
    if not history:
        typer.echo(f"{settings.out}: all {settings.epochs} epochs were already done")
        return
    last = history[-1]
    tail = f", validation MAE {last['val_mae']:.4f}" if "val_mae" in last else ""
    typer.echo(
        f"trained {settings.out}: epoch {last['epoch']}/{settings.epochs}, "
        f"train loss {last['train_loss']:.4g}{tail}, {last['samples_per_s']:.1f} samples/s"
    )


def _check_run_folder(run: Path, resume: bool) -> None:
    """The run folder's place, before the data are read: a writable folder, and one holding
    a run only with --resume (the run itself has no --overwrite: resume or choose another)."""
    from mech2ep.cli.checks import check_output
    from mech2ep.errors import Mech2epError

    check_output(run, what="--out", overwrite=None, folder=True)
    if not resume and (run / "last.pt").exists():
        raise Mech2epError(f"{run} already holds a run; pass --resume or choose another --out")

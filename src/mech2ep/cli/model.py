"""``mech2ep model summary|init|ship|calibrate``: the layer table, an untrained checkpoint, a
checkpoint for users (weights without the optimizer state), an uncertainty calibrated on
held-out stores."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer

from mech2ep.cli.checks import check_output
from mech2ep.errors import Mech2epError

if TYPE_CHECKING:
    from mech2ep.nn.model import ModelConfig

model_app = typer.Typer(
    help="Inspect or create ResUNet models.", no_args_is_help=True, add_completion=False
)

_SIZE_HELP = "Network size: tiny (CPUs, tests), small, or paper (27 M parameters)."


def _config(size: str, voxel_size: float) -> ModelConfig:
    from mech2ep.nn.model import ModelConfig
    from mech2ep.nn.network import network_config

    try:
        network = network_config(size)
    except ValueError as exc:
        raise Mech2epError(f"--size: {exc}") from None
    if not voxel_size > 0:
        raise Mech2epError(f"--voxel-size {voxel_size}: must be a positive length in mm")
    return ModelConfig(network=network, voxel_size=voxel_size)


@model_app.command()
def summary(size: str = typer.Option("paper", "--size", help=_SIZE_HELP)) -> None:
    """Print every layer with its parameter count; the total is on the last line."""
    from mech2ep.nn.model import Mech2epModel
    from mech2ep.nn.network import parameter_table

    model = Mech2epModel(_config(size, 1.0))
    rows = parameter_table(model.network)
    width = max(len(name) for name, _, _ in rows)
    desc = max(len(d) for _, d, _ in rows)
    typer.echo(f"{'layer':<{width}}  {'kind':<{desc}}  {'parameters':>12}")
    for name, kind, count in rows:
        typer.echo(f"{name:<{width}}  {kind:<{desc}}  {count:>12,}")
    total = sum(count for _, _, count in rows)
    typer.echo(f"total trainable parameters ({size}): {total:,}")


@model_app.command()
def init(
    size: str = typer.Option("tiny", "--size", help=_SIZE_HELP),
    out: Path = typer.Option(..., "--out", "-o", help="Checkpoint file to write (model.pt)."),
    voxel_size: float = typer.Option(1.0, "--voxel-size", help="Voxel edge, mm."),
    seed: int = typer.Option(0, "--seed", "-s", help="Seed of the initial weights."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --out."),
) -> None:
    """Write an untrained checkpoint (the format training writes), e.g. for fine-tuning."""
    import torch

    from mech2ep.nn.checkpoint import save_checkpoint
    from mech2ep.nn.model import Mech2epModel

    check_output(out, what="--out", overwrite=overwrite)
    config = _config(size, voxel_size)
    torch.manual_seed(seed)
    model = Mech2epModel(config)
    save_checkpoint(out, model)
    count = sum(p.numel() for p in model.parameters() if p.requires_grad)
    typer.echo(f"wrote {out}: untrained {size} ResUNet, {count:,} parameters")


@model_app.command()
def ship(
    checkpoint: Path = typer.Argument(..., help="A training checkpoint, e.g. RUN/best.pt."),
    out: Path = typer.Option(..., "--out", "-o", help="The file to write (weights only)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --out."),
) -> None:
    """A checkpoint for users: the weights, configuration, history and the training split and
    mean, without the optimizer's state (a third of the size)."""
    from mech2ep.nn.checkpoint import model_from_checkpoint, read_checkpoint, save_checkpoint

    check_output(out, what="--out", overwrite=overwrite)
    payload = read_checkpoint(checkpoint)
    keep = ("epoch", "train_config", "history", "best", "data")
    save_checkpoint(out, model_from_checkpoint(payload), **{k: payload[k] for k in keep})
    typer.echo(f"wrote {out}: {out.stat().st_size / 1e6:.1f} MB, epoch {payload['epoch']}")


@model_app.command()
def calibrate(
    checkpoint: Path = typer.Argument(..., help="A model trained with the gaussian_nll loss."),
    data: list[str] = typer.Option(
        ...,
        "--data",
        help="Held-out stores or dataset directories to calibrate on (validation data, never "
        "the data you will test on); repeat for more.",
    ),
    out: Path = typer.Option(..., "--out", "-o", help="The calibrated checkpoint to write."),
    level: float = typer.Option(0.9, "--level", help="Interval level to make exact [0.9]."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --out."),
) -> None:
    """Scale the model's uncertainty so that its --level interval covers --level of the points
    of held-out stores (their full motion); write the checkpoint with the scale."""
    from mech2ep.data.collect import collect_stores
    from mech2ep.nn.calibrate import calibrated_checkpoint

    check_output(out, what="--out", overwrite=overwrite)
    if not 0 < level < 1:
        raise Mech2epError(f"--level {level}: need 0 < level < 1")
    stores = collect_stores(data)
    fit = calibrated_checkpoint(checkpoint, stores, out, level=level)
    typer.echo(
        f"wrote {out}: σ × {fit['scale']:.3f} (std_scale {fit['std_scale']:.3f}); "
        f"{level:.0%} interval covered {fit['coverage_before']:.1%} of "
        f"{int(fit['points']):,} points of {len(stores)} stores, now {fit['coverage_after']:.1%}"
    )

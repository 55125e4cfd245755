"""Training of the ResUNet on simulation stores (paper: MSE, AdamW, lr 0.001, wd 0.01, batch 32,
64 epochs), with exact resume, atomic checkpoints, CSV and TensorBoard metrics, and DDP.

Every random choice is a function of (seed, epoch): the model's initial weights come from
``torch.manual_seed(seed)``, the order of epoch e's samples from
``numpy.random.default_rng([seed, e])``, and sample k's augmentation from
``default_rng([seed, e, k])`` (``SampleDataset``). An interrupted run resumed from its last
checkpoint therefore continues with the very batches, augmentations and optimiser state the
uninterrupted run would have had.

A run directory holds ``config.yaml`` (this configuration), ``last.pt`` (after every epoch),
``best.pt`` (the epoch of lowest validation MAE), ``metrics.csv`` and ``tensorboard/``.

Multi-GPU / multi-node: launch with ``torchrun`` (``WORLD_SIZE`` > 1 turns on
DistributedDataParallel); ``batch_size`` is per process, epoch e's batches are dealt round-robin
to the processes, and only rank 0 writes the run directory.
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Callable
from contextlib import nullcontext
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
import yaml
from pydantic import Field

from mech2ep._atomic import atomic_path
from mech2ep.config import Strict, read_yaml, validate
from mech2ep.data.augment import TRAINING_DEFAULT, Augmentation
from mech2ep.data.collect import collect_stores
from mech2ep.data.imaging_augment import ImagingAugmentation
from mech2ep.data.samples import Batch, SampleDataset, collate, split_by_simulation
from mech2ep.data.schema import read_attrs
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError
from mech2ep.nn.checkpoint import read_checkpoint, save_checkpoint
from mech2ep.nn.distributed import Distributed, bf16_native, device_from_name
from mech2ep.nn.heads import get_head
from mech2ep.nn.losses import LossName, ValidationSums, get_loss
from mech2ep.nn.model import Mech2epModel, ModelConfig
from mech2ep.nn.network import NetworkConfig, network_config
from mech2ep.nn.run_log import RunLog
from mech2ep.registry import DEFAULT_SIZE, WINDOW, NetworkSize

__all__ = ["EpochReport", "TrainConfig", "TrainProgress", "collect_stores", "load_config", "train"]

#: ``progress(epoch, done, total, samples)``: the training batches of epoch ``epoch`` (1-based,
#: of ``config.epochs``): ``done`` of this process's ``total`` batches are trained, holding
#: ``samples`` samples; called with ``done = 0`` before the first batch and after each one.
TrainProgress = Callable[[int, int, int, int], None]
#: ``on_epoch(row, improved)``: once an epoch's checkpoints and metrics are written: its row of
#: the history (``epoch``, ``train_loss``, ``val_mae``, ``samples_per_s``, ``wall_s``, ...) and
#: whether it is the best epoch so far (:func:`mech2ep.nn.run_log.epoch_line` formats it).
EpochReport = Callable[[dict[str, Any], bool], None]

_SCALE_SAMPLES = 64  # samples (evenly spaced) that set the displacement scale
_BASELINE_SAMPLES = 256  # samples (evenly spaced) that set the training-mean baseline


class TrainConfig(Strict):
    """Everything a training run depends on (saved as ``RUN/config.yaml``); unknown keys are
    refused, and a validated configuration is frozen (``model_copy(update=...)`` changes one)."""

    data: list[str] = Field(..., min_length=1, description="dataset dirs, store dirs or stores")
    val: list[str] | None = Field(
        default=None, description="validation data (default: split of data)"
    )
    val_fraction: float = Field(
        default=0.1, ge=0, lt=1, description="held-out simulations if no val"
    )
    out: str = Field(..., description="run directory")
    size: NetworkSize = DEFAULT_SIZE
    network: NetworkConfig | None = Field(default=None, description="overrides size")
    voxel_size: float | None = Field(
        default=None, gt=0, description="mm; default the stores' dp_mm"
    )
    displacement: Literal["frame", "first"] = "frame"
    rate: bool = Field(
        default=False,
        description="displacements divided by each window's frame interval, × 20 ms",
    )
    window: int = Field(default=WINDOW, ge=2, description="frames per sample window")
    stride: int = Field(default=1, ge=1, description="frames between consecutive windows")
    epochs: int = Field(default=64, ge=1)
    batch_size: int = Field(
        default=32, ge=1, description="samples per step (per process under DDP)"
    )
    samples_per_epoch: int | None = Field(default=None, ge=1, description="random subset per epoch")
    lr: float = Field(default=1e-3, gt=0)
    weight_decay: float = Field(default=0.01, ge=0)
    scheduler: Literal["constant", "cosine"] = "constant"
    loss: LossName = Field(
        default="mse",
        description="training loss (mech2ep.nn.losses): mse, or gaussian_nll (the network's "
        "head becomes gaussian: voltage and log-variance)",
    )
    augment: bool = True
    augmentation: dict[str, Any] = Field(
        default_factory=lambda: dict(TRAINING_DEFAULT),
        description="Augmentation args (default: all but rotation; {} = every transform)",
    )
    seed: int = 0
    device: str = "auto"
    amp: bool = Field(
        default=True,
        description="bfloat16 autocast where the device computes it natively (CUDA; CPUs with "
        "AVX512-BF16 or AMX), float32 elsewhere; each epoch records its precision",
    )
    workers: int = Field(default=0, ge=0, description="DataLoader worker processes")
    backend: Literal["sparse", "dense"] = Field(
        default="sparse",
        description="run the convolutions on ocnn's octree (sparse) or on dense grids (dense, "
        "mech2ep.nn.dense): the same function and parameters, so checkpoints are the same",
    )
    imaging: dict[str, Any] | None = Field(
        default=None,
        description="ImagingAugmentation args (mech2ep.data.imaging_augment): see each window "
        "through a random observation model (grid, walls, slices, noise) and predict at every "
        "particle; the model gets a mask channel. {} = the defaults; null = full motion",
    )
    init: str | None = Field(
        default=None,
        description="start from this checkpoint's weights and input scale (a .pt or a shipped "
        "model's name), with a fresh optimiser: fine-tuning on other data",
    )

    def network_config(self) -> NetworkConfig:
        base = self.network or network_config(self.size)
        mask = int(self.imaging is not None)
        return base.model_copy(update={"in_channels": 3 * (self.window - 1) + mask})

    def augmentation_object(self) -> Augmentation | None:
        if not self.augment:
            return None
        try:
            return Augmentation(**self.augmentation)
        except TypeError as exc:
            raise Mech2epError(f"augmentation settings: {exc}") from None

    def imaging_object(self) -> ImagingAugmentation | None:
        if self.imaging is None:
            return None
        try:
            return ImagingAugmentation(**self.imaging)
        except TypeError as exc:
            raise Mech2epError(f"imaging settings: {exc}") from None


def _dp_of(store: str) -> float:
    dp = read_attrs(open_store(store).attrs, store).dp
    if dp is None:
        raise Mech2epError(f"{store}: the store does not record dp_mm; pass --voxel-size")
    return float(dp)


def _evenly(n: int, k: int) -> list[int]:
    return sorted({int(i) for i in np.linspace(0, n - 1, min(n, k))}) if n else []


def _feature_scale(dataset: SampleDataset) -> float:
    """RMS displacement component over evenly spaced training samples, mm."""
    total, count = 0.0, 0
    for k in _evenly(len(dataset), _SCALE_SAMPLES):
        _, d, _ = dataset.window_arrays(k)
        total += float(np.sum(d * d))
        count += d.size
    rms = math.sqrt(total / max(count, 1))
    if not rms > 0:
        raise Mech2epError("the training stores do not move (all displacements are zero)")
    return rms


def _target_mean(dataset: SampleDataset) -> float:
    picks = _evenly(len(dataset), _BASELINE_SAMPLES)
    values = [dataset.window_arrays(k)[2].astype(np.float64) for k in picks]
    return float(np.mean(np.concatenate(values)))


def _epoch_batches(n: int, config: TrainConfig, epoch: int, dist: Distributed) -> list[list[int]]:
    """This process's batches of sample indices for ``epoch`` (a function of seed and epoch)."""
    order = np.random.default_rng([config.seed, epoch]).permutation(n)
    if config.samples_per_epoch is not None:
        order = order[: config.samples_per_epoch]
    b = config.batch_size
    batches = [order[i : i + b].tolist() for i in range(0, len(order), b)]
    if dist.world > 1:
        usable = len(batches) - len(batches) % dist.world
        if usable == 0:
            raise Mech2epError(f"{len(batches)} batches cannot be shared by {dist.world} processes")
        batches = batches[dist.rank : usable : dist.world]
    return batches


def _loader(
    dataset: SampleDataset, batches: list[list[int]], workers: int
) -> torch.utils.data.DataLoader[Batch]:
    loader: torch.utils.data.DataLoader[Batch] = torch.utils.data.DataLoader(
        dataset,  # type: ignore[arg-type]  # yields Samples that collate batches
        batch_sampler=batches,
        collate_fn=collate,
        num_workers=workers,
        persistent_workers=False,
        worker_init_fn=_one_thread if workers > 0 else None,
    )
    return loader


def _one_thread(_: int) -> None:
    # Loader workers beside a training process: with several torch threads each, the CPU is
    # oversubscribed and OpenMP spin-waits (a 10× slower step was measured, docs/training.md).
    torch.set_num_threads(1)


def _rng_state() -> dict[str, Any]:
    return {
        "torch": torch.get_rng_state(),
        "python": repr(random.getstate()),
    }


def _check_resume(saved: dict[str, Any], config: TrainConfig, run: Path) -> None:
    old = TrainConfig.model_validate(saved).model_dump()
    new = config.model_dump()
    free = ("epochs", "device", "workers", "backend")  # backend: the same function
    differ = [k for k in new if k not in free and old[k] != new[k]]
    if differ:
        raise Mech2epError(
            f"{run}: --resume with a different configuration ({', '.join(differ)}); "
            "use the original settings or a new --out"
        )


def _check_init(payload: dict[str, Any], config: TrainConfig, stores: list[str]) -> None:
    """One line if the checkpoint of ``config.init`` is not the model this run would build."""
    saved = ModelConfig.model_validate(payload["model_config"])
    voxel = config.voxel_size if config.voxel_size is not None else _dp_of(stores[0])
    network = _network(config)
    # a model without a mask channel may start one (its input weights widened by zeros)
    widened = config.imaging is not None and not saved.mask_channel
    base = (
        network.model_copy(update={"in_channels": network.in_channels - 1}) if widened else network
    )
    pairs = [
        ("network", _widths(saved.network), _widths(base)),
        ("head", saved.network.head, network.head),
        ("voxel size", saved.voxel_size, voxel),
        ("window", saved.window, config.window),
        ("displacement", saved.displacement, config.displacement),
        ("displacement rates", saved.rate, config.rate),
        ("mask channel", saved.mask_channel, saved.mask_channel and config.imaging is not None),
    ]
    differ = [f"{name} {old} (this run: {new})" for name, old, new in pairs if old != new]
    if differ:
        raise Mech2epError(
            f"--init {config.init}: a different model ({'; '.join(differ)}); "
            "train with the checkpoint's settings or without --init"
        )


def _with_mask_channel(config: ModelConfig) -> ModelConfig:
    """``config`` with a mask channel (one more input channel), if it has none."""
    if config.mask_channel:
        return config
    network = config.network.model_copy(update={"in_channels": config.network.in_channels + 1})
    return config.model_copy(update={"network": network, "mask_channel": True})


def _widened(state: dict[str, torch.Tensor], model: Mech2epModel) -> dict[str, torch.Tensor]:
    """An ``--init`` state for ``model``: weights reading one input channel fewer (a model
    without the mask channel) padded with zeros for the mask, so the network starts as the
    same function of the displacements."""
    own = model.state_dict()
    out = dict(state)
    for name, value in state.items():
        target = own.get(name)
        if target is None or target.shape == value.shape:
            continue
        grown = [
            i for i, (a, b) in enumerate(zip(value.shape, target.shape, strict=True)) if a != b
        ]
        if len(grown) != 1 or target.shape[grown[0]] != value.shape[grown[0]] + 1:
            raise Mech2epError(f"--init: {name} of shape {tuple(value.shape)} does not fit "
                               f"{tuple(target.shape)}")  # fmt: skip
        pad = torch.zeros_like(target)
        pad.narrow(grown[0], 0, value.shape[grown[0]]).copy_(value)
        out[name] = pad
    return out


def _widths(network: NetworkConfig) -> str:
    """A network by its shape, e.g. "8-16-32/64 x1 (15 in)"."""
    widths = "-".join(map(str, network.encoder))
    return f"{widths}/{network.latent} x{network.blocks} ({network.in_channels} in)"


def _network(config: TrainConfig) -> NetworkConfig:
    """The run's network with the head its loss scores (:attr:`~mech2ep.nn.losses.Loss.head`);
    a network given with a head other than the default (``sigmoid``) and the loss's is
    refused."""
    network = config.network_config()
    head = get_loss(config.loss).head
    if network.head not in (head, NetworkConfig().head):
        raise Mech2epError(
            f"network head {network.head}: the {config.loss} loss scores the {head} head; "
            "leave the head out or choose another loss"
        )
    return network.model_copy(update={"head": head})


def _model_and_data(
    config: TrainConfig,
    stores: list[str],
    val_stores: list[str],
    saved: dict[str, Any] | None,
) -> tuple[ModelConfig, SampleDataset, SampleDataset | None]:
    """The model configuration (a resumed run's own, else a new one whose input scale is read
    from the training data) and the training and validation samples."""
    common: dict[str, Any] = {
        "window": config.window,
        "stride": config.stride,
        "displacement": config.displacement,
        "rate": config.rate,
    }
    imaging = config.imaging_object()
    train_set = SampleDataset(
        stores, augment=config.augmentation_object(), imaging=imaging, seed=config.seed, **common
    )
    if len(train_set) == 0:
        raise Mech2epError(f"the training stores give no windows of {config.window} frames")
    # validation: the full motion (a model with a mask channel sees every particle observed)
    mask = imaging is not None
    val_set = SampleDataset(val_stores, mask_channel=mask, **common) if val_stores else None
    if saved is not None:
        return ModelConfig.model_validate(saved), train_set, val_set
    voxel = config.voxel_size if config.voxel_size is not None else _dp_of(stores[0])
    model_config = ModelConfig(
        network=_network(config),
        voxel_size=voxel,
        window=config.window,
        displacement=config.displacement,
        rate=config.rate,
        feature_scale=_feature_scale(train_set),
        mask_channel=imaging is not None,
    )
    return model_config, train_set, val_set


def _forward(model: torch.nn.Module, batch: Batch) -> torch.Tensor:
    """The head's prediction per point of ``batch`` (:meth:`Mech2epModel.forward`)."""
    out: torch.Tensor = model(batch.points, batch.features, batch.batch, len(batch))
    return out


def _scored(prediction: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The prediction and target at the points with a target (a finite one: imaging samples'
    grid nodes have none, ``SampleDataset``)."""
    has = torch.isfinite(target)
    if bool(has.all()):
        return prediction, target
    return prediction[has], target[has]


def _validation_batches(n: int, batch_size: int, dist: Distributed) -> list[list[int]]:
    """This process's share of ``n`` validation samples (every ``world``-th), in batches."""
    ks = list(range(n))[dist.rank :: dist.world]
    return [ks[i : i + batch_size] for i in range(0, len(ks), batch_size)]


@torch.no_grad()
def _validate(
    model: Mech2epModel,
    dataset: SampleDataset,
    config: TrainConfig,
    dist: Distributed,
    autocast: Callable[[], Any],
    target_mean: float,
) -> dict[str, float]:
    """``model``'s validation metrics on ``dataset`` over every process
    (:meth:`~mech2ep.nn.losses.ValidationSums.metrics`: ``val_loss``, ``val_mae``,
    ``val_mae_mean``)."""
    loss = get_loss(config.loss)
    head = get_head(model.config.network.head)
    model.eval()
    sums = ValidationSums()
    batches = _validation_batches(len(dataset), config.batch_size, dist)
    for batch in _loader(dataset, batches, config.workers):
        batch = batch.to(dist.device)
        with autocast():
            prediction = _forward(model, batch).float()
        sums.add(*_scored(prediction, batch.target), loss, head, target_mean)
    model.train()
    return ValidationSums(*dist.sum(sums.totals())).metrics()


def train(
    config: TrainConfig,
    *,
    resume: bool = False,
    progress: TrainProgress | None = None,
    on_epoch: EpochReport | None = None,
    stop_after: int | None = None,
) -> list[dict[str, Any]]:
    """Train (or resume) a run; return its history, one dict of metrics per epoch.

    Parameters
    ----------
    config : the run's configuration
    resume : continue ``config.out`` from its ``last.pt`` (same settings; ``epochs`` may grow)
    progress : ``progress(epoch, done, total, samples)`` as batches are trained
        (:data:`TrainProgress`); None: quiet
    on_epoch : ``on_epoch(row, improved)`` after each epoch (:data:`EpochReport`); None: quiet
    stop_after : stop after this many epochs of this call (an interruption, for tests)

    Under DDP only rank 0 calls ``progress`` and ``on_epoch``.
    """
    run = Path(config.out)
    dist = Distributed(device_from_name(config.device))
    saved = _previous(run, config, resume)
    stores, val_stores = _split_stores(config)
    initial = None
    if saved is None and config.init is not None:
        initial = read_checkpoint(config.init)
        _check_init(initial, config, stores)
    torch.manual_seed(config.seed)  # the initial weights
    source = saved if saved is not None else initial  # the model configuration's source
    model_config, train_set, val_set = _model_and_data(
        config, stores, val_stores, None if source is None else source["model_config"]
    )
    if initial is not None and saved is None and config.imaging is not None:
        model_config = _with_mask_channel(model_config)
    model = Mech2epModel(model_config).to(dist.device)
    if initial is not None:
        model.load_state_dict(_widened(initial["model"], model))
    steps = len(_epoch_batches(len(train_set), config, 0, dist))
    optimizer, scheduler = _optimiser(model, config, steps)
    history: list[dict[str, Any]] = []
    best: dict[str, Any] | None = None
    start = 0
    if saved is not None:
        model.load_state_dict(saved["model"])
        optimizer.load_state_dict(saved["optimizer"])
        scheduler.load_state_dict(saved["scheduler"])
        history, best, start = list(saved["history"]), saved["best"], int(saved["epoch"])
    # bf16 with config.amp where the device computes it natively, float32 elsewhere
    bf16 = config.amp and bf16_native(dist.device)
    autocast = _autocast(bf16, dist.device)
    model.backend = config.backend  # how batches run; the checkpoint is the same either way
    net = _parallel(model, dist)
    target_mean = _target_mean(train_set)
    split = {
        "train_stores": list(stores),
        "val_stores": list(val_stores),
        "target_mean": target_mean,
    }
    metrics = _open_run(run, config, start) if dist.main else None
    end = config.epochs if stop_after is None else min(config.epochs, start + stop_after)
    try:
        for epoch in range(start, end):
            shown = progress if dist.main else None
            row = _train_epoch(
                net, optimizer, scheduler, train_set, config, epoch, dist, autocast, shown
            )
            if val_set is not None and len(val_set) > 0:
                # the bare model: ranks may hold different numbers of validation batches, and a
                # DDP forward can hold collectives
                row.update(_validate(model, val_set, config, dist, autocast, target_mean))
            row["lr"] = float(optimizer.param_groups[0]["lr"])
            row["precision"] = "bfloat16" if bf16 else "float32"
            history.append(row)
            best, improved = _best(best, row, epoch)
            if metrics is not None:
                for name in ["last.pt", "best.pt"] if improved else ["last.pt"]:
                    state = (optimizer, scheduler, config, history, best, epoch, name)
                    _save_epoch(run, model, *state, data=split)
                metrics.write(history)
                if on_epoch:
                    on_epoch(row, improved)
            dist.barrier()
    finally:
        if metrics is not None:
            metrics.close()
    return history


def _previous(run: Path, config: TrainConfig, resume: bool) -> dict[str, Any] | None:
    """With ``resume``, the checkpoint ``run/last.pt``, checked to be ``config``'s run; else
    None, once ``run`` is seen to hold no run."""
    last = run / "last.pt"
    if not resume:
        if last.exists():
            raise Mech2epError(f"{run} already holds a run; pass --resume or choose another --out")
        return None
    if not last.is_file():
        raise Mech2epError(f"{run}: nothing to resume (no last.pt)")
    saved = read_checkpoint(last)
    _check_resume(saved["train_config"], config, run)
    return saved


def _split_stores(config: TrainConfig) -> tuple[list[str], list[str]]:
    """The training and validation stores: ``config.val``'s, else a seeded split of
    ``config.data`` by simulation (``val_fraction``; at least one store when there are two)."""
    stores = collect_stores(config.data)
    if config.val is not None:
        val_stores = collect_stores(config.val)
        overlap = set(stores) & set(val_stores)
        if overlap:
            raise Mech2epError(f"{sorted(overlap)[0]}: in both the training and validation data")
        return stores, val_stores
    if config.val_fraction > 0 and len(stores) > 1:
        f = config.val_fraction
        stores, val_stores = split_by_simulation(stores, (1 - f, f), seed=config.seed)
        if not val_stores:
            stores, val_stores = stores[:-1], stores[-1:]
        return stores, val_stores
    return stores, []


def _optimiser(
    model: torch.nn.Module, config: TrainConfig, steps_per_epoch: int
) -> tuple[torch.optim.Optimizer, torch.optim.lr_scheduler.LRScheduler]:
    """AdamW (``lr``, ``weight_decay``) and its learning-rate schedule over every step of
    ``config.epochs`` epochs (``constant`` or ``cosine``)."""
    optimizer = torch.optim.AdamW(
        model.parameters(), lr=config.lr, weight_decay=config.weight_decay
    )
    total_steps = config.epochs * steps_per_epoch
    if config.scheduler == "cosine":
        scheduler: torch.optim.lr_scheduler.LRScheduler = (
            torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=max(total_steps, 1))
        )
    else:
        scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda _: 1.0)
    return optimizer, scheduler


def _autocast(bf16: bool, device: torch.device) -> Callable[[], Any]:
    """A context factory: bfloat16 autocast on ``device`` with ``bf16``, else nothing."""

    def autocast() -> Any:
        return torch.autocast(device.type, dtype=torch.bfloat16) if bf16 else nullcontext()

    return autocast


def _parallel(model: Mech2epModel, dist: Distributed) -> torch.nn.Module:
    """``model`` under DistributedDataParallel with more than one process, else itself."""
    if dist.world == 1:
        return model
    device = dist.device
    return torch.nn.parallel.DistributedDataParallel(
        model, device_ids=[device.index] if device.type == "cuda" else None
    )


def _open_run(run: Path, config: TrainConfig, start: int) -> RunLog:
    """The run directory with its ``config.yaml`` written, and its metrics from epoch
    ``start`` on."""
    run.mkdir(parents=True, exist_ok=True)
    with atomic_path(run / "config.yaml") as temp:
        temp.write_text(yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False))
    return RunLog(run, start)


def _best(
    best: dict[str, Any] | None, row: dict[str, Any], epoch: int
) -> tuple[dict[str, Any] | None, bool]:
    """The best epoch so far after ``row`` of ``epoch`` (0-based; by ``val_mae``, else by
    ``train_loss``), and whether ``row`` is it."""
    key = "val_mae" if "val_mae" in row else "train_loss"
    improved = best is None or row[key] < best["value"]
    if improved:
        best = {"epoch": epoch + 1, "by": key, "value": row[key]}
    return best, improved


def _save_epoch(
    run: Path,
    model: Mech2epModel,
    optimizer: torch.optim.Optimizer,
    scheduler: torch.optim.lr_scheduler.LRScheduler,
    config: TrainConfig,
    history: list[dict[str, Any]],
    best: dict[str, Any] | None,
    epoch: int,
    name: str = "last.pt",
    data: dict[str, Any] | None = None,
) -> None:
    """The checkpoint ``run/name`` after ``epoch`` (0-based): weights, optimiser, schedule,
    random state, configuration, history, the best epoch and the data split."""
    save_checkpoint(
        run / name,
        model,
        epoch=epoch + 1,
        optimizer=optimizer.state_dict(),
        scheduler=scheduler.state_dict(),
        rng=_rng_state(),
        train_config=config.model_dump(mode="json"),
        history=history,
        best=best,
        data=data,
    )


def _train_epoch(
    net: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    scheduler: torch.optim.lr_scheduler.LRScheduler,
    dataset: SampleDataset,
    config: TrainConfig,
    epoch: int,
    dist: Distributed,
    autocast: Callable[[], Any],
    progress: TrainProgress | None,
) -> dict[str, Any]:
    """One epoch of this process's batches (:func:`_epoch_batches`), minimising
    ``config.loss``; its row of the history (``train_loss`` per point over every process,
    ``samples``, ``samples_per_s``, ``wall_s``)."""
    loss_of = get_loss(config.loss).mean
    dataset.set_epoch(epoch)
    batches = _epoch_batches(len(dataset), config, epoch, dist)
    net.train()
    loss_sum = points = samples = 0.0
    started = time.perf_counter()
    loader = _loader(dataset, batches, config.workers)
    if progress:
        progress(epoch + 1, 0, len(batches), 0)
    for done, batch in enumerate(loader, 1):
        batch = batch.to(dist.device)
        with autocast():
            pred, target = _scored(_forward(net, batch).float(), batch.target)
        loss = loss_of(pred, target)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        scheduler.step()
        loss_sum += float(loss.detach()) * len(pred)
        points += len(pred)
        samples += len(batch)
        if progress:
            progress(epoch + 1, done, len(batches), int(samples))
    wall = time.perf_counter() - started
    loss_sum, points, samples = dist.sum([loss_sum, points, samples])
    return {
        "epoch": epoch + 1,
        "train_loss": loss_sum / points,
        "samples": int(samples),
        "samples_per_s": samples / wall if wall > 0 else float("nan"),
        "wall_s": wall,
    }


def load_config(path: str | Path, **overrides: Any) -> TrainConfig:
    """A ``TrainConfig`` from a YAML file, with keyword overrides (``None`` values ignored).

    A file that is not a YAML mapping, or a bad key, is a one-line :class:`Mech2epError`
    naming the file and the key.
    """
    data = read_yaml(path)
    data.update({k: v for k, v in overrides.items() if v is not None})
    return validate(TrainConfig, data, str(path))

"""Losses and heads: the registries, MSE as before, the Gaussian NLL with a two-output head,
validation sums, and the head following the loss in training."""

from __future__ import annotations

from pathlib import Path
from typing import get_args

import numpy as np
import pytest
import torch

from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError
from mech2ep.nn.checkpoint import load, read_checkpoint, save_checkpoint
from mech2ep.nn.heads import HEADS, HeadName, get_head
from mech2ep.nn.losses import LOSSES, LossName, ValidationSums, get_loss
from mech2ep.nn.model import Mech2epModel, ModelConfig
from mech2ep.nn.network import SIZES, NetworkConfig, ResUNet
from mech2ep.nn.training import TrainConfig, _network, train
from waves import write_wave_store


def test_registries_match_the_configuration_names() -> None:
    assert set(HEADS) == set(get_args(HeadName))
    assert set(LOSSES) == set(get_args(LossName))
    for loss in LOSSES.values():
        assert loss.head in HEADS
    assert NetworkConfig().head == "sigmoid"
    assert TrainConfig(data=["d"], out="o").loss == "mse"
    with pytest.raises(ValueError, match="gaussian"):
        get_head("softmax")
    with pytest.raises(ValueError, match="mse"):
        get_loss("l1")
    with pytest.raises((ValueError, Mech2epError), match="head"):
        NetworkConfig(head="softmax")


def test_the_sigmoid_head_and_mse_are_the_former_expressions() -> None:
    raw = torch.randn(50, 1)
    assert torch.equal(get_head("sigmoid").activate(raw), torch.sigmoid(raw).squeeze(1))
    prediction, target = torch.rand(50), torch.rand(50)
    mse = get_loss("mse")
    assert torch.equal(
        mse.mean(prediction, target), torch.nn.functional.mse_loss(prediction, target)
    )
    err = prediction - target
    assert torch.equal(mse.total(prediction, target), (err * err).sum())


def test_the_gaussian_head_gives_a_mean_and_a_log_variance() -> None:
    head = get_head("gaussian")
    raw = torch.randn(40, head.outputs)
    out = head.activate(raw)
    assert out.shape == (40, 2)
    assert torch.equal(head.voltage(out), torch.sigmoid(raw[:, 0]))
    assert torch.equal(out[:, 1], raw[:, 1])
    target = torch.rand(40)
    nll = get_loss("gaussian_nll")
    mean, log_var = out[:, 0], out[:, 1]
    expected = 0.5 * (log_var + (target - mean) ** 2 / log_var.exp())
    torch.testing.assert_close(nll.mean(out, target), expected.mean())
    torch.testing.assert_close(nll.total(out, target), expected.sum())


def test_validation_sums_give_the_metrics() -> None:
    sums = ValidationSums()
    loss, head = get_loss("mse"), get_head("sigmoid")
    for prediction, target in ((torch.tensor([0.2, 0.4]), torch.tensor([0.0, 1.0])),):
        sums.add(prediction, target, loss, head, target_mean=0.5)
    metrics = ValidationSums(*sums.totals()).metrics()
    assert metrics["val_loss"] == pytest.approx((0.04 + 0.36) / 2)
    assert metrics["val_mae"] == pytest.approx((0.2 + 0.6) / 2)
    assert metrics["val_mae_mean"] == pytest.approx(0.5)


def test_a_checkpoint_without_a_head_loads_as_the_sigmoid_head(tmp_path: Path) -> None:
    """Checkpoints written before the head was configurable hold no ``head``: they rebuild
    the one-output sigmoid network with the same weights."""
    model = Mech2epModel(ModelConfig(network=SIZES["tiny"], voxel_size=3.0))
    path = save_checkpoint(tmp_path / "m.pt", model)
    payload = read_checkpoint(path)
    payload["model_config"]["network"].pop("head")
    torch.save(payload, path)
    loaded = load(path)
    assert loaded.config.network.head == "sigmoid"
    assert loaded.network.head.out_features == 1
    for (name, p), q in zip(model.state_dict().items(), loaded.state_dict().values(), strict=True):
        assert torch.equal(p, q), name


def test_a_gaussian_network_has_two_outputs() -> None:
    net = ResUNet(SIZES["tiny"].model_copy(update={"head": "gaussian"}))
    assert net.head.out_features == 2
    x = torch.randn(7, net.head.in_features)
    out = net.finish(x)
    assert out.shape == (7, 2) and bool(((out[:, 0] > 0) & (out[:, 0] < 1)).all())


def test_gaussian_nll_trains_a_gaussian_head_and_predicts_its_mean(
    wave_data: Path, tmp_path: Path
) -> None:
    settings = {"data": [str(wave_data)], "out": str(tmp_path / "g"), "epochs": 1}
    config = TrainConfig.model_validate({**settings, "batch_size": 2, "loss": "gaussian_nll"})
    history = train(config)
    assert np.isfinite(history[0]["train_loss"]) and np.isfinite(history[0]["val_loss"])
    model = load(tmp_path / "g" / "last.pt")
    assert model.config.network.head == "gaussian"
    store = write_wave_store(tmp_path / "w.zarr", seed=9, side=6, frames=7)
    voltage = model.predict(open_store(store).positions())
    assert voltage.shape == (7, 216) and np.isfinite(voltage[5:]).all()
    assert ((voltage[5:] > 0) & (voltage[5:] < 1)).all()


def test_a_network_head_the_loss_does_not_score_is_refused(tmp_path: Path) -> None:
    network = {"encoder": [8, 16, 32], "latent": 64, "head": "gaussian"}
    config = TrainConfig.model_validate(
        {"data": [str(tmp_path)], "out": str(tmp_path / "r"), "network": network}
    )
    with pytest.raises(Mech2epError, match="mse loss scores the sigmoid head"):
        _network(config)
    gaussian = config.model_copy(update={"loss": "gaussian_nll"})
    assert _network(gaussian).head == "gaussian"
    assert _network(TrainConfig(data=["d"], out="o", loss="gaussian_nll")).head == "gaussian"

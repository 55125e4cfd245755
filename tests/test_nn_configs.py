"""The network, model and training configurations are Strict (mech2ep.config): an unknown key
is a one-line error naming it, from a user's YAML or keywords and from a checkpoint alike; the
shipped and earlier models' saved configurations are read by the same strict models."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from mech2ep import nn, pretrained
from mech2ep.config import Strict, validate
from mech2ep.errors import Mech2epError
from mech2ep.nn.checkpoint import read_checkpoint, save_checkpoint
from mech2ep.nn.model import Mech2epModel, ModelConfig
from mech2ep.nn.network import NetworkConfig, network_config
from mech2ep.nn.training import TrainConfig, load_config

#: Every model file of this checkout: the package's and the repository's earlier ones.
SHIPPED = sorted(Path(pretrained.__file__).parent.glob("*.pt")) + sorted(
    (Path(__file__).resolve().parents[1] / "models").glob("*.pt")
)


@pytest.mark.parametrize("cls", [TrainConfig, NetworkConfig, ModelConfig])
def test_the_configs_are_strict(cls: type[Strict]) -> None:
    assert issubclass(cls, Strict)
    required = {"data": ["d"], "out": "o"} if cls is TrainConfig else {}
    with pytest.raises(Mech2epError) as info:
        cls(**required, bogus=1)
    message = str(info.value)
    assert message == f"{cls.__name__}: bogus: Extra inputs are not permitted"
    with pytest.raises(Mech2epError, match=r"^run\.yaml: bogus: Extra inputs"):
        validate(cls, {**required, "bogus": 1}, "run.yaml")


def test_a_nested_unknown_key_is_named_by_its_path(tmp_path: Path) -> None:
    with pytest.raises(Mech2epError) as info:
        ModelConfig(network={"encoder": [8, 16, 32], "widths": 3})  # type: ignore[arg-type]
    assert str(info.value) == "ModelConfig: network.widths: Extra inputs are not permitted"
    path = tmp_path / "train.yaml"
    path.write_text("data: [d]\nout: o\nnetwork: {encoder: [8, 16, 32], latent: 64, depth: 2}\n")
    with pytest.raises(Mech2epError) as info:
        load_config(path)
    assert "network.depth" in str(info.value) and "\n" not in str(info.value)


def test_a_checkpoint_with_an_unknown_model_key_is_refused_naming_file_and_key(
    tmp_path: Path,
) -> None:
    path = save_checkpoint(
        tmp_path / "m.pt", Mech2epModel(ModelConfig(network=network_config("tiny")))
    )
    payload = read_checkpoint(path)
    payload["model_config"]["smoothing"] = 0.5
    torch.save(payload, path)
    with pytest.raises(Mech2epError) as info:
        nn.load(path)
    assert str(info.value) == f"{path}: model_config: smoothing: Extra inputs are not permitted"


def test_validated_configs_are_frozen() -> None:
    config = TrainConfig(data=["d"], out="o")
    with pytest.raises(Exception, match="frozen"):
        config.epochs = 3
    assert config.model_copy(update={"epochs": 3}).epochs == 3


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_model_loads_and_its_saved_configs_are_strictly_valid(path: Path) -> None:
    """No key of a saved configuration has been renamed or dropped, so no migration is needed
    (mech2ep.nn.checkpoint): every model loads, and its training configuration validates."""
    model = nn.load(path)
    assert isinstance(model, Mech2epModel) and model.config.window == 6
    payload = read_checkpoint(path)
    assert model.config == validate(ModelConfig, payload["model_config"])
    assert validate(TrainConfig, payload["train_config"]).window == model.config.window


def test_the_shipped_models_are_found() -> None:
    assert len(SHIPPED) >= 1

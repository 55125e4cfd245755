"""Inputs cannot run code: checkpoints load with ``weights_only``, YAML with the safe loader."""

from __future__ import annotations

import pickle
from pathlib import Path

import pytest
import torch

from mech2ep.errors import Mech2epError
from mech2ep.nn.checkpoint import read_checkpoint
from mech2ep.sim.config import SimulationConfig


class _Payload:
    """Unpickling this object would create the file ``target`` (the code that must not run)."""

    def __init__(self, target: Path) -> None:
        self.target = target

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (Path.touch, (str(self.target),))  # type: ignore[return-value]


def test_a_checkpoint_holding_code_is_refused_and_the_code_does_not_run(tmp_path: Path) -> None:
    target = tmp_path / "ran"
    path = tmp_path / "evil.pt"
    torch.save({"format": "mech2ep-checkpoint", "model": _Payload(target)}, path)
    with pytest.raises(Mech2epError, match="not a readable checkpoint"):
        read_checkpoint(path)
    assert not target.exists()
    # the same object through plain pickle does run: the test's payload is live
    pickle.loads(pickle.dumps(_Payload(target)))
    assert target.exists()


def test_yaml_tags_that_build_objects_are_refused(tmp_path: Path) -> None:
    target = tmp_path / "ran"
    path = tmp_path / "sim.yaml"
    path.write_text(f"seed: !!python/object/apply:pathlib.Path.touch [{str(target)!r}]\n")
    with pytest.raises(Mech2epError, match="not valid YAML"):
        SimulationConfig.from_sources(path)
    assert not target.exists()

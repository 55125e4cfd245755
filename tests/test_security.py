"""Inputs cannot run code or reach outside their place: checkpoints load with ``weights_only``,
YAML with the safe loader, stores hold numbers only, listed names stay inside a dataset."""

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


def test_a_store_with_a_string_array_is_refused(tmp_path: Path) -> None:
    import numpy as np
    import zarr

    from mech2ep.data.store import open_store
    from waves import write_wave_store

    path = tmp_path / "s.zarr"
    write_wave_store(path, seed=0, side=4, frames=7)
    open_store(path)
    names = zarr.open_group(path, mode="a").create_array("frames/label", shape=(2,), dtype=str)
    names[:] = np.array(["a", "b"])
    with pytest.raises(Mech2epError, match="frames/label has dtype"):
        open_store(path)


def test_a_url_listing_of_dot_dot_removes_nothing_outside(tmp_path: Path, monkeypatch) -> None:
    """A backend that lists ``..`` (an object key like ``sims/..``) under a dataset's folder:
    the start-up clean-up of dot-named leftovers must not remove the dataset's parent."""
    from mech2ep.data.location import dataset_dir

    root = tmp_path / "ds"
    (root / "sims").mkdir(parents=True)
    (root / "sims" / ".00001.zarr.tmp").mkdir()
    target = dataset_dir(f"file://{root}")
    listing = target.fs.ls

    def ls_with_dots(path: str, detail: bool = False) -> list[str]:
        return [*listing(path, detail=detail), f"{path}/..", f"{path}/."]

    monkeypatch.setattr(target.fs, "ls", ls_with_dots)
    target.remove_leftovers()
    assert root.is_dir() and (root / "sims").is_dir()
    assert not (root / "sims" / ".00001.zarr.tmp").exists()  # the real leftover went

"""Simulation stores, datasets and samples: the format between a simulator and nn.

A store (:mod:`~mech2ep.data.store`) holds one simulation's reference arrays and frames;
:mod:`~mech2ep.data.simulation` runs one simulation into a store, :mod:`~mech2ep.data.export`
writes ParaView files, :mod:`~mech2ep.data.spec` and :mod:`~mech2ep.data.build` draw and build
datasets (Dask) in a directory or at an fsspec URL (:mod:`~mech2ep.data.location`), and
:mod:`~mech2ep.data.samples` and :mod:`~mech2ep.data.augment` cut training samples from them.
The store format is in docs/architecture.md.

The torch-based sample classes (``SampleDataset``, ``collate``, ``split_by_simulation``,
``Augmentation``) are imported on first use, so that reading a store does not import torch.
"""

import importlib
from typing import Any

from mech2ep.data.export import export_vtu
from mech2ep.data.store import SimulationStore, StoreWriter, open_store

_LAZY = {
    "SampleDataset": "mech2ep.data.samples",
    "Sample": "mech2ep.data.samples",
    "Batch": "mech2ep.data.samples",
    "collate": "mech2ep.data.samples",
    "split_by_simulation": "mech2ep.data.samples",
    "Augmentation": "mech2ep.data.augment",
}

__all__ = ["SimulationStore", "StoreWriter", "export_vtu", "open_store", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'mech2ep.data' has no attribute {name!r}")

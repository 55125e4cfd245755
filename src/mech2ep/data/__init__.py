"""Simulation stores, datasets and samples (the format between sim/fem, data and nn).

The torch-based sample classes (``SampleDataset``, ``collate``, ``split_by_simulation``,
``Augmentation``) are imported on first use, so that reading a store does not import torch.
"""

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
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'mech2ep.data' has no attribute {name!r}")

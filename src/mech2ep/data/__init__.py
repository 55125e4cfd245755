"""Simulation stores, datasets and samples (the format between sim/fem, data and nn)."""

from mech2ep.data.export import export_vtu
from mech2ep.data.store import SimulationStore, StoreWriter, open_store

__all__ = ["SimulationStore", "StoreWriter", "export_vtu", "open_store"]

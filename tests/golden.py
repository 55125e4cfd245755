"""Fingerprints of a fixed simulation, training run and prediction (the refactoring guard).

``python tests/golden.py --write`` records them in ``tests/data/golden.json``;
``tests/test_golden.py`` recomputes them and compares. Each array is fingerprinted by its
SHA-256 (byte-for-byte equality, checked on the machine kind that recorded it) and by a
strided sample of its values (checked to a tolerance anywhere else, since compiled kernels
and BLAS may round differently on another CPU).
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np

GOLDEN = Path(__file__).parent / "data" / "golden.json"
SAMPLES = 64  # values kept per array for the tolerance check


def machine() -> str:
    """The CPU and platform the fingerprints were taken on."""
    name = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                name = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{platform.system()} {platform.machine()} {name}"


def fingerprint(values: Any) -> dict[str, Any]:
    """SHA-256 of the array's bytes, its shape and dtype, and a strided sample of values."""
    array = np.ascontiguousarray(np.asarray(values))
    flat = array.reshape(-1).astype(np.float64)
    step = max(len(flat) // SAMPLES, 1)
    return {
        "sha256": hashlib.sha256(array.tobytes()).hexdigest(),
        "shape": list(array.shape),
        "dtype": str(array.dtype),
        "sample": flat[::step][:SAMPLES].tolist(),
        "mean": float(flat.mean()),
        "mean_abs": float(np.abs(flat).mean()),
    }


def compute(workdir: Path) -> dict[str, Any]:
    """Run the fixed simulation, training and prediction in ``workdir``; their fingerprints."""
    import torch
    import zarr

    from mech2ep.data.simulation import build_heart, simulate_to_store
    from mech2ep.nn.predict import predict_to_store
    from mech2ep.nn.training import TrainConfig, train
    from mech2ep.sim.config import SimulationConfig

    torch.set_num_threads(1)
    result: dict[str, Any] = {"machine": machine(), "python": sys.version.split()[0]}
    stores = []
    for seed, folder in ((5, "train"), (6, "val")):
        config = SimulationConfig.model_validate(
            {
                "seed": seed,
                "duration": 120.0,
                "dt_save": 10.0,
                "geometry": {"template": 1, "dp": 3.0},
                "electrophysiology": {"model": "AP", "protocol": "S1", "p_scar": 0.1},
            }
        )
        stores.append(simulate_to_store(build_heart(config), config, workdir / folder / "s.zarr"))
    opened = zarr.open_group(str(stores[0]), mode="r")
    for name in ("frames/time", "frames/voltage", "frames/positions", "reference/scar"):
        result[name] = fingerprint(opened[name][...])
    store = stores[1]

    history = train(
        TrainConfig.model_validate(
            {
                "data": [str(stores[0])],
                "val": [str(store)],
                "out": str(workdir / "run"),
                "epochs": 2,
                "batch_size": 2,
                "samples_per_epoch": 4,
                "seed": 1,
                "augmentation": {},  # every transform, as when the fingerprints were recorded
            }
        )
    )
    result["train_loss"] = fingerprint([h["train_loss"] for h in history])
    result["val_mae"] = fingerprint([h["val_mae"] for h in history])
    predicted = predict_to_store(workdir / "run" / "last.pt", str(store), workdir / "pred.zarr")
    voltage = zarr.open_group(str(predicted), mode="r")["frames/voltage_pred"][...]
    result["prediction"] = fingerprint(np.nan_to_num(voltage, nan=-1.0))
    return result


def main() -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        result = compute(Path(tmp))
    if "--write" in sys.argv:
        GOLDEN.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {GOLDEN}")
    else:
        print(
            json.dumps(
                {k: v.get("sha256", v) if isinstance(v, dict) else v for k, v in result.items()},
                indent=1,
            )
        )


if __name__ == "__main__":
    main()

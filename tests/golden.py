"""Fingerprints of a fixed simulation, training run and prediction (the refactoring guard).

``python tests/golden.py --write [PATH]`` records them (default ``tests/data/golden.json``);
``tests/test_golden.py`` recomputes them and compares. Each array is fingerprinted by its
SHA-256, its shape and dtype, a strided sample of its values, and its mean and mean |value|.

Two comparisons (:func:`compare`):

- **tolerance** (the default, on any machine): the samples and means within :data:`TOLERANCES`.
  A CPU of another generation rounds differently (NumPy's and PyTorch's AVX-512 and AVX2
  kernels sum in another order), so the bytes are not portable; the tolerances are set from
  the spread measured between machines and instruction sets by
  ``benchmarks/golden_spread.py`` (docs/benchmarks.md, "Golden fingerprints across
  machines"), with a margin, and below what a 0.1 % change of a parameter does.
- **exact** (opt-in, ``MECH2EP_GOLDEN_EXACT=1``; ``make golden-record`` then
  ``make golden-exact``): byte-for-byte SHA-256 equality, for a refactoring that must not
  change one bit, against a record made *on this machine* by the code before the change.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np

GOLDEN = Path(__file__).parent / "data" / "golden.json"
SAMPLES = 64  # values kept per array for the tolerance check

#: Per array: (atol, rtol): a fresh value v passes against the recorded w when
#: |v - w| <= atol + rtol |w|, for each strided sample and for the mean and mean |value|.
#: The spread measured by benchmarks/golden_spread.py (the committed record against another
#: EPYC with AVX-512; on one machine, AVX-512 against AVX2 and scalar kernels of NumPy and
#: PyTorch) is at most 3.8e-6 mm in positions, 3.6e-4 relative in the training loss, 1.2e-3
#: relative in the validation MAE and 5.7e-3 in the predicted voltage (NumPy's kernels move
#: the augmented points across voxel borders, which training amplifies). The tolerances are
#: 5-10x that spread; what they still see is in docs/benchmarks.md (a 0.1 % change of the
#: active tension moves positions by 6x the tolerance; the training side sees changes of
#: the learning rate of about 10 %, not 0.1 %: use the exact comparison for refactoring).
TOLERANCES: dict[str, tuple[float, float]] = {
    "frames/time": (0.0, 0.0),  # exact: multiples of dt_save, nothing to round
    "frames/voltage": (1e-6, 1e-5),  # measured: bytes equal everywhere (explicit EP step)
    "frames/positions": (2e-5, 0.0),  # mm; spread 3.8e-6
    "reference/scar": (0.0, 0.0),  # exact: a boolean mask from a seeded draw
    "train_loss": (0.0, 3e-3),  # spread 3.6e-4 relative
    "val_mae": (0.0, 1e-2),  # spread 1.2e-3 relative
    "prediction": (5e-2, 0.0),  # normalised voltage in [0, 1]; spread 5.7e-3
}


def machine() -> str:
    """The CPU and platform the fingerprints were taken on (for the record only: a brand
    string does not identify the numerics, so no comparison depends on it)."""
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


def exact_requested() -> bool:
    """Whether ``MECH2EP_GOLDEN_EXACT`` asks for the byte-for-byte comparison."""
    return os.environ.get("MECH2EP_GOLDEN_EXACT", "").strip().lower() in {"1", "true", "yes"}


def golden_file() -> Path:
    """The record to compare with: ``MECH2EP_GOLDEN_FILE`` or the committed one."""
    return Path(os.environ.get("MECH2EP_GOLDEN_FILE") or GOLDEN)


def compare(name: str, want: dict[str, Any], got: dict[str, Any], exact: bool) -> list[str]:
    """What differs between a recorded and a fresh fingerprint of array ``name`` (empty if
    nothing does): bytes when ``exact``, else values beyond :data:`TOLERANCES`."""
    if (got["shape"], got["dtype"]) != (want["shape"], want["dtype"]):
        return [
            f"{name}: shape/dtype {got['shape']} {got['dtype']}, "
            f"recorded {want['shape']} {want['dtype']}"
        ]
    if exact:
        same = got["sha256"] == want["sha256"]
        return [] if same else [f"{name}: bytes differ from the record (exact comparison)"]
    atol, rtol = TOLERANCES[name]
    problems = []
    a, b = np.asarray(got["sample"], float), np.asarray(want["sample"], float)
    if a.shape != b.shape:
        return [f"{name}: {a.size} samples, recorded {b.size}"]
    excess = np.abs(a - b) - (atol + rtol * np.abs(b))
    if (excess > 0).any():
        worst = int(np.argmax(excess))
        problems.append(
            f"{name}: sample {worst} is {a[worst]!r}, recorded {b[worst]!r} "
            f"(atol {atol:g}, rtol {rtol:g})"
        )
    for key in ("mean", "mean_abs"):
        if abs(got[key] - want[key]) > atol + rtol * abs(want[key]):
            problems.append(
                f"{name}: {key} {got[key]!r}, recorded {want[key]!r} (atol {atol:g}, rtol {rtol:g})"
            )
    return problems


def compute(workdir: Path, k_t: float = 100.0, lr: float = 1e-3) -> dict[str, Any]:
    """Run the fixed simulation, training and prediction in ``workdir``; their fingerprints.

    ``k_t`` (active tension) and ``lr`` (learning rate) are the recorded run's values; the
    spread benchmark changes them by 0.1 % to show what a real change does.
    """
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
                "mechanics": {"k_t": k_t},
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
                "lr": lr,
                "augmentation": {},  # every transform, as when the fingerprints were recorded
                "amp": False,  # float32 on every CPU, as when they were recorded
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

    args = sys.argv[1:]
    with tempfile.TemporaryDirectory() as tmp:
        result = compute(Path(tmp))
    if args and args[0] == "--write":
        path = Path(args[1]) if len(args) > 1 else GOLDEN
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {path}")
    elif args and args[0] == "--full":
        print(json.dumps(result))
    else:
        print(
            json.dumps(
                {k: v.get("sha256", v) if isinstance(v, dict) else v for k, v in result.items()},
                indent=1,
            )
        )


if __name__ == "__main__":
    main()

"""GPU checks of the ResUNet path, for a session that is lent a CUDA device.

1. The same voxels and weights give the same output on the CPU and on the GPU (ocnn switches to
   its Triton kernel for 3×3×3 convolutions on CUDA): maximum difference of the sigmoid output.
2. A training step under bfloat16 autocast runs on the GPU with finite gradients (ocnn's
   transposed convolution is kept in float32, ``mech2ep.nn.network``).
3. ``mech2ep.nn.train`` runs two epochs on synthetic wave stores on the GPU (AMP on) and
   resumes exactly.

Prints one line per check and exits non-zero on a failure; writes ``--json``. Needs only torch,
ocnn, pydantic, yaml, zarr (and their wheels: see ``benchmarks/device_wheels.sh``).

    python benchmarks/device_nn_check.py [--device cuda] [--json device_nn.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from mech2ep.nn.model import Mech2epModel, ModelConfig
from mech2ep.nn.network import network_config
from mech2ep.nn.training import TrainConfig, train


def _cloud(n: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3))
    x = x / np.linalg.norm(x, axis=1, keepdims=True) * rng.uniform(35, 45, size=(n, 1))
    features = rng.normal(size=(n, 15)) * 0.1
    return (
        torch.tensor(x, dtype=torch.float32),
        torch.tensor(features, dtype=torch.float32),
        torch.zeros(n, dtype=torch.int64),
    )


def parity(device: torch.device, size: str) -> float:
    torch.manual_seed(0)
    model = Mech2epModel(ModelConfig(network=network_config(size), voxel_size=1.5)).eval()
    points, features, batch = _cloud(20_000)
    with torch.no_grad():
        cpu = model(points, features, batch, 1)
        gpu = model.to(device)(points.to(device), features.to(device), batch.to(device), 1)
    return float((cpu - gpu.cpu()).abs().max())


def amp_step(device: torch.device, size: str) -> float:
    torch.manual_seed(0)
    model = Mech2epModel(ModelConfig(network=network_config(size), voxel_size=1.5)).to(device)
    points, features, batch = (t.to(device) for t in _cloud(20_000, seed=1))
    target = torch.rand(len(points), device=device)
    with torch.autocast(device.type, dtype=torch.bfloat16):
        pred = model(points, features, batch, 1).float()
    loss = torch.nn.functional.mse_loss(pred, target)
    loss.backward()
    grads = [p.grad for p in model.parameters()]
    if not all(g is not None and bool(torch.isfinite(g).all()) for g in grads):
        raise AssertionError("non-finite or missing gradients under bfloat16 autocast")
    return float(loss.detach())


def training(device: torch.device) -> dict[str, object]:
    from waves import write_wave_store

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for i in range(3):
            write_wave_store(root / "sims" / f"{i:05d}.zarr", seed=i, side=8, frames=10)
        settings = {"data": [str(root)], "epochs": 2, "batch_size": 2, "device": str(device)}
        started = time.perf_counter()
        whole = train(TrainConfig(out=str(root / "a"), **settings))
        wall = time.perf_counter() - started
        split = TrainConfig(out=str(root / "b"), **settings)
        train(split, stop_after=1)
        resumed = train(split, resume=True)
    same = [h["train_loss"] for h in whole] == [h["train_loss"] for h in resumed]
    return {"losses": [h["train_loss"] for h in whole], "resume_equal": same, "wall_s": wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda")
    parser.add_argument("--size", default="paper")
    parser.add_argument("--json", type=Path, default=Path("device_nn.json"))
    args = parser.parse_args()
    device = torch.device(args.device)
    results: dict[str, object] = {"device": str(device), "torch": torch.__version__}
    if device.type == "cuda":
        results["gpu"] = torch.cuda.get_device_name(device)
    failed = False
    checks = (
        ("parity_max_abs", lambda: parity(device, args.size)),
        ("amp_loss", lambda: amp_step(device, args.size)),
        ("training", lambda: training(device)),
    )
    for name, check in checks:
        try:
            results[name] = check()
            print(f"{name}: {results[name]}", flush=True)
        except Exception as exc:  # report every check, then fail
            failed = True
            results[name] = f"FAILED: {type(exc).__name__}: {exc}"
            print(f"{name}: {results[name]}", flush=True)
    parity_ok = (
        isinstance(results.get("parity_max_abs"), float) and results["parity_max_abs"] < 1e-3
    )
    resume_ok = isinstance(results.get("training"), dict) and results["training"]["resume_equal"]
    failed = failed or not parity_ok or not resume_ok
    args.json.write_text(json.dumps(results, indent=2, default=str))
    print(f"wrote {args.json}: {'FAILED' if failed else 'all passed'}")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()

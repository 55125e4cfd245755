"""Does sample loading keep up with training? Loader samples/s against training samples/s.

Loads augmented samples (6-frame windows, the default augmentation) from simulation stores in
one process, as one DataLoader worker does, and trains the ``tiny`` ResUNet on batches of the
same samples on this CPU; prints both rates and how many loader workers one GPU would need at
the goal of 36 samples/s (3× the paper's 12 samples/s). Without ``--stores`` it first simulates
one focal beat of a dp = 2 mm heart (the paper's resolution, ≈ 19k particles), 200 ms.

    python benchmarks/loader_vs_training.py [--stores DIR] [--samples 64] [--steps 6]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

from mech2ep.data.augment import Augmentation
from mech2ep.data.samples import SampleDataset, collate
from mech2ep.nn.model import Mech2epModel, ModelConfig
from mech2ep.nn.network import network_config
from mech2ep.nn.training import collect_stores

GOAL_SAMPLES_PER_S = 36.0  # per GPU: 3 × 40,000 samples × 64 epochs / 60 h (paper)


def simulate(folder: Path) -> Path:
    store = folder / "beat.zarr"
    command = [sys.executable, "-m", "mech2ep", "simulate", "--template", "1", "--seed", "0"]
    command += ["--dp", "2", "--duration", "200", "--dt-save", "10", "--out", str(store)]
    subprocess.run(command, check=True)
    return folder


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stores", type=Path, help="dataset dir, store dir or store")
    parser.add_argument("--samples", type=int, default=64, help="samples loaded")
    parser.add_argument("--batch-size", type=int, default=4)
    parser.add_argument("--steps", type=int, default=6, help="training steps timed")
    parser.add_argument(
        "--json", type=Path, default=Path("benchmarks/results/loader_vs_training.json")
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        source = args.stores if args.stores is not None else simulate(Path(tmp))
        stores = collect_stores([str(source)])
        dataset = SampleDataset(stores, augment=Augmentation(), seed=0)
        count = min(args.samples, len(dataset))
        picks = [k * len(dataset) // count for k in range(count)]
        started = time.perf_counter()
        samples = [dataset[k] for k in picks]
        load_rate = count / (time.perf_counter() - started)
        points = sum(len(s.target) for s in samples) / count

        dp = float(dataset._store(0).attrs.get("dp_mm", 2.0))
        torch.manual_seed(0)
        model = Mech2epModel(ModelConfig(network=network_config("tiny"), voxel_size=dp))
        optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=0.01)
        batches = [
            collate([samples[(i * args.batch_size + j) % count] for j in range(args.batch_size)])
            for i in range(args.steps + 1)
        ]
        times = []
        for batch in batches:
            started = time.perf_counter()
            pred = model(batch.points, batch.features, batch.batch, len(batch))
            loss = torch.nn.functional.mse_loss(pred, batch.target)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            times.append(time.perf_counter() - started)
        train_rate = args.batch_size / (sum(times[1:]) / args.steps)  # first step: warm-up
    needed = GOAL_SAMPLES_PER_S / load_rate
    workers = math.ceil(1.5 * needed)  # half again as headroom for a slower file system
    print(f"{len(stores)} store(s), {len(dataset)} windows, {points:.0f} points per sample")
    print(f"{'':28}{'samples/s':>10}")
    print(f"{'loading (1 process, augm.)':28}{load_rate:>10.1f}")
    print(f"{'training tiny, CPU':28}{train_rate:>10.1f}   (loading / training = "
          f"{load_rate / train_rate:.1f})")  # fmt: skip
    print(
        f"a GPU at {GOAL_SAMPLES_PER_S:.0f} samples/s needs {needed:.2f} loader processes: "
        f"use --workers {workers} or more per GPU"
    )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(
        json.dumps(
            {
                "points_per_sample": points,
                "loader_samples_per_s": load_rate,
                "train_tiny_cpu_samples_per_s": train_rate,
                "batch_size": args.batch_size,
                "goal_gpu_samples_per_s": GOAL_SAMPLES_PER_S,
                "loader_processes_needed_per_gpu": needed,
                "loader_workers_recommended": workers,
                "torch_threads": torch.get_num_threads(),
            },
            indent=2,
        )
    )
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()

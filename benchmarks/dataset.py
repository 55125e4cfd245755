"""Dataset build throughput (1 and 2 Dask workers) and sample-loading throughput.

Builds the same ``--n`` small simulations (Table 3 draws, ``--dp`` and ``--duration``
overridden) once with 1 worker and once with 2 into fresh directories, reports simulations
per hour and the scaling efficiency; then loads augmented samples from the stores of the
second build (one loader process, as one DataLoader worker) and reports samples per second.
Prints a table, writes JSON.

    python benchmarks/dataset.py [--n 4] [--dp 3] [--duration 300] [--samples 200]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from mech2ep.data.augment import Augmentation
from mech2ep.data.build import build_dataset
from mech2ep.data.samples import SampleDataset
from mech2ep.data.spec import parse_spec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=4)
    parser.add_argument("--dp", type=float, default=3.0)
    parser.add_argument("--duration", type=float, default=300.0)
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--json", type=Path, default=Path("benchmarks/results/dataset.json"))
    args = parser.parse_args()
    spec = parse_spec({"n": args.n})
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            out = Path(tmp) / f"w{workers}"
            started = time.perf_counter()
            summary = build_dataset(
                spec, out, seed=0, workers=workers, dp=args.dp, duration=args.duration
            )
            wall = time.perf_counter() - started
            rows.append(
                {
                    "workers": workers,
                    "simulations": summary.completed,
                    "failed": summary.failed,
                    "wall_s": round(wall, 1),
                    "simulations_per_hour": round(3600 * summary.completed / wall, 1),
                }
            )
            print(
                f"{workers} worker(s): {summary.completed} simulations ({summary.failed} failed)"
                f" in {wall:.1f} s = {rows[-1]['simulations_per_hour']:.0f} per hour",
                flush=True,
            )
        efficiency = rows[1]["simulations_per_hour"] / (2 * rows[0]["simulations_per_hour"])
        print(f"scaling efficiency 1 -> 2 workers: {100 * efficiency:.0f} %")
        stores = sorted((Path(tmp) / "w2" / "sims").glob("*.zarr"))
        dataset = SampleDataset(stores, augment=Augmentation(), seed=0)
        count = min(args.samples, len(dataset))
        points = 0
        started = time.perf_counter()
        for k in range(count):
            points += len(dataset[k * len(dataset) // count].target)
        load = time.perf_counter() - started
        rate = count / load
        print(
            f"samples: {len(dataset)} windows; loaded {count} augmented in {load:.2f} s = "
            f"{rate:.0f} samples/s per loader process ({points / count:.0f} points each)"
        )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(
        json.dumps(
            {
                "dp_mm": args.dp,
                "duration_ms": args.duration,
                "build": rows,
                "scaling_efficiency": efficiency,
                "samples_per_s": rate,
                "points_per_sample": points / count,
                "windows": len(dataset),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()

"""Training and validation stores with whole templates held out (the CPU recipe's split).

    python benchmarks/split_by_template.py data/cpu-train data/cpu-train-focal … \
        --val-templates 8 --json split.json

Reads each dataset's manifest; complete simulations of the given templates go to validation,
the others to training; stores that never excite (< 5 % of the particles ever above 0.5, a
stimulus that did not capture) are left out of both. Prints the ``--data``/``--val`` arguments
for ``mech2ep train``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import zarr


def ever_excited(store: Path) -> float:
    """Fraction of particles above 0.5 in any frame (every second frame read)."""
    voltage = zarr.open_group(str(store), mode="r")["frames/voltage"]
    ever = np.zeros(voltage.shape[1], dtype=bool)
    for k in range(0, voltage.shape[0], 2):
        ever |= np.asarray(voltage[k]) > 0.5
    return float(ever.mean())


def split(datasets: list[Path], val_templates: set[int]) -> dict[str, list[str]]:
    """{"train": [...], "val": [...], "dead": [...]} store paths."""
    out: dict[str, list[str]] = {"train": [], "val": [], "dead": []}
    for dataset in datasets:
        for row_file in sorted((dataset / "manifest").glob("*.json")):
            row = json.loads(row_file.read_text())
            if row["status"] != "complete":
                continue
            store = dataset / row["store"]
            if ever_excited(store) < 0.05:
                out["dead"].append(str(store))
                continue
            held = row["parameters"]["geometry.template"] in val_templates
            out["val" if held else "train"].append(str(store))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("datasets", nargs="+", type=Path)
    parser.add_argument("--val-templates", type=int, nargs="+", required=True)
    parser.add_argument("--json", type=Path, help="also write the split here")
    args = parser.parse_args()
    result = split(args.datasets, set(args.val_templates))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    print(
        " ".join(
            [*(f"--data {s}" for s in result["train"]), *(f"--val {s}" for s in result["val"])]
        )
    )
    counts = {k: len(v) for k, v in result.items()}
    print(f"# {counts['train']} training, {counts['val']} validation, {counts['dead']} dead stores")


if __name__ == "__main__":
    main()

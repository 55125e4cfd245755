"""Training ablations (issue 18.1): one change at a time against a fixed baseline, on fixed data.

Every variant trains from scratch on the same training stores with the same seed, epochs and
samples, and is scored on the same validation stores (whole templates held out; never the
test templates). Each row: the best validation MAE (and its epoch), the mean predictor's MAE
over the same frames, their ratio, wall time and samples seen. A second seed of the baseline
measures the run-to-run spread, so a difference smaller than that is not a finding.

    python benchmarks/ablations.py --split split.json --out runs/ablations \
        [--variants baseline seed-1 augment rotation ...] [--epochs 3] \
        [--samples-per-epoch 1000] [--batch-size 8] [--json docs/results/ablations.json]

``split.json`` is what ``benchmarks/split_by_template.py --json`` writes. A variant whose run
directory already holds all its epochs is read, not retrained (the table can be rebuilt). Rows
already in the JSON for variants not run this time are kept, so the table grows across sessions;
``--context`` records the conditions of this run's rows (e.g. "nothing else running").
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path
from typing import Any

#: Every transform off: the base the single-transform variants switch one back on from.
NO_TRANSFORM: dict[str, Any] = {
    "rotation": False,
    "scale": None,
    "crop": None,
    "subsample": None,
    "noise_positions_mm": 0.0,
    "noise_displacements_mm": 0.0,
}


def _only(**on: Any) -> dict[str, Any]:
    return {"augment": True, "augmentation": {**NO_TRANSFORM, **on}}


#: name → (what changes, TrainConfig overrides against the baseline: tiny, no augmentation,
#: frame-to-frame displacements, voxel = dp, constant lr).
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "baseline": ("tiny, no augmentation, frame-to-frame, voxel = dp, constant lr", {}),
    "seed-1": ("the baseline with seed 1 (run-to-run spread)", {"seed": 1}),
    "augment": ("every transform on, rotation included", {"augment": True, "augmentation": {}}),
    "rotation": ("random rotation only", _only(rotation=True)),
    "scale": ("scale 0.9–1.1 only", _only(scale=(0.9, 1.1))),
    "crop": ("half-space crop (p 0.5) only", _only(crop="half-space")),
    "subsample": ("random subsample 50–100 % only", _only(subsample="random")),
    "noise": (
        "position (0.1 mm) and displacement (0.02 mm) noise only",
        _only(noise_positions_mm=0.1, noise_displacements_mm=0.02),
    ),
    "first": ("displacements relative to the window's first frame", {"displacement": "first"}),
    "rate": ("displacements ÷ frame interval × 20 ms (Δt_save-normalised)", {"rate": True}),
    "voxel-2mm": ("voxel 2 mm (finer than dp 3)", {"voxel_size": 2.0}),
    "voxel-4.5mm": ("voxel 4.5 mm (coarser than dp 3)", {"voxel_size": 4.5}),
    "small": ("the small network", {"size": "small"}),
    "cosine": ("cosine learning-rate schedule", {"scheduler": "cosine"}),
    "lr-3e-3": ("learning rate 0.003", {"lr": 3e-3}),
    # the one variant that changes the data: every second training store (4 focal, 2
    # reentrant); an epoch is at most every window once, so it sees 812 samples, not 1,000
    "half-data": (
        "every second training simulation (6 of 11; 812 windows, so 812 samples an epoch)",
        {"_every": 2},
    ),
    "rate-seed-1": (
        "displacement rates with seed 1 (the rate variant's spread)",
        {"rate": True, "seed": 1},
    ),
}


def read_run(run: Path) -> list[dict[str, str]]:
    """The rows of a run's metrics.csv ([] if it has none)."""
    path = run / "metrics.csv"
    return list(csv.DictReader(path.open())) if path.exists() else []


def summarise(name: str, rows: list[dict[str, str]]) -> dict[str, Any]:
    """The variant's table row from its per-epoch metrics."""
    best = min(rows, key=lambda r: float(r["val_mae"]))
    mae, mean = float(best["val_mae"]), float(best["val_mae_mean"])
    return {
        "variant": name,
        "change": VARIANTS[name][0],
        "best_val_mae": round(mae, 4),
        "best_epoch": int(best["epoch"]),
        "last_val_mae": round(float(rows[-1]["val_mae"]), 4),
        "val_mae_mean": round(mean, 4),
        "ratio": round(mae / mean, 3),
        "samples": sum(int(r["samples"]) for r in rows),
        "wall_s": round(sum(float(r["wall_s"]) for r in rows), 1),
        "samples_per_s": round(
            sum(int(r["samples"]) for r in rows) / sum(float(r["wall_s"]) for r in rows), 2
        ),
        "val_mae_by_epoch": [round(float(r["val_mae"]), 4) for r in rows],
    }


def _earlier_rows(path: Path, split: dict[str, Any]) -> list[dict[str, Any]]:
    """The rows an earlier run wrote to ``path``, if it used the same stores ([] otherwise)."""
    if not path.exists():
        return []
    earlier = json.loads(path.read_text())
    same = earlier.get("train") == split["train"] and earlier.get("val") == split["val"]
    return list(earlier["rows"]) if same else []


def markdown(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table (docs/learning.md)."""
    lines = [
        "| variant | change | val MAE by epoch | best (epoch) | mean predictor | ratio | "
        "samples/s |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        epochs = ", ".join(f"{v:.3f}" for v in r["val_mae_by_epoch"])
        change = f"{r['change']} ({r['context']})" if r.get("context") else r["change"]
        lines.append(
            f"| {r['variant']} | {change} | {epochs} | **{r['best_val_mae']:.3f}** "
            f"({r['best_epoch']}) | {r['val_mae_mean']:.3f} | {r['ratio']:.2f} | "
            f"{r['samples_per_s']:.1f} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--split", type=Path, required=True, help="split_by_template.py JSON")
    parser.add_argument("--out", type=Path, required=True, help="folder of the runs")
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--epochs", type=int, default=3)
    parser.add_argument("--samples-per-epoch", type=int, default=1000)
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--json", type=Path, default=Path("docs/results/ablations.json"))
    parser.add_argument("--context", default="", help="conditions of this run, kept per row")
    parser.add_argument(
        "--markdown", action="store_true", help="print the JSON's table as Markdown and stop"
    )
    args = parser.parse_args()
    if args.markdown:
        print(markdown(json.loads(args.json.read_text())["rows"]))
        return

    from mech2ep.nn.training import TrainConfig, train

    split = json.loads(args.split.read_text())
    base = {
        "data": split["train"],
        "val": split["val"],
        "size": "tiny",
        "augment": False,
        "epochs": args.epochs,
        "batch_size": args.batch_size,
        "samples_per_epoch": args.samples_per_epoch,
        "seed": 0,
    }
    table = _earlier_rows(args.json, split)
    print(f"{'variant':12} {'best MAE':>8} {'ep':>2} {'mean':>6} {'ratio':>5} {'samp/s':>6} "
          f"{'wall s':>6}  change")  # fmt: skip
    for name in args.variants:
        run = args.out / name
        rows = read_run(run)
        if len(rows) < args.epochs:
            started = time.perf_counter()
            overrides = dict(VARIANTS[name][1])
            every = overrides.pop("_every", 1)
            data = base["data"][::every]
            config = TrainConfig(**{**base, **overrides, "data": data, "out": str(run)})
            train(config, resume=bool(rows))
            rows = read_run(run)
            print(f"  ({name}: {time.perf_counter() - started:.0f} s)", flush=True)
        row = summarise(name, rows[: args.epochs])
        if args.context:
            row["context"] = args.context
        table = [r for r in table if r["variant"] != name] + [row]
        print(
            f"{name:12} {row['best_val_mae']:8.4f} {row['best_epoch']:2} "
            f"{row['val_mae_mean']:6.3f} {row['ratio']:5.2f} {row['samples_per_s']:6.2f} "
            f"{row['wall_s']:6.0f}  {row['change']}",
            flush=True,
        )
        args.json.parent.mkdir(parents=True, exist_ok=True)
        settings = {k: v for k, v in base.items() if k not in ("data", "val")}
        args.json.write_text(
            json.dumps(
                {"settings": settings, "train": split["train"], "val": split["val"], "rows": table},
                indent=1,
            )
            + "\n"
        )


if __name__ == "__main__":
    main()

"""The learning curve of a training run: validation MAE against samples seen, beside the
mean predictor's MAE (from RUN/metrics.csv). Writes a PNG and prints the table.

    python benchmarks/learning_curve.py runs/cpu-tiny --png docs/figures/learning_cpu_tiny.png
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="run directory (holds metrics.csv)")
    parser.add_argument("--png", type=Path, required=True)
    args = parser.parse_args()
    rows = list(csv.DictReader((args.run / "metrics.csv").open()))
    seen, total = [], 0
    for row in rows:
        total += int(row["samples"])
        seen.append(total)
    val = [float(r["val_mae"]) for r in rows]
    mean = [float(r["val_mae_mean"]) for r in rows]
    loss = [float(r["train_loss"]) for r in rows]
    print(f"{'epoch':>5} {'samples':>8} {'train loss':>10} {'val MAE':>8} {'mean MAE':>8}")
    for k, row in enumerate(rows):
        print(f"{row['epoch']:>5} {seen[k]:>8} {loss[k]:>10.4f} {val[k]:>8.4f} {mean[k]:>8.4f}")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    ax.plot(seen, val, "o-", color="k", label="validation MAE (model)")
    ax.plot(seen, mean, "--", color="0.5", label="validation MAE (training mean)")
    ax.set_xlabel("training samples seen")
    ax.set_ylabel("MAE (normalised voltage)")
    ax.set_ylim(0, max(mean) * 1.1)
    ax.legend(frameon=False)
    ax.set_title(args.run.name, fontsize=9)
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=120)
    print(f"wrote {args.png}")


if __name__ == "__main__":
    main()

"""The learning curve of a training run: validation MAE against samples seen, beside the
mean predictor's MAE (from RUN/metrics.csv). Writes a PNG and prints the table.

    python benchmarks/learning_curve.py runs/cpu-tiny --png docs/figures/learning_cpu_tiny.png

Several runs in order (a run and the fine-tunings that start from its weights) draw as one
lineage: samples accumulate across them and a dotted line marks where each run starts.
``RUN@N`` keeps a run's epochs up to N (the checkpoint the next run started from).

    python benchmarks/learning_curve.py runs-committed/cpu-tiny-5@17 runs-committed/cpu-tiny-6 \
        --png docs/figures/learning_cpu_tiny_6.png
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="run directories (hold metrics.csv), RUN@EPOCH")
    parser.add_argument("--png", type=Path, required=True)
    args = parser.parse_args()
    seen: list[int] = []
    val: list[float] = []
    mean: list[float] = []
    starts: list[tuple[int, str]] = []
    total = 0
    print(
        f"{'run':>16} {'epoch':>5} {'samples':>8} {'train loss':>10} {'val MAE':>8} {'mean MAE':>8}"
    )
    for arg in args.runs:
        path, _, last = arg.partition("@")
        run = Path(path)
        starts.append((total, run.name))
        for row in csv.DictReader((run / "metrics.csv").open()):
            if last and int(row["epoch"]) > int(last):
                break
            total += int(row["samples"])
            seen.append(total)
            val.append(float(row["val_mae"]))
            mean.append(float(row["val_mae_mean"]))
            print(
                f"{run.name:>16} {row['epoch']:>5} {total:>8} {float(row['train_loss']):>10.4f} "
                f"{val[-1]:>8.4f} {mean[-1]:>8.4f}"
            )

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    ax.plot(seen, val, "o-", color="k", ms=3, label="validation MAE (model)")
    ax.plot(seen, mean, "--", color="0.5", label="validation MAE (training mean)")
    for start, name in starts[1:]:
        ax.axvline(start, color="0.6", ls=":", lw=1)
        ax.text(start, max(mean) * 1.02, f" {name}", fontsize=7, color="0.4", va="bottom")
    ax.set_xlabel("training samples seen")
    ax.set_ylabel("MAE (normalised voltage)")
    ax.set_ylim(0, max(mean) * 1.1)
    ax.legend(frameon=False, loc="center right")
    ax.set_title(" → ".join(args.runs), fontsize=9)
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=120)
    print(f"wrote {args.png}")


if __name__ == "__main__":
    main()

"""Figure of prediction at points that were not tracked (docs/imaging.md, part 2).

A held-out heart's true voltage at one frame beside the voltage a mask-channel model predicts
at every particle from motion tracked at the walls only, on 8 mm short-axis slices, and on a
4 mm grid with 0.5 mm noise, one row per model; a long-axis cut (the particles within 2 mm
of the plane y = centre), the tracked points of each cut ringed in black. Prints each
panel's MAE at that frame and over every predicted frame. About a minute.

    python benchmarks/imaging_points_figure.py --store data/cpu-test-v2/sims/00000.zarr
        [--models models/experiments/imaging-aug.pt models/experiments/imaging-ft.pt]
        [--out docs/figures/imaging_points.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from imaging_cost import at_particles, observed
from mech2ep.data import open_store
from mech2ep.nn.checkpoint import load

REPO = Path(__file__).resolve().parents[1]
CUT_MM = 2.0
ROWS = (
    ("walls", {}, "walls only"),
    ("slices", {"spacing": 8.0}, "short-axis slices, 8 mm"),
    ("grid", {"spacing": 4.0, "smoothing": 2.0, "noise": 0.5}, "4 mm grid, σ 0.5 mm"),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", required=True, help="a held-out simulation store")
    parser.add_argument("--models", nargs="+", default=[
        str(REPO / "models/experiments/imaging-aug.pt"),
        str(REPO / "models/experiments/imaging-ft.pt"),
    ])  # fmt: skip
    parser.add_argument("--out", default=str(REPO / "docs/figures/imaging_points.png"))
    args = parser.parse_args()
    store = open_store(args.store)
    x0 = store.reference("positions").astype(np.float64)
    truth = store.voltage().astype(np.float32)
    excited = (truth >= 0.5).mean(axis=1)
    frame = int(np.argmin(np.abs(excited - 0.35) + (np.arange(len(truth)) < 6)))
    middle = 0.5 * (x0[:, 1].min() + x0[:, 1].max())
    cut = np.abs(x0[:, 1] - middle) <= CUT_MM + 1e-6
    seen = [(title, *observed(store, kind, parameters)[:2]) for kind, parameters, title in ROWS]
    fig, axes = plt.subplots(len(args.models), len(ROWS) + 1, sharex=True, sharey=True,
                             figsize=(4 * (len(ROWS) + 1), 4.3 * len(args.models)),
                             squeeze=False)  # fmt: skip
    for row, path in zip(axes, args.models, strict=True):
        model = load(path, backend="dense")
        name = Path(path).stem
        panels = [(f"truth, {store.time[frame]:.0f} ms", truth[frame], None)]
        for title, observation, rest in seen:
            asked, _, _ = at_particles(store, observation, rest)
            voltage = model.predict_observation(asked)
            now = float(np.abs(voltage[frame] - truth[frame]).mean())
            every = float(np.nanmean(np.abs(voltage - truth)[5:]))
            tracked = rest[np.abs(rest[:, 1] - middle) <= CUT_MM + 1e-6]
            panels.append((f"from {title}\nMAE {now:.3f} (this frame), {every:.3f} (all)",
                           voltage[frame], tracked))  # fmt: skip
            print(f"{name} {title}: MAE {now:.3f} at the frame, {every:.3f} over all frames")
        for ax, (title, values, tracked) in zip(row, panels, strict=True):
            image = ax.scatter(x0[cut, 0], x0[cut, 2], c=values[cut], s=7, cmap="inferno",
                               vmin=0.0, vmax=1.0)  # fmt: skip
            if tracked is not None:
                ax.scatter(tracked[:, 0], tracked[:, 2], s=14, facecolors="none",
                           edgecolors="k", linewidths=0.5)  # fmt: skip
            ax.set_title(title, fontsize=9)
            ax.set_aspect("equal")
        row[0].set_ylabel(f"{name}\nz (long axis), mm")
    for ax in axes[-1]:
        ax.set_xlabel("x, mm")
    fig.colorbar(image, ax=axes, shrink=0.7, label="normalised voltage")
    fig.suptitle("The voltage at every particle; the motion tracked at the ringed points only",
                 fontsize=10)  # fmt: skip
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110, bbox_inches="tight")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

"""Figure of the observation models (docs/imaging.md): what each records of one simulated beat.

Four panels on a long-axis cut (the points within 2 mm of the plane y = centre, seen along y):
every particle (the simulation), the 4 mm grid with 0.5 mm noise, the walls only, short-axis
slices every 8 mm; each point coloured by its displacement from rest at the frame of largest
mean displacement. Prints the points and frames each model records. A few seconds.

    python benchmarks/imaging_figure.py --store data/cpu-test-v2/sims/00000.zarr
        [--out docs/figures/imaging_observations.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from mech2ep.data import open_store
from mech2ep.data.imaging import ImagedMotion, observe

REPO = Path(__file__).resolve().parents[1]
CUT_MM = 2.0
ROWS = (
    ("grid", {"spacing": 4.0, "smoothing": 2.0, "noise": 0.5}, "grid 4 mm, σ 0.5 mm"),
    ("walls", {}, "walls only"),
    ("slices", {"spacing": 8.0}, "short-axis slices, 8 mm"),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", required=True, help="a simulation store with mechanics")
    parser.add_argument("--out", default=str(REPO / "docs/figures/imaging_observations.png"))
    args = parser.parse_args()
    store = open_store(args.store)
    x0 = store.reference("positions").astype(np.float64)
    x = store.positions().astype(np.float64)
    peak = int(np.argmax(np.linalg.norm(x - x0[None], axis=2).mean(axis=1)))
    at_ms = float(store.time[peak])
    y_mid = 0.5 * (x0[:, 1].min() + x0[:, 1].max())
    panels = [("simulation: every particle", x0, x[peak] - x0, len(x0), len(store.time))]
    print("| observation | points | frames |\n|---|---|---|")
    print(f"| every particle | {len(x0)} | {len(store.time)} |")
    for kind, parameters, title in ROWS:
        imaged: ImagedMotion = observe(store, kind, **parameters)
        frame = int(np.argmin(np.abs(np.asarray(imaged.observation.times) - at_ms)))
        moved = imaged.observation.points[frame] - imaged.reference
        obs = imaged.observation
        panels.append((title, imaged.reference, moved, obs.n_points, obs.n_frames))
        print(f"| {title} | {obs.n_points} | {obs.n_frames} |")
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 4.6), sharey=True)
    for ax, (title, rest, moved, n, frames) in zip(axes, panels, strict=True):
        cut = np.abs(rest[:, 1] - y_mid) <= CUT_MM + 1e-6
        scatter = ax.scatter(
            rest[cut, 0], rest[cut, 2], c=np.linalg.norm(moved[cut], axis=1), s=6,
            cmap="viridis", vmin=0.0, vmax=float(np.linalg.norm(x[peak] - x0, axis=1).max()),
        )  # fmt: skip
        ax.set_title(f"{title}\n{n} points, {frames} frames", fontsize=10)
        ax.set_aspect("equal")
        ax.set_xlabel("x, mm")
    axes[0].set_ylabel("z (long axis), mm")
    fig.colorbar(scatter, ax=axes, shrink=0.8, label=f"displacement at {at_ms:.0f} ms, mm")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110, bbox_inches="tight")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

"""A figure of a few (augmented) training samples, for a person to look at (docs/samples.md)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np

from mech2ep._atomic import atomic_path
from mech2ep.errors import Mech2epError

if TYPE_CHECKING:  # the samples are torch's; the figure itself needs no torch import
    from mech2ep.data.samples import SampleDataset

__all__ = ["render_samples"]

#: Resting → excited, as in the frame renders (``analysis/frames.py``).
VOLTAGE_COLOURS: Final = ("#2b6cb0", "#f6e05e", "#c53030")
#: At most this many arrows per panel (a seeded subsample of the points).
MAX_ARROWS: Final = 400


def render_samples(
    dataset: SampleDataset,
    png: str | Path,
    n: int = 4,
    *,
    seed: int = 0,
    dpi: int = 120,
) -> Path:
    """Draw ``n`` samples of ``dataset`` side by side into ``png`` and return its path.

    Each panel is a 3-D scatter of the sample's points coloured by the target voltage (0…1),
    with arrows for the window's last displacement field (mm, drawn to scale ×5 so that
    frame-to-frame motion is visible). Samples are spread evenly over the dataset and are
    augmented exactly as the dataset augments them; ``seed`` picks the arrows drawn.

    Parameters
    ----------
    dataset : the samples to draw
    png : output file (written atomically)
    n : number of samples (panels)
    seed : seed of the arrow subsample
    dpi : resolution of the PNG
    """
    from matplotlib.colors import LinearSegmentedColormap
    from matplotlib.figure import Figure

    if len(dataset) == 0:
        raise Mech2epError("render_samples: the dataset has no samples")
    if n < 1:
        raise Mech2epError(f"render_samples: n = {n}; draw at least one sample")
    n = min(n, len(dataset))
    picks = np.unique(np.linspace(0, len(dataset) - 1, n).round().astype(int))
    cmap = LinearSegmentedColormap.from_list("voltage", VOLTAGE_COLOURS)
    rng = np.random.default_rng(seed)
    fig = Figure(figsize=(4.0 * len(picks), 4.4), layout="constrained")
    scatter = None
    for panel, k in enumerate(picks):
        sample = dataset[int(k)]
        x = sample.points.numpy()
        v = sample.target.numpy()
        d = sample.features.numpy()[:, -3:]
        ax = fig.add_subplot(1, len(picks), panel + 1, projection="3d")
        scatter = ax.scatter(*x.T, c=v, cmap=cmap, vmin=0.0, vmax=1.0, s=4, depthshade=False)
        arrows = rng.choice(len(x), size=min(MAX_ARROWS, len(x)), replace=False)
        ax.quiver(*x[arrows].T, *(5.0 * d[arrows]).T, color="black", linewidth=0.5)
        ax.set_title(
            f"store {sample.store}, frames {sample.start}–{sample.start + dataset.window - 1}\n"
            f"{len(x)} points",
            fontsize=9,
        )
        ax.set_xlabel("x (mm)", fontsize=8)
        ax.set_ylabel("y (mm)", fontsize=8)
        ax.set_zlabel("z (mm)", fontsize=8)
        ax.tick_params(labelsize=7)
        span = np.ptp(x, axis=0).max() / 2 or 1.0
        mid = (x.max(axis=0) + x.min(axis=0)) / 2
        ax.set_xlim(mid[0] - span, mid[0] + span)
        ax.set_ylim(mid[1] - span, mid[1] + span)
        ax.set_zlim(mid[2] - span, mid[2] + span)
    if scatter is not None:
        fig.colorbar(scatter, ax=fig.axes, shrink=0.6, label="target voltage (normalised)")
    path = Path(png)
    with atomic_path(path) as temp:
        fig.savefig(temp, dpi=dpi)
    return path

"""Wave complexity and temporal consistency of a voltage sequence on particles (issue 13.1).

- **Excited regions**: per frame, the number of separate excited regions (connected sets of
  particles above 0.5, neighbours within 1.01 lattice spacings, at least ``MIN_REGION``
  particles): one for a focal wave, several for a figure-of-eight or broken-up reentry.
- **Temporal change**: the mean |v(k+1) − v(k)| between consecutive frames; a prediction's over
  the truth's tells a smoothed or lagging one (< 1) from a jittery one (> 1).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

#: Excited sets of fewer particles are not counted as regions (specks at a threshold).
MIN_REGION = 5


def neighbour_pairs(positions: NDArray[np.floating]) -> NDArray[np.int64]:
    """(P, 2) pairs of particles within 1.01 × the median nearest-neighbour distance."""
    x = np.asarray(positions, dtype=np.float64)
    tree = cKDTree(x)
    spacing = float(np.median(tree.query(x, k=2)[0][:, 1]))
    return np.asarray(tree.query_pairs(1.01 * spacing, output_type="ndarray"), dtype=np.int64)


def excited_regions(
    voltage: NDArray[np.floating], pairs: NDArray[np.int64], threshold: float = 0.5
) -> NDArray[np.int64]:
    """Number of excited regions in each frame of ``voltage`` (T, N)."""
    v = np.asarray(voltage)
    n = v.shape[1]
    counts = np.zeros(len(v), dtype=np.int64)
    for k, frame in enumerate(v):
        up = frame > threshold
        if up.sum() < MIN_REGION:
            continue
        keep = up[pairs[:, 0]] & up[pairs[:, 1]]
        i, j = pairs[keep, 0], pairs[keep, 1]
        graph = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
        _, label = connected_components(graph, directed=False)
        sizes = np.bincount(label[up])
        counts[k] = int(np.sum(sizes >= MIN_REGION))
    return counts


def temporal_change(voltage: NDArray[np.floating]) -> float:
    """Mean |v(k+1) − v(k)| over consecutive frames and points (NaN with one frame)."""
    v = np.asarray(voltage, dtype=np.float64)
    if len(v) < 2:
        return float("nan")
    return float(np.abs(np.diff(v, axis=0)).mean())

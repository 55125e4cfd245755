"""The network's inputs when the points predicted at are not the points observed (issue 35).

A model with a *mask channel* (``ModelConfig.mask_channel``) reads, per point, the 3·(W−1)
displacement values and one more: 1 where the point was observed (its displacements are
measured), 0 where it is only a query point (its displacements are unknown and given as 0).
The network sees both kinds in one point cloud and fills the unobserved region from the
observed one; nothing unobserved is passed off as motionless.

Query points are given at rest, in the configuration of the observation's rest positions
(:attr:`~mech2ep.data.observation.Observation.rest`), and follow the observed motion: a query
point's position in a frame is its rest position plus the inverse-distance-weighted mean of
the displacements of its ``neighbours`` nearest observed points at rest
(:class:`QueryMap`). A query point within ``tolerance`` of an observed point *is* that point
(walls and slices observe particles that are also query points). Training
(``SampleDataset`` with imaging augmentation) and prediction
(``Mech2epModel.predict_observation``) form the inputs by the same function,
:func:`masked_inputs`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from mech2ep.data.features import observation_inputs
from mech2ep.data.observation import Observation
from mech2ep.errors import Mech2epError

__all__ = ["NEIGHBOURS", "OUTSIDE_EXTENT", "OUTSIDE_SPACINGS", "QueryMap", "masked_inputs"]

Array = NDArray[np.float64]

#: Observed points whose displacements carry a query point.
NEIGHBOURS = 8
#: A query point farther than this many observed-point spacings (the median distance between
#: nearest observed points), and farther than ``OUTSIDE_EXTENT`` of the observed points'
#: largest bounding-box edge, from every observed point is outside what was observed (slices
#: 10 mm apart leave the apex up to 11 mm from the nearest slice in a heart of 100 mm).
OUTSIDE_SPACINGS = 3.0
OUTSIDE_EXTENT = 0.15


@dataclass(frozen=True)
class QueryMap:
    """How query points at rest follow observed points.

    Attributes
    ----------
    rest : (M, 3) the query points at rest, mm
    same : (M,) the observed point each query point is (within the tolerance), −1 for none
    neighbours : (M, k) the observed points carrying each query point
    weights : (M, k) their inverse-distance weights, each row summing to 1
    """

    rest: Array
    same: NDArray[np.int64]
    neighbours: NDArray[np.int64]
    weights: Array

    @classmethod
    def build(
        cls,
        query: NDArray[np.floating],
        observed_rest: NDArray[np.floating],
        *,
        neighbours: int = NEIGHBOURS,
        tolerance: float = 1e-3,
        check_outside: bool = True,
    ) -> QueryMap:
        """The map of ``query`` (M, 3) mm onto the observed points at rest (N, 3) mm;
        ``check_outside`` False skips the check below (training's own observation models).

        Raises
        ------
        Mech2epError
            If there are no query or no observed points, or query points lie outside what was
            observed (:data:`OUTSIDE_SPACINGS`, :data:`OUTSIDE_EXTENT`).
        """
        from scipy.spatial import cKDTree

        q = np.asarray(query, dtype=np.float64)
        x0 = np.asarray(observed_rest, dtype=np.float64)
        if len(q) == 0:
            raise Mech2epError("no query points: give at least one point to predict at")
        if len(x0) == 0:
            raise Mech2epError("an empty observation: no point was observed")
        tree = cKDTree(x0)
        k = min(neighbours, len(x0))
        distance, index = tree.query(q, k=k)
        distance, index = distance.reshape(len(q), k), index.reshape(len(q), k)
        spacing = float(np.median(tree.query(x0, k=2)[0][:, 1])) if len(x0) > 1 else 0.0
        extent = float(np.max(x0.max(axis=0) - x0.min(axis=0)))
        limit = max(OUTSIDE_SPACINGS * spacing, OUTSIDE_EXTENT * extent)
        outside = distance[:, 0] > limit
        if check_outside and len(x0) > 1 and outside.any():
            raise Mech2epError(
                f"{int(outside.sum())} of {len(q)} query points lie outside the observed "
                f"points (up to {distance[:, 0].max():.1f} mm from the nearest, more than "
                f"{limit:.1f} mm): give points of the same heart, at rest, in the motion's "
                "coordinates"
            )
        same = np.where(distance[:, 0] <= tolerance, index[:, 0], -1).astype(np.int64)
        inverse = 1.0 / np.maximum(distance, tolerance) ** 2
        weights = inverse / inverse.sum(axis=1, keepdims=True)
        return cls(q, same, index.astype(np.int64), weights)

    def positions(
        self, observed_rest: NDArray[np.floating], observed: NDArray[np.floating]
    ) -> Array:
        """The query points (M, 3) mm in a frame where the observed points are at
        ``observed`` (N, 3) mm (their rest positions ``observed_rest``)."""
        u = np.asarray(observed, dtype=np.float64) - np.asarray(observed_rest, dtype=np.float64)
        moved = self.rest + np.einsum("mk,mkc->mc", self.weights, u[self.neighbours])
        hit = self.same >= 0
        moved[hit] = np.asarray(observed, dtype=np.float64)[self.same[hit]]
        return moved


def masked_inputs(
    observation: Observation,
    displacement: Literal["frame", "first"],
    *,
    rate: bool = False,
    query: QueryMap | None = None,
    target_frame: int = -1,
) -> tuple[Array, Array, NDArray[np.int64]]:
    """A window's observation → the inputs of a model with a mask channel.

    Returns the points (P, 3) mm at ``target_frame``, their features (P, 3·(W−1) + 1):
    displacements (mm, :func:`~mech2ep.data.features.observation_inputs`) and the mask
    column, and ``at`` (M,): the point of each query point (without ``query``: the observed
    points, ``at`` = 0…N′−1). The observed points come first, then the query points that are
    not observed points, with zero displacements and mask 0. ``query`` is built against the
    observed points' rest positions (``observation.observed_values(observation.rest)``).
    """
    x, d = observation_inputs(observation, displacement, rate=rate, target_frame=target_frame)
    observed = np.concatenate([d.reshape(len(d), -1), np.ones((len(d), 1))], axis=1)
    if query is None:
        return x, observed, np.arange(len(x), dtype=np.int64)
    extra = query.same < 0
    moved = query.positions(observation.observed_values(observation.rest), x)[extra]
    at = query.same.copy()
    at[extra] = len(x) + np.arange(int(extra.sum()))
    points = np.concatenate([x, moved])
    features = np.concatenate([observed, np.zeros((len(moved), observed.shape[1]))])
    return points, features, at

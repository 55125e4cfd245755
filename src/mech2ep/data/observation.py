"""What was observed of a heart's motion: the one representation the input side consumes.

An :class:`Observation` holds the positions of N tracked points in T frames (mm), the frame
times (ms), which points were observed (a mask), and optionally the points at which the
voltage is wanted. The network's features are computed from it
(:func:`mech2ep.data.samples.observation_inputs`): training samples from a store's window
(``SampleDataset``) and prediction from a store or a user's motion file
(``Mech2epModel.predict_observation``) each build one and pass it on.

An observation model — displacement on an imaging grid, the walls only, slices, noise —
turns a simulation into an Observation (other points, a mask); the feature computation and
the network take it unchanged. A simulation store observes every particle in every frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # a reader of motion files need not load the store's libraries
    from mech2ep.data.store import SimulationStore

__all__ = ["Observation"]


@dataclass(frozen=True)
class Observation:
    """The motion a prediction is made from.

    Attributes
    ----------
    points : (T, N, 3) positions of the same N points in T frames, mm (any float dtype; the
        features are computed in float64)
    times : (T,) frame times, ms (held as float64), or None when unknown
    mask : which points were observed: (N,) in every frame, or (T, N) per frame; None: all.
        Features are formed at the points observed in every frame of a window
        (:attr:`observed`)
    query : (M, 3) points at which the voltage is wanted, mm, at rest (the configuration of
        ``reference``); they follow the observed points' motion (:mod:`mech2ep.data.query`).
        None: the observed points
    reference : (N, 3) the tracked points at rest, mm; None: the first frame's positions
    """

    points: NDArray[np.floating]
    times: NDArray[np.floating] | None = None
    mask: NDArray[np.bool_] | None = None
    query: NDArray[np.floating] | None = None
    reference: NDArray[np.floating] | None = None

    def __post_init__(self) -> None:
        x = np.asarray(self.points)
        if x.ndim != 3 or x.shape[2] != 3:
            raise ValueError(f"points of shape {x.shape}: need (T, N, 3) mm")
        object.__setattr__(self, "points", x)
        if self.times is not None:
            t = np.asarray(self.times, dtype=np.float64)
            if t.shape != x.shape[:1]:
                raise ValueError(f"times of shape {t.shape} for {x.shape[0]} frames")
            object.__setattr__(self, "times", t)
        if self.mask is not None:
            m = np.asarray(self.mask, dtype=bool)
            if m.shape not in ((x.shape[1],), x.shape[:2]):
                raise ValueError(f"mask of shape {m.shape}: need (N,) or (T, N) = {x.shape[:2]}")
            object.__setattr__(self, "mask", m)
        if self.query is not None:
            q = np.asarray(self.query)
            if q.ndim != 2 or q.shape[1] != 3:
                raise ValueError(f"query of shape {q.shape}: need (M, 3) mm")
            object.__setattr__(self, "query", q)
        if self.reference is not None:
            r = np.asarray(self.reference)
            if r.shape != x.shape[1:]:
                raise ValueError(f"reference of shape {r.shape}: need (N, 3) = {x.shape[1:]}")
            object.__setattr__(self, "reference", r)

    @classmethod
    def from_store(
        cls,
        store: SimulationStore,
        frames: slice = slice(None),
        *,
        times: NDArray[np.floating] | None = None,
    ) -> Observation:
        """A store's tracked particles in ``frames``, every particle observed.

        ``times`` : the frames' times (ms), if already read (default: the store's)."""
        at = np.asarray(store.time)[frames] if times is None else times
        return cls(points=store.positions(frames), times=at)

    @property
    def n_frames(self) -> int:
        """T, the frames observed."""
        return int(self.points.shape[0])

    @property
    def n_points(self) -> int:
        """N, the tracked points (observed or not)."""
        return int(self.points.shape[1])

    @property
    def observed(self) -> NDArray[np.bool_]:
        """(N,) the points observed in every frame."""
        if self.mask is None:
            return np.ones(self.n_points, dtype=bool)
        return self.mask if self.mask.ndim == 1 else np.asarray(self.mask.all(axis=0))

    @property
    def rest(self) -> NDArray[np.floating]:
        """(N, 3) the tracked points at rest: ``reference``, else the first frame, mm."""
        return self.points[0] if self.reference is None else self.reference

    def observed_values(self, values: NDArray[Any]) -> NDArray[Any]:
        """Per-point ``values`` (N, …) at the observed points only (:attr:`observed`)."""
        return values if self.mask is None else values[self.observed]

    def window(self, start: int, length: int) -> Observation:
        """Frames ``start`` … ``start + length − 1``: their points, times and mask (the query
        and the rest positions, :attr:`rest`, kept)."""
        if not (0 <= start and length >= 1 and start + length <= self.n_frames):
            raise ValueError(f"frames {start}..{start + length - 1} of {self.n_frames}")
        frames = slice(start, start + length)
        mask = self.mask
        if mask is not None and mask.ndim == 2:
            mask = mask[frames]
        times = None if self.times is None else self.times[frames]
        return Observation(self.points[frames], times, mask, self.query, self.rest)

"""Training samples: windows of consecutive frames from simulation stores (docs/samples.md).

A sample is a window of ``window`` (:data:`~mech2ep.registry.WINDOW`, 6) consecutive saved
frames f₀…f₅ of one store. The input is 5 displacement vector fields per point (15 values):
x(f_k) − x(f_{k−1}) frame-to-frame by default, or x(f_k) − x(f₀) relative to the window's
first frame, k = 1…5 — the same at train and predict time, and no undeformed reference
configuration is needed (as in the paper). The points
are the deformed positions at the target frame; the target is the normalised voltage per point
at that frame (the window's last by default). Windows overlap with a configurable stride.

With ``rate=True`` each displacement is divided by the window's frame interval Δt (ms) and
multiplied by ``REFERENCE_DT_MS`` (20 ms): a velocity in mm per 20 ms, so that the same motion
gives the same features whether it was saved every 13 or every 32 ms.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from numpy.typing import NDArray
from torch.utils.data import Dataset

from mech2ep.data.augment import Augmentation, apply_augmentation
from mech2ep.data.features import REFERENCE_DT_MS, observation_inputs, window_displacements
from mech2ep.data.imaging_augment import Imager, ImagingAugmentation
from mech2ep.data.observation import Observation
from mech2ep.data.query import masked_inputs
from mech2ep.data.store import SimulationStore, open_store
from mech2ep.errors import Mech2epError
from mech2ep.registry import WINDOW

__all__ = [
    "REFERENCE_DT_MS",
    "Batch",
    "Sample",
    "SampleDataset",
    "collate",
    "observation_inputs",
    "split_by_simulation",
    "window_displacements",
]

StoreLike = str | Path | SimulationStore

#: MiB of stores' frames a :class:`SampleDataset` keeps in memory (each loader process its own;
#: 90 stores of 8,000 particles and 80 frames take 0.8 GiB)
CACHE_MB = 2048.0


@dataclass(frozen=True)
class Sample:
    """One sample (torch tensors on the CPU).

    Attributes
    ----------
    points : (N, 3) float32 deformed positions at the target frame, mm
    features : (N, 3·(window−1)) float32 displacements, mm, ordered
        [d₁x, d₁y, d₁z, d₂x, …, d₅z]
    target : (N,) float32 normalised voltage at the target frame
    store : index of the store in the dataset's list
    start : the window's first frame in that store
    """

    points: torch.Tensor
    features: torch.Tensor
    target: torch.Tensor
    store: int
    start: int


@dataclass(frozen=True)
class Batch:
    """Samples of different sizes concatenated point-wise, with a batch index per point.

    Attributes
    ----------
    points : (ΣN, 3) float32, mm
    features : (ΣN, F) float32, mm
    target : (ΣN,) float32
    batch : (ΣN,) int64 sample of each point, 0…B−1 (the layout sparse-convolution libraries use)
    sizes : (B,) int64 points per sample
    store, start : (B,) int64 the samples' stores and first frames
    """

    points: torch.Tensor
    features: torch.Tensor
    target: torch.Tensor
    batch: torch.Tensor
    sizes: torch.Tensor
    store: torch.Tensor
    start: torch.Tensor

    def to(self, device: torch.device | str) -> Batch:
        """The batch on ``device`` (a new object)."""
        return Batch(*(getattr(self, f).to(device) for f in self.__dataclass_fields__))

    def __len__(self) -> int:
        return len(self.sizes)


def collate(samples: list[Sample]) -> Batch:
    """Batch variable-size point clouds: concatenate points and record each point's sample.

    Use as ``DataLoader(dataset, batch_size=B, collate_fn=collate)``.
    """
    if not samples:
        raise ValueError("collate needs at least one sample")
    sizes = torch.tensor([len(s.points) for s in samples], dtype=torch.int64)
    return Batch(
        points=torch.cat([s.points for s in samples]),
        features=torch.cat([s.features for s in samples]),
        target=torch.cat([s.target for s in samples]),
        batch=torch.repeat_interleave(torch.arange(len(samples), dtype=torch.int64), sizes),
        sizes=sizes,
        store=torch.tensor([s.store for s in samples], dtype=torch.int64),
        start=torch.tensor([s.start for s in samples], dtype=torch.int64),
    )


def _where(store: StoreLike) -> str:
    return store.where if isinstance(store, SimulationStore) else str(store)


class SampleDataset(Dataset[Sample]):
    """Windows of consecutive frames from simulation stores, optionally augmented on the fly.

    Parameters
    ----------
    stores : store paths (or fsspec URLs) or opened stores; each must carry deformed positions
    window : frames per window (6: 5 displacement fields)
    stride : frames between the first frames of consecutive windows (1: maximal overlap;
        ``window``: no overlap)
    displacement : ``"frame"`` (x(f_k) − x(f_{k−1})) or ``"first"`` (x(f_k) − x(f₀))
    rate : divide the displacements by the window's frame interval, × ``REFERENCE_DT_MS``
    target_frame : ``"last"`` or the frame 0…window−1 within the window whose voltage (and
        positions) form the target
    augment : transforms applied per sample (``None``: none)
    mask_channel : features for a model with a mask channel (:mod:`mech2ep.data.query`):
        the displacements and a last column, 1 at observed points, 0 at query-only points
        (whose displacements are 0); the target is NaN at points without one (grid nodes)
    imaging : observation models each window is seen through
        (:class:`~mech2ep.data.imaging_augment.ImagingAugmentation`; implies
        ``mask_channel``); ``None``: every particle observed
    seed : augmentation seed; sample k of epoch e is augmented with
        ``numpy.random.default_rng([seed, e, k])``, so it is reproducible and independent of
        loader workers and order

    Sample k is the (store, first frame) pair in store order, then frame order. A store shorter
    than ``window`` contributes no samples.
    """

    def __init__(
        self,
        stores: Sequence[StoreLike],
        *,
        window: int = WINDOW,
        stride: int = 1,
        displacement: Literal["frame", "first"] = "frame",
        rate: bool = False,
        target_frame: Literal["last"] | int = "last",
        augment: Augmentation | None = None,
        mask_channel: bool = False,
        imaging: ImagingAugmentation | None = None,
        seed: int = 0,
        cache_mb: float = CACHE_MB,
    ) -> None:
        if window < 2:
            raise Mech2epError(f"window {window}: need at least 2 frames (1 displacement field)")
        if stride < 1:
            raise Mech2epError(f"stride {stride}: need at least 1 frame")
        if displacement not in ("frame", "first"):
            raise Mech2epError(f"displacement {displacement!r}: use 'frame' or 'first'")
        if target_frame == "last":
            target = window - 1
        elif isinstance(target_frame, int) and 0 <= target_frame < window:
            target = target_frame
        else:
            raise Mech2epError(f"target_frame {target_frame!r}: use 'last' or 0..{window - 1}")
        self.window, self.stride, self.displacement = window, stride, displacement
        self.rate = bool(rate)
        self.target_frame = target
        self.augment = augment
        self.imager = None if imaging is None else Imager(imaging)
        self.mask_channel = bool(mask_channel) or imaging is not None
        self._rest: dict[int, NDArray[np.float64]] = {}
        self.seed = seed
        self.epoch = 0
        self.wheres = [_where(s) for s in stores]
        self._open: dict[int, SimulationStore] = {}
        self.cache_bytes = int(cache_mb * 2**20)
        self._memory: dict[int, tuple[NDArray[np.float32], NDArray[np.float16]]] = {}
        self._beyond: set[int] = set()  # stores read by window: they did not fit
        self._held = 0
        index: list[tuple[int, int]] = []
        self.times: list[NDArray[np.float64]] = []
        for i, given in enumerate(stores):
            store = given if isinstance(given, SimulationStore) else open_store(given)
            if not store.has_positions:
                raise Mech2epError(
                    f"{store.where}: the store has no deformed positions (a run without "
                    "mechanics) and cannot give samples"
                )
            self._open[i] = store
            self.times.append(np.asarray(store.time, dtype=np.float64))
            frames = len(store.time)
            index.extend((i, t0) for t0 in range(0, frames - window + 1, stride))
        self.index = np.asarray(index, dtype=np.int64).reshape(-1, 2)

    def set_epoch(self, epoch: int) -> None:
        """Draw fresh augmentations for a new epoch (same epoch and index: same augmentation)."""
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.index)

    def __getstate__(self) -> dict[str, Any]:
        # Loader workers reopen stores themselves rather than share zarr handles.
        state = self.__dict__.copy()
        state["_open"] = {}
        state["_memory"], state["_beyond"], state["_held"] = {}, set(), 0
        state["_rest"] = {}
        return state

    def _store(self, i: int) -> SimulationStore:
        if i not in self._open:
            self._open[i] = open_store(self.wheres[i])
        return self._open[i]

    def window_arrays(
        self, k: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float32]]:
        """Sample k before augmentation: points (N, 3), displacements (N, window−1, 3), target
        (N,), from the store's :class:`~mech2ep.data.observation.Observation` of the window."""
        seen, voltage = self._window(k)
        points, d = observation_inputs(
            seen, self.displacement, rate=self.rate, target_frame=self.target_frame
        )
        return points, d, seen.observed_values(voltage.astype(np.float32))

    def masked_arrays(
        self, k: int, rng: np.random.Generator
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float32]]:
        """Sample k for a model with a mask channel, before geometric augmentation: points
        (P, 3) mm, features (P, 3·(window−1) + 1) and target (P,) (NaN at grid nodes), the
        window seen through an observation model drawn with ``rng`` (with ``imaging``)."""
        seen, voltage = self._window(k)
        query = None
        if self.imager is not None:
            s = int(self.index[k][0])
            imaged = self.imager.observe(s, self._rest_of(s), seen.points, seen.times, rng)
            seen, query = imaged.observation, imaged.query
        points, features, at = masked_inputs(
            seen, self.displacement, rate=self.rate, query=query, target_frame=self.target_frame
        )
        target = np.full(len(points), np.nan, dtype=np.float32)
        target[at] = voltage
        return points, features, target

    def _window(self, k: int) -> tuple[Observation, NDArray[Any]]:
        """Sample k's window of every particle and its target frame's voltage."""
        s, t0 = (int(v) for v in self.index[k])
        frames = slice(t0, t0 + self.window)
        held = self._in_memory(s)
        if held is not None:
            seen = Observation(points=held[0][frames], times=self.times[s][frames])
            return seen, held[1][t0 + self.target_frame]
        store = self._store(s)
        seen = Observation.from_store(store, frames, times=self.times[s][frames])
        return seen, store.voltage(t0 + self.target_frame)

    def _rest_of(self, s: int) -> NDArray[np.float64]:
        """Store ``s``'s particles at rest (its reference positions), mm."""
        if s not in self._rest:
            rest = self._store(s).reference("positions")
            self._rest[s] = np.asarray(rest, dtype=np.float64)
        return self._rest[s]

    def _in_memory(self, s: int) -> tuple[NDArray[np.float32], NDArray[np.float16]] | None:
        """Store ``s``'s positions and voltage, read whole the first time they are wanted while
        the stores held stay within ``cache_bytes``; None for a store beyond it (read by
        window). One read of a store's frames costs about what two windows' reads cost."""
        if s in self._memory:
            return self._memory[s]
        if s in self._beyond:  # the stores held only grow: it will not fit later either
            return None
        store = self._store(s)
        frames, n = len(self.times[s]), int(store.group["frames/voltage"].shape[1])
        size = frames * n * (3 * 4 + 2)
        if self._held + size > self.cache_bytes:
            self._beyond.add(s)
            return None
        self._memory[s] = (store.positions(), store.voltage())
        self._held += size
        return self._memory[s]

    def __getitem__(self, k: int) -> Sample:
        if not -len(self) <= k < len(self):
            raise IndexError(f"sample {k} outside 0..{len(self) - 1}")
        k = int(k) % len(self)
        rng = np.random.default_rng([self.seed, self.epoch, k])
        mask = None
        if self.mask_channel:
            points, features, target = self.masked_arrays(k, rng)
            mask = features[:, -1] > 0
            d = features[:, :-1].reshape(len(points), self.window - 1, 3)
        else:
            points, d, target = self.window_arrays(k)
        if self.augment is not None:
            out = apply_augmentation(self.augment, points, d, target, rng)
            points, d, target = out.points, out.displacements, out.target
            if mask is not None:
                mask = mask[out.index]
                d[~mask] = 0.0  # the displacement noise only where something was observed
        flat = d.reshape(len(d), -1)
        if mask is not None:
            flat = np.concatenate([flat, mask[:, None]], axis=1)
        s, t0 = (int(v) for v in self.index[k])
        return Sample(
            points=torch.from_numpy(points.astype(np.float32)),
            features=torch.from_numpy(flat.astype(np.float32)),
            target=torch.from_numpy(np.ascontiguousarray(target, dtype=np.float32)),
            store=s,
            start=t0,
        )


def split_by_simulation(
    stores: list[Any], fractions: tuple[float, ...] = (0.8, 0.1, 0.1), seed: int = 0
) -> tuple[list[Any], ...]:
    """Split stores (one simulation, one geometry each) into disjoint parts, seeded.

    The stores are shuffled with ``numpy.random.default_rng(seed)`` and cut at the cumulative
    fractions (rounded), so no simulation is on two sides; each part keeps the input order.

    Parameters
    ----------
    stores : store paths or opened stores (anything; distinct items)
    fractions : non-negative parts summing to 1, e.g. (train, validation, test)
    seed : shuffling seed

    Returns
    -------
    tuple of lists, one per fraction
    """
    f = np.asarray(fractions, dtype=np.float64)
    if f.ndim != 1 or len(f) == 0 or np.any(f < 0) or abs(f.sum() - 1.0) > 1e-6:
        raise Mech2epError(f"split fractions {fractions}: need non-negative parts summing to 1")
    n = len(stores)
    order = np.random.default_rng(seed).permutation(n)
    bounds = np.concatenate([[0], np.round(np.cumsum(f) * n).astype(np.int64)])
    bounds[-1] = n
    return tuple([stores[i] for i in np.sort(order[a:b])] for a, b in itertools.pairwise(bounds))

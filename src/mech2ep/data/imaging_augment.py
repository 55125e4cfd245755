"""Imaging as augmentation: each training window seen by a random observation model (issue 35).

With ``ImagingAugmentation`` a ``SampleDataset`` shows the network, for each window, what an
imager would have recorded of it (:mod:`mech2ep.data.imaging`): the full motion, a grid, the
walls or slices, with or without tracking noise, drawn from the sample's generator. The
voltage is asked at every particle; the observed points carry their displacements and a mask
of 1, the particles not observed are query points (mask 0, :mod:`mech2ep.data.query`).

The grid's kernel weights, the walls' and slices' particles and the query maps depend only on
the store's rest positions and the drawn parameters, and are kept per store (:class:`Imager`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.data import imaging
from mech2ep.data.observation import Observation
from mech2ep.data.query import QueryMap
from mech2ep.errors import Mech2epError

__all__ = ["IMAGING_KINDS", "Imaged", "Imager", "ImagingAugmentation"]

Array = NDArray[np.float64]

#: What a window can be seen as: the full motion or one of the observation models.
IMAGING_KINDS = ("full", *imaging.KINDS)


@dataclass(frozen=True)
class ImagingAugmentation:
    """The distribution of observation models a training window is seen through.

    Parameters
    ----------
    kinds : probability of each of :data:`IMAGING_KINDS` (normalised)
    grid_spacing_mm : grid spacings drawn from (uniformly); the kernel's std is half of it
    slice_spacing_mm : slice spacings drawn from (uniformly); one particle layer each
    slice_axes : probability of each slice normal (x, y, z; z: short-axis slices)
    clean_probability : probability of no tracking noise
    noise_mm : (low, high) of the uniform noise σ otherwise, mm per component and frame
    """

    kinds: dict[str, float] = field(
        default_factory=lambda: {"full": 0.2, "grid": 0.4, "walls": 0.2, "slices": 0.2}
    )
    grid_spacing_mm: tuple[float, ...] = (2.0, 3.0, 4.0, 5.0, 6.0, 8.0)
    slice_spacing_mm: tuple[float, ...] = (6.0, 8.0, 10.0)
    slice_axes: dict[str, float] = field(default_factory=lambda: {"z": 0.6, "x": 0.2, "y": 0.2})
    clean_probability: float = 0.3
    noise_mm: tuple[float, float] = (0.0, 1.0)

    def __post_init__(self) -> None:
        for name, table, allowed in (
            ("kinds", self.kinds, IMAGING_KINDS),
            ("slice_axes", self.slice_axes, ("x", "y", "z")),
        ):
            unknown = sorted(set(table) - set(allowed))
            if unknown or not table:
                raise Mech2epError(
                    f"imaging {name} {dict(table)}: use some of {', '.join(allowed)}"
                )
            if any(not p >= 0 for p in table.values()) or not sum(table.values()) > 0:
                raise Mech2epError(
                    f"imaging {name} {dict(table)}: need probabilities ≥ 0, not all 0"
                )
        for name, values in (
            ("grid_spacing_mm", self.grid_spacing_mm),
            ("slice_spacing_mm", self.slice_spacing_mm),
        ):
            if not values or any(not v > 0 for v in values):
                raise Mech2epError(f"imaging {name} {list(values)}: need spacings > 0 mm")
            object.__setattr__(self, name, tuple(float(v) for v in values))
        if not 0 <= self.clean_probability <= 1:
            raise Mech2epError(f"imaging clean_probability {self.clean_probability}: need 0..1")
        low, high = self.noise_mm
        if not 0 <= low <= high:
            raise Mech2epError(f"imaging noise_mm {self.noise_mm}: need 0 <= low <= high")
        object.__setattr__(self, "noise_mm", (float(low), float(high)))

    def draw(self, rng: np.random.Generator) -> dict[str, Any]:
        """One observation model and its parameters: ``kind``, ``noise`` (mm) and ``spacing``
        (grid, slices) and ``axis`` (slices)."""
        kind = _choice(self.kinds, rng)
        noise = 0.0 if rng.uniform() < self.clean_probability else rng.uniform(*self.noise_mm)
        drawn: dict[str, Any] = {"kind": kind, "noise": float(noise)}
        if kind == "grid":
            drawn["spacing"] = float(rng.choice(self.grid_spacing_mm))
        elif kind == "slices":
            drawn["spacing"] = float(rng.choice(self.slice_spacing_mm))
            drawn["axis"] = _choice(self.slice_axes, rng)
        return drawn


def _choice(table: dict[str, float], rng: np.random.Generator) -> str:
    names = sorted(table)
    p = np.array([table[n] for n in names], dtype=np.float64)
    return str(names[int(rng.choice(len(names), p=p / p.sum()))])


@dataclass(frozen=True)
class Imaged:
    """One window as observed: the observation (with its rest positions), the query map of
    every particle, and whether the tracked points are particles (False for grid nodes)."""

    observation: Observation
    query: QueryMap
    drawn: dict[str, Any]


@dataclass
class _Structure:
    rest: Array  # (M, 3) the tracked points at rest
    particles: NDArray[np.int64] | None  # which particles they are (None: grid nodes)
    weights: Any  # the grid's kernel weights (None otherwise)
    query: QueryMap


class Imager:
    """Draws and applies observation models to windows, keeping each store's structures."""

    def __init__(self, augmentation: ImagingAugmentation) -> None:
        self.augmentation = augmentation
        self._structures: dict[tuple[Any, ...], _Structure] = {}

    def __getstate__(self) -> dict[str, Any]:
        return {"augmentation": self.augmentation, "_structures": {}}

    def observe(
        self,
        store: int,
        rest: NDArray[np.floating],
        positions: NDArray[np.floating],
        times: NDArray[np.floating] | None,
        rng: np.random.Generator,
    ) -> Imaged:
        """Window ``positions`` (W, N, 3) mm of store ``store`` (its particles at rest ``rest``)
        through a model drawn with ``rng``."""
        drawn = self.augmentation.draw(rng)
        kind = drawn["kind"]
        key = (store, kind, drawn.get("spacing"), drawn.get("axis"))
        structure = self._structures.get(key)
        if structure is None:
            structure = _structure(np.asarray(rest, dtype=np.float64), drawn)
            self._structures[key] = structure
        x = np.asarray(positions, dtype=np.float64)
        x0 = np.asarray(rest, dtype=np.float64)
        flat = None
        if kind == "grid":
            tracked = structure.rest[None] + imaging.kernel_mean(structure.weights, x - x0[None])
        elif kind == "slices":
            a = "xyz".index(drawn["axis"])
            flat = a
            chosen = structure.particles
            tracked = structure.rest[None] + imaging.in_plane(x[:, chosen] - x0[chosen][None], a)
        elif kind == "walls":
            tracked = x[:, structure.particles]
        else:
            tracked = x
        tracked = imaging.add_noise(tracked, drawn["noise"], rng, flat=flat)
        seen = Observation(tracked, times, reference=structure.rest)
        return Imaged(seen, structure.query, drawn)


def _structure(rest: Array, drawn: dict[str, Any]) -> _Structure:
    kind = drawn["kind"]
    weights = None
    particles: NDArray[np.int64] | None
    if kind == "grid":
        spacing = drawn["spacing"]
        nodes, weights, _ = imaging.grid_nodes(rest, spacing, spacing / 2)
        tracked, particles = nodes, None
    elif kind == "walls":
        particles = imaging.surface_points(rest)
        tracked = rest[particles]
    elif kind == "slices":
        particles, _, _ = imaging.slice_members(rest, drawn["spacing"], None, drawn["axis"])
        tracked = rest[particles]
    else:
        particles = np.arange(len(rest), dtype=np.int64)
        tracked = rest
    return _Structure(
        tracked, particles, weights, QueryMap.build(rest, tracked, check_outside=False)
    )

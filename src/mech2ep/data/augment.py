"""On-the-fly geometric augmentation of samples, alike for input and target (paper, Training Data).

The paper augments by "rotating, scaling, cropping, subsampling the data (lowering the
resolution), and adding (Gaussian) noise to the positions or displacement vectors", applied
"equally ... to the vector-valued input data and the scalar-valued target data". It gives no
ranges; the defaults below are ours (``docs/samples.md``).

Transforms run in a fixed order — crop, subsample, scale, rotate, noise — on one sample: points
(N, 3) in mm, displacements (N, K, 3) in mm and a per-point target (N,). Points removed by crop or
subsampling leave input and target together; rotation and scaling act on positions and on every
displacement vector; the target (a scalar per point) follows its points. Randomness comes only
from the ``numpy.random.Generator`` passed in, so the same generator state gives the same result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError

__all__ = [
    "TRAINING_DEFAULT",
    "Augmentation",
    "Augmented",
    "apply_augmentation",
    "random_rotation",
]

Array = NDArray[np.float64]

#: What ``mech2ep train`` passes to :class:`Augmentation` unless told otherwise: every transform
#: but rotation. Measured (docs/learning.md, ablations): random rotation alone cost 0.03-0.05 MAE
#: at 3,000 samples while every simulated heart comes in its template's orientation; scale,
#: crop, subsampling and noise alone cost nothing measurable (docs/decisions.md).
TRAINING_DEFAULT: dict[str, Any] = {"rotation": False}


@dataclass(frozen=True)
class Augmentation:
    """Which transforms to apply and their ranges; every one can be switched off.

    Parameters
    ----------
    rotation : rotate by a uniform random rotation in SO(3) about the points' centroid
    scale : (low, high) of a uniform isotropic scale factor about the centroid, applied to
        positions and displacements together; ``None`` disables
    crop : ``"half-space"`` (keep the points on one side of a random plane), ``"box"`` (keep the
        points inside a random axis-aligned box around a random point) or ``None``
    crop_probability : probability that a sample is cropped at all
    crop_min_fraction : the smallest fraction of the points a crop keeps; the kept fraction is
        uniform in [crop_min_fraction, 1]
    subsample : ``"random"`` (keep a random fraction of the points), ``"voxel"`` (keep one
        random point per cell of a randomly offset voxel grid: a coarser resolution) or ``None``
    subsample_fraction : (low, high) of the uniform kept fraction for ``"random"``
    voxel_mm : (low, high) of the uniform voxel edge for ``"voxel"``, mm
    subsample_probability : probability that a sample is subsampled at all (below 1, training
        sees both the full and the coarser point cloud: docs/generalisation.md, section 1)
    noise_positions_mm : σ of Gaussian noise added to every position, mm (0 disables)
    noise_displacements_mm : σ of Gaussian noise added to every displacement component, mm
        (0 disables)
    """

    rotation: bool = True
    scale: tuple[float, float] | None = (0.9, 1.1)
    crop: Literal["half-space", "box"] | None = "half-space"
    crop_probability: float = 0.5
    crop_min_fraction: float = 0.5
    subsample: Literal["random", "voxel"] | None = "random"
    subsample_fraction: tuple[float, float] = (0.5, 1.0)
    voxel_mm: tuple[float, float] = (2.0, 4.0)
    subsample_probability: float = 1.0
    noise_positions_mm: float = 0.1
    noise_displacements_mm: float = 0.02

    def __post_init__(self) -> None:
        if self.scale is not None and not 0 < self.scale[0] <= self.scale[1]:
            raise Mech2epError(f"augmentation scale {self.scale}: need 0 < low <= high")
        if self.crop not in (None, "half-space", "box"):
            raise Mech2epError(f"augmentation crop {self.crop!r}: use 'half-space', 'box' or None")
        if not 0 <= self.crop_probability <= 1:
            raise Mech2epError(f"crop_probability {self.crop_probability}: need 0..1")
        if not 0 < self.crop_min_fraction <= 1:
            raise Mech2epError(f"crop_min_fraction {self.crop_min_fraction}: need 0 < f <= 1")
        if self.subsample not in (None, "random", "voxel"):
            raise Mech2epError(
                f"augmentation subsample {self.subsample!r}: use 'random', 'voxel' or None"
            )
        low, high = self.subsample_fraction
        if not 0 < low <= high <= 1:
            raise Mech2epError(f"subsample_fraction {self.subsample_fraction}: need 0 < lo<=hi<=1")
        if not 0 <= self.subsample_probability <= 1:
            raise Mech2epError(f"subsample_probability {self.subsample_probability}: need 0..1")
        if not 0 < self.voxel_mm[0] <= self.voxel_mm[1]:
            raise Mech2epError(f"voxel_mm {self.voxel_mm}: need 0 < low <= high")
        if self.noise_positions_mm < 0 or self.noise_displacements_mm < 0:
            raise Mech2epError("augmentation noise σ must be >= 0 mm")

    @classmethod
    def none(cls) -> Augmentation:
        """Every transform off (the identity)."""
        return cls(
            rotation=False,
            scale=None,
            crop=None,
            subsample=None,
            noise_positions_mm=0.0,
            noise_displacements_mm=0.0,
        )


@dataclass(frozen=True)
class Augmented:
    """One augmented sample.

    Attributes
    ----------
    points : (M, 3) positions, mm
    displacements : (M, K, 3) displacement vectors, mm
    target : (M,) per-point target
    index : (M,) int64 index of each kept point in the input (crop and subsampling remove points)
    rotation : (3, 3) the rotation applied (identity when off)
    scale : the scale factor applied (1 when off)
    """

    points: Array
    displacements: Array
    target: NDArray[np.float32]
    index: NDArray[np.int64]
    rotation: Array
    scale: float


def random_rotation(rng: np.random.Generator) -> Array:
    """A (3, 3) rotation matrix drawn uniformly from SO(3) (Haar measure).

    A normalised 4-vector of standard normals is a uniform unit quaternion (Shoemake 1992,
    "Uniform random rotations", Graphics Gems III), and unit quaternions cover SO(3) uniformly.
    """
    q = rng.standard_normal(4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _unit_vector(rng: np.random.Generator) -> Array:
    v = rng.standard_normal(3)
    return np.asarray(v / np.linalg.norm(v))


def _crop(
    kind: str, points: Array, min_fraction: float, rng: np.random.Generator
) -> NDArray[np.int64]:
    """Indices of the points a random crop keeps: ceil(f·N) of them, f ~ U(min_fraction, 1)."""
    n = len(points)
    keep = max(1, min(n, math.ceil(rng.uniform(min_fraction, 1.0) * n)))
    if kind == "half-space":
        # Keep the points behind a plane of random normal, placed to hold exactly `keep`.
        distance = points @ _unit_vector(rng)
    else:
        # An axis-aligned box of random aspect around a random point, grown until it holds
        # `keep` points: rank by the scaled Chebyshev distance to the centre.
        centre = points[rng.integers(n)]
        aspect = rng.uniform(0.5, 1.0, size=3)
        distance = np.max(np.abs(points - centre) / aspect, axis=1)
    return np.sort(np.argsort(distance, kind="stable")[:keep]).astype(np.int64)


def _subsample(config: Augmentation, points: Array, rng: np.random.Generator) -> NDArray[np.int64]:
    """Indices of the points a random or voxel-grid subsampling keeps (sorted)."""
    n = len(points)
    if config.subsample == "random":
        keep = max(1, round(rng.uniform(*config.subsample_fraction) * n))
        return np.sort(rng.choice(n, size=keep, replace=False)).astype(np.int64)
    voxel = rng.uniform(*config.voxel_mm)
    offset = rng.uniform(0.0, voxel, size=3)
    cells = np.floor((points - points.min(axis=0) + offset) / voxel).astype(np.int64)
    key = np.ravel_multi_index(cells.T, tuple(cells.max(axis=0) + 1))
    order = rng.permutation(n)  # one random representative per occupied cell
    _, first = np.unique(key[order], return_index=True)
    return np.sort(order[first]).astype(np.int64)


def apply_augmentation(
    config: Augmentation,
    points: NDArray[np.floating],
    displacements: NDArray[np.floating],
    target: NDArray[np.floating],
    rng: np.random.Generator,
) -> Augmented:
    """Augment one sample (crop, subsample, scale, rotate, noise) with the generator ``rng``.

    Parameters
    ----------
    config : which transforms, with their ranges
    points : (N, 3) positions, mm
    displacements : (N, K, 3) displacement vectors, mm
    target : (N,) per-point target (unchanged in value; follows its points)
    rng : the only source of randomness

    Returns
    -------
    Augmented
        with float64 points and displacements and the kept points' indices
    """
    x = np.asarray(points, dtype=np.float64)
    d = np.asarray(displacements, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or d.shape[:1] != x.shape[:1] or d.shape[-1] != 3:
        raise ValueError(f"points {x.shape} and displacements {d.shape} do not match (N,3)/(N,K,3)")
    index = np.arange(len(x), dtype=np.int64)
    if config.crop is not None and rng.uniform() < config.crop_probability:
        index = index[_crop(config.crop, x[index], config.crop_min_fraction, rng)]
    # no draw at probability 1: a config from before the probability keeps its random stream
    if config.subsample is not None and (
        config.subsample_probability >= 1 or rng.uniform() < config.subsample_probability
    ):
        index = index[_subsample(config, x[index], rng)]
    x, d = x[index], d[index]
    centre = x.mean(axis=0)
    factor = 1.0
    if config.scale is not None:
        factor = float(rng.uniform(*config.scale))
        x = centre + factor * (x - centre)
        d = factor * d
    rotation = np.eye(3)
    if config.rotation:
        rotation = random_rotation(rng)
        x = centre + (x - centre) @ rotation.T
        d = d @ rotation.T
    if config.noise_positions_mm > 0:
        x = x + rng.normal(0.0, config.noise_positions_mm, size=x.shape)
    if config.noise_displacements_mm > 0:
        d = d + rng.normal(0.0, config.noise_displacements_mm, size=d.shape)
    return Augmented(
        points=x,
        displacements=d,
        target=np.asarray(target, dtype=np.float32)[index],
        index=index,
        rotation=rotation,
        scale=factor,
    )

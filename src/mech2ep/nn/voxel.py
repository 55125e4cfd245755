"""Points → sparse voxels (an ocnn octree) and voxel predictions → points.

Each sample is centred on its bounding-box centre and quantised on a grid of cubic voxels of
``voxel_size`` mm (the paper quantised at 1 particle spacing). A voxel holding points becomes
one non-empty leaf of an octree whose depth is just large enough for the largest sample of the
batch; its features are the mean of its points' features. The network runs on the non-empty
leaves only (as MinkowskiEngine does), and its per-voxel output is copied back to every point of
the voxel, so the output has one value per input point, in input order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from ocnn.octree import Octree, Points

from mech2ep.errors import Mech2epError

__all__ = ["LEVELS_BELOW", "Voxels", "depth_for", "voxelise"]

# Octree levels the network needs below the leaves (one per downsampling), plus ocnn's two full
# top levels.
LEVELS_BELOW = 3
_FULL_DEPTH = 2
MAX_DEPTH = 12  # ocnn's 64-bit keys hold 16 levels; 4096³ voxels is far beyond any heart


@dataclass(frozen=True)
class Voxels:
    """A batch of voxelised point clouds.

    Attributes
    ----------
    octree : the ocnn octree of the batch (neighbours built)
    depth : leaf depth; the grid is ``2**depth`` voxels a side
    features : (V, F) mean feature of each non-empty leaf, in ocnn's leaf order
    point_voxel : (ΣN,) int64 leaf of each input point
    voxel_size : mm
    """

    octree: Octree
    depth: int
    features: torch.Tensor
    point_voxel: torch.Tensor
    voxel_size: float

    @property
    def count(self) -> int:
        """Number of non-empty voxels."""
        return int(self.features.shape[0])

    def to_points(self, voxel_values: torch.Tensor) -> torch.Tensor:
        """Per-voxel values (V, …) → per-point values (ΣN, …) in input point order."""
        return voxel_values[self.point_voxel]


def depth_for(extent_mm: float, voxel_size: float) -> int:
    """Smallest octree depth whose grid (``voxel_size · 2**depth``) holds ``extent_mm`` with a
    voxel of margin on each side, and at least the network's levels."""
    voxels = extent_mm / voxel_size + 2.0
    depth = max(math.ceil(math.log2(max(voxels, 1.0))), _FULL_DEPTH + LEVELS_BELOW)
    if depth > MAX_DEPTH:
        raise Mech2epError(
            f"a sample of {extent_mm:.4g} mm needs {voxels:.0f} voxels of {voxel_size:g} mm a "
            f"side (more than 2^{MAX_DEPTH}); are the positions in mm?"
        )
    return depth


def voxelise(
    points: torch.Tensor,
    features: torch.Tensor,
    batch: torch.Tensor,
    batch_size: int,
    voxel_size: float,
) -> Voxels:
    """Quantise a batch of point clouds into one octree.

    Parameters
    ----------
    points : (ΣN, 3) positions, mm
    features : (ΣN, F) per-point features
    batch : (ΣN,) int64 sample of each point, 0…batch_size−1 (every sample non-empty)
    batch_size : number of samples
    voxel_size : voxel edge, mm
    """
    if voxel_size <= 0 or not math.isfinite(voxel_size):
        raise Mech2epError(f"voxel size {voxel_size}: must be a positive length in mm")
    if points.ndim != 2 or points.shape[1] != 3:
        raise Mech2epError(f"points of shape {tuple(points.shape)}: need (N, 3)")
    if len(features) != len(points) or len(batch) != len(points):
        raise Mech2epError("points, features and batch index differ in length")
    x = points.detach().to(torch.float64)
    b = batch.to(torch.int64)
    big = torch.finfo(torch.float64).max
    lo = torch.full((batch_size, 3), big, dtype=x.dtype, device=x.device)
    hi = torch.full((batch_size, 3), -big, dtype=x.dtype, device=x.device)
    lo = lo.scatter_reduce(0, b[:, None].expand(-1, 3), x, "amin")
    hi = hi.scatter_reduce(0, b[:, None].expand(-1, 3), x, "amax")
    if bool((lo > hi).any()):
        raise Mech2epError("a sample of the batch has no points")
    depth = depth_for(float((hi - lo).max()), voxel_size)
    half = voxel_size * 2.0 ** (depth - 1)
    # Voxel corners sit at the sample's centre + k·voxel_size, the same at any depth.
    centre = torch.round((lo + hi) / (2.0 * voxel_size)) * voxel_size
    unit = ((x - centre[b]) / half).to(torch.float32)
    cloud = Points(
        unit,
        features=features.to(torch.float32),
        batch_id=b[:, None],
        batch_size=batch_size,
    )
    octree = Octree(depth, full_depth=_FULL_DEPTH, batch_size=batch_size, device=points.device)
    point_voxel = octree.build_octree(cloud)
    octree.construct_all_neigh()
    return Voxels(
        octree=octree,
        depth=depth,
        features=octree.features[depth],
        point_voxel=point_voxel.to(torch.int64),
        voxel_size=float(voxel_size),
    )

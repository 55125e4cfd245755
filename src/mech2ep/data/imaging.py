"""Observation models: what an imager would record of a simulated heart's motion (issue 35).

A simulation tracks every particle in every saved frame. An imager does not. Each operator here
turns that full motion into an :class:`ImagedMotion`: fewer or other tracked points, the same
material points in every frame, at the imager's frame interval, with its noise.

* :func:`volumetric` — volumetric tracking (3-D echo speckle tracking, displacement-encoded
  MRI): the displacement on a regular grid of spacing ``h`` (mm) inside the tissue, each node's
  a Gaussian-weighted mean of the particles' displacements (kernel standard deviation
  ``smoothing`` mm, cut at 3 of them), plus independent Gaussian noise of ``noise`` mm per
  component, node and frame.
* :func:`walls` — surface tracking: the particles on the tissue's surface only (epi- and
  endocardium and the base's cut), found from the points alone (:func:`surface_points`).
* :func:`slices` — tagged or cine MRI: a stack of planes normal to ``axis`` every ``spacing``
  mm, the particles of one ``thickness`` about each plane, their in-plane displacement only
  (the through-plane component removed; the same material points in every frame).

Every operator resamples time to the imager's frame interval (``interval`` ms, linear between
saved frames; ``None`` keeps the saved frames). Units: mm, ms. Every random choice comes from
``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.data.observation import Observation
from mech2ep.errors import Mech2epError

__all__ = [
    "KINDS",
    "ImagedMotion",
    "add_noise",
    "grid_nodes",
    "in_plane",
    "kernel_mean",
    "observe",
    "resample_times",
    "slice_members",
    "slices",
    "smooth_in_time",
    "surface_points",
    "volumetric",
    "walls",
]

Array = NDArray[np.float64]

#: The observation models by name (``mech2ep export --observe KIND``).
KINDS = ("grid", "walls", "slices")
#: A point is on the surface where the centroid of its neighbours within
#: ``SURFACE_RADIUS`` spacings is more than ``SURFACE_OFFSET`` spacings away from it: 0 inside
#: a lattice (neighbours all round), 5/13 ≈ 0.38 on a lattice's flat face, more at edges.
SURFACE_RADIUS = 1.5
SURFACE_OFFSET = 0.25
#: The Gaussian kernel is cut at this many standard deviations.
KERNEL_CUTOFF = 3.0


@dataclass(frozen=True)
class ImagedMotion:
    """What an observation model recorded.

    Attributes
    ----------
    observation : the tracked points' positions (T, M, 3) mm and the frame times (T,) ms
    reference : (M, 3) the tracked points at rest, mm (grid nodes; the chosen particles)
    particles : (M,) for walls and slices the store's particle index of each point; None for
        grid nodes (which are not particles)
    kind : ``grid``, ``walls`` or ``slices``
    parameters : the operator's parameters (spacing, smoothing, noise, interval, seed, ...)
    """

    observation: Observation
    reference: Array
    particles: NDArray[np.int64] | None
    kind: str
    parameters: dict[str, Any] = field(default_factory=dict)

    def as_npz(self) -> dict[str, NDArray[Any]]:
        """The arrays of a motion file that ``mech2ep predict --input`` reads (positions,
        time) and what describes them (reference, particle, observation as JSON text)."""
        import json

        arrays: dict[str, NDArray[Any]] = {
            "positions": self.observation.points.astype(np.float32),
            "time": np.asarray(self.observation.times, dtype=np.float32),
            "reference": self.reference.astype(np.float32),
            "observation": np.array(json.dumps({"kind": self.kind, **self.parameters})),
        }
        if self.particles is not None:
            arrays["particle"] = self.particles.astype(np.int64)
        return arrays


def resample_times(
    positions: NDArray[np.floating], times: NDArray[np.floating], interval: float | None
) -> tuple[Array, Array]:
    """Positions (T, N, 3) at times (T,) ms → at ``times[0] + k·interval`` up to the last
    saved time, linear in time between saved frames; ``interval`` None keeps them."""
    x = np.asarray(positions, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    if interval is None:
        return x, t
    if not interval > 0:
        raise Mech2epError(f"interval {interval:g} ms: must be > 0")
    span = float(t[-1] - t[0])
    new = t[0] + interval * np.arange(math.floor(span / interval + 1e-9) + 1)
    after = np.clip(np.searchsorted(t, new, side="right"), 1, len(t) - 1)
    before = after - 1
    w = ((new - t[before]) / (t[after] - t[before]))[:, None, None]
    return (1 - w) * x[before] + w * x[after], new


def add_noise(
    x: Array, noise: float, rng: np.random.Generator, *, flat: int | None = None
) -> Array:
    """``x`` (..., 3) mm plus Gaussian noise of std ``noise`` mm per component; none along
    axis ``flat`` (the in-plane noise of a slice)."""
    if noise < 0:
        raise Mech2epError(f"noise {noise:g} mm: must be ≥ 0")
    if noise == 0:
        return x
    jitter = rng.normal(0.0, noise, size=x.shape)
    if flat is not None:
        jitter[..., flat] = 0.0
    return x + jitter


def _spacing(tree: Any) -> float:
    """The median distance between nearest points of a ``cKDTree``'s points, mm."""
    d, _ = tree.query(tree.data, k=2)
    return float(np.median(d[:, 1]))


def volumetric(
    reference: NDArray[np.floating],
    positions: NDArray[np.floating],
    times: NDArray[np.floating],
    *,
    spacing: float = 4.0,
    smoothing: float = 2.0,
    noise: float = 0.0,
    interval: float | None = None,
    seed: int = 0,
) -> ImagedMotion:
    """Volumetric tracking (the module's first operator).

    The grid is centred on the reference's bounding box; a node is inside the tissue where a
    particle lies within half a particle-spacing diagonal (√3/2 · dp) of it. A kernel
    narrower than dp/2 is taken as dp/2: particles are dp apart, and a narrower one would
    weigh a single particle.
    """
    x0 = np.asarray(reference, dtype=np.float64)
    nodes, weights, sigma = grid_nodes(x0, spacing, smoothing)
    x, t = resample_times(positions, times, interval)
    u = x - x0[None]
    points = add_noise(nodes[None] + kernel_mean(weights, u), noise, np.random.default_rng(seed))
    parameters = {"spacing_mm": spacing, "smoothing_mm": smoothing, "kernel_sigma_mm": sigma,
                  "noise_mm": noise, "interval_ms": interval, "seed": seed}  # fmt: skip
    return ImagedMotion(Observation(points, t), nodes, None, "grid", parameters)


def grid_nodes(
    reference: NDArray[np.floating], spacing: float, smoothing: float
) -> tuple[Array, Any, float]:
    """The grid of :func:`volumetric` for particles at rest ``reference`` (N, 3) mm: its nodes
    inside the tissue (M, 3) mm, the (M, N) sparse row-normalised kernel weights and the
    kernel's standard deviation used, mm (at least dp/2)."""
    from scipy.spatial import cKDTree

    x0 = np.asarray(reference, dtype=np.float64)
    if not spacing > 0:
        raise Mech2epError(f"spacing {spacing:g} mm: must be > 0")
    if smoothing < 0:
        raise Mech2epError(f"smoothing {smoothing:g} mm: must be ≥ 0")
    tree = cKDTree(x0)
    dp = _spacing(tree)
    lo, hi = x0.min(axis=0), x0.max(axis=0)
    counts = np.floor((hi - lo) / spacing).astype(int) + 1
    start = (lo + hi) / 2 - spacing * (counts - 1) / 2
    axes = [start[i] + spacing * np.arange(counts[i]) for i in range(3)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    nearest, _ = tree.query(nodes)
    nodes = nodes[nearest <= math.sqrt(3) / 2 * dp + 1e-9]
    if len(nodes) == 0:
        raise Mech2epError(f"spacing {spacing:g} mm: no grid node falls inside the tissue")
    sigma = max(smoothing, dp / 2)
    return nodes, _kernel_weights(tree, x0, nodes, sigma), sigma


def kernel_mean(weights: Any, displacement: NDArray[np.floating]) -> Array:
    """The particles' displacements (T, N, 3) mm averaged at the grid's nodes by the kernel
    ``weights`` (:func:`grid_nodes`): (T, M, 3) mm."""
    return np.stack([weights @ frame for frame in np.asarray(displacement, dtype=np.float64)])


def _kernel_weights(tree: Any, x0: Array, nodes: Array, sigma: float) -> Any:
    """(M, N) sparse row-normalised Gaussian weights of the particles at each node."""
    from scipy import sparse
    from scipy.spatial import cKDTree

    near = cKDTree(nodes).sparse_distance_matrix(tree, KERNEL_CUTOFF * sigma, output_type="ndarray")
    w = np.exp(-(near["v"] ** 2) / (2 * sigma**2))
    matrix = sparse.csr_matrix((w, (near["i"], near["j"])), shape=(len(nodes), len(x0)))
    return sparse.diags(1.0 / np.asarray(matrix.sum(axis=1)).ravel()) @ matrix


def surface_points(reference: NDArray[np.floating]) -> NDArray[np.int64]:
    """The indices of the points on the surface of a filled point cloud (module constants)."""
    from scipy.spatial import cKDTree

    x0 = np.asarray(reference, dtype=np.float64)
    tree = cKDTree(x0)
    dp = _spacing(tree)
    pairs = tree.query_pairs(SURFACE_RADIUS * dp, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    step = x0[j] - x0[i]
    total = np.zeros_like(x0)
    np.add.at(total, i, step)
    np.add.at(total, j, -step)
    count = np.bincount(pairs.ravel(), minlength=len(x0))
    offset = np.full(len(x0), np.inf)
    has = count > 0
    offset[has] = np.linalg.norm(total[has] / count[has, None], axis=1)
    return np.flatnonzero(offset > SURFACE_OFFSET * dp)


def walls(
    reference: NDArray[np.floating],
    positions: NDArray[np.floating],
    times: NDArray[np.floating],
    *,
    noise: float = 0.0,
    interval: float | None = None,
    seed: int = 0,
) -> ImagedMotion:
    """Surface tracking: the surface particles' motion only (the module's second operator)."""
    keep = surface_points(reference)
    x, t = resample_times(np.asarray(positions)[:, keep], times, interval)
    points = add_noise(x, noise, np.random.default_rng(seed))
    parameters = {"noise_mm": noise, "interval_ms": interval, "seed": seed}
    x0 = np.asarray(reference, dtype=np.float64)[keep]
    return ImagedMotion(Observation(points, t), x0, keep, "walls", parameters)


def slice_members(
    reference: NDArray[np.floating], spacing: float, thickness: float | None, axis: str
) -> tuple[NDArray[np.int64], Array, float]:
    """The planes of :func:`slices` for particles at rest ``reference`` (N, 3) mm: the indices
    of the particles in a plane, the planes' offsets along ``axis`` (mm) and the thickness
    used (mm; default the particle spacing)."""
    if axis not in ("x", "y", "z"):
        raise Mech2epError(f"axis {axis!r}: choose x, y or z")
    if not spacing > 0:
        raise Mech2epError(f"spacing {spacing:g} mm: must be > 0")
    from scipy.spatial import cKDTree

    x0 = np.asarray(reference, dtype=np.float64)
    depth = _spacing(cKDTree(x0)) if thickness is None else thickness
    if not depth > 0:
        raise Mech2epError(f"thickness {thickness:g} mm: must be > 0")
    a = "xyz".index(axis)
    lo, hi = x0[:, a].min(), x0[:, a].max()
    count = math.floor((hi - lo) / spacing) + 1
    planes = (lo + hi) / 2 + spacing * (np.arange(count) - (count - 1) / 2)
    signed = x0[:, a, None] - planes[None]
    nearest = signed[np.arange(len(x0)), np.abs(signed).argmin(axis=1)]
    keep = np.flatnonzero((-depth / 2 <= nearest + 1e-9) & (nearest < depth / 2 - 1e-9))
    if len(keep) == 0:
        raise Mech2epError(f"slices every {spacing} mm of {depth} mm: no particle in a plane")
    return keep, planes, depth


def in_plane(displacement: NDArray[np.floating], axis: int) -> Array:
    """Displacements (..., 3) mm with the component along ``axis`` (0, 1, 2) removed."""
    moved = np.array(displacement, dtype=np.float64)
    moved[..., axis] = 0.0
    return moved


def slices(
    reference: NDArray[np.floating],
    positions: NDArray[np.floating],
    times: NDArray[np.floating],
    *,
    spacing: float = 8.0,
    thickness: float | None = None,
    axis: str = "z",
    noise: float = 0.0,
    interval: float | None = None,
    seed: int = 0,
) -> ImagedMotion:
    """A stack of planes, in-plane motion only (the module's third operator).

    Planes normal to ``axis`` (x, y or z: z is a simulated heart's long axis, so z gives
    short-axis slices) every ``spacing`` mm, centred on the reference's extent along it; a
    particle belongs to a plane when its offset from it is in [−thickness/2, thickness/2)
    (default thickness: the particle spacing, so exactly one layer of a lattice). Noise is
    added in-plane only.
    """
    x0 = np.asarray(reference, dtype=np.float64)
    keep, planes, depth = slice_members(x0, spacing, thickness, axis)
    a = "xyz".index(axis)
    x, t = resample_times(np.asarray(positions)[:, keep], times, interval)
    rest = x0[keep]
    moved = add_noise(in_plane(x - rest[None], a), noise, np.random.default_rng(seed), flat=a)
    parameters = {"spacing_mm": spacing, "thickness_mm": depth, "axis": axis,
                  "planes_mm": np.round(planes, 6).tolist(), "noise_mm": noise,
                  "interval_ms": interval, "seed": seed}  # fmt: skip
    return ImagedMotion(Observation(rest[None] + moved, t), rest, keep, "slices", parameters)


def smooth_in_time(imaged: ImagedMotion, frames: float) -> ImagedMotion:
    """The tracked positions smoothed along time by a Gaussian of std ``frames`` frames (the
    ends held at their values): a denoiser one can apply offline before prediction. It uses
    later frames too, so it is not causal."""
    from scipy.ndimage import gaussian_filter1d

    if not frames > 0:
        raise Mech2epError(f"temporal smoothing {frames:g} frames: must be > 0")
    seen = imaged.observation
    points = gaussian_filter1d(np.asarray(seen.points, dtype=np.float64), frames, axis=0,
                               mode="nearest")  # fmt: skip
    parameters = {**imaged.parameters, "time_smoothing_frames": frames}
    observation = Observation(points, seen.times, seen.mask, seen.query)
    return ImagedMotion(observation, imaged.reference, imaged.particles, imaged.kind, parameters)


def observe(store: Any, kind: str, **parameters: Any) -> ImagedMotion:
    """A simulation store (with mechanics) seen by the observation model ``kind``."""
    if kind not in KINDS:
        raise Mech2epError(f"observation {kind!r}: choose one of {', '.join(KINDS)}")
    if not store.has_positions:
        raise Mech2epError(
            f"{store.where}: the store has no deformed positions (a run without mechanics); "
            "an observation needs motion"
        )
    operator = {"grid": volumetric, "walls": walls, "slices": slices}[kind]
    reference = store.reference("positions")
    return operator(reference, store.positions(), np.asarray(store.time), **parameters)

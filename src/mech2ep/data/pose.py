"""Pose: the rigid transform that brings a heart's points into the training frame.

Every simulated heart the network learnt from lies in its template's frame
(:mod:`mech2ep.geometry.templates`): long axis z, apex at negative z, the base at the top, the
LV axis at x = y = 0, the RV toward +x. Motion from imaging comes in the scanner's
coordinates. :func:`estimate_pose` finds, from the points of one frame, the transform
``x ↦ R x + t`` (R a rotation, det +1, never a mirror; t in mm) that takes them there, by
registering them to the reference heart (template 1) as a shape:

1. the points are centred and scaled to the template's RMS radius (the scale only serves the
   match: the transform applied is rigid, the heart keeps its size in mm);
2. the fit of a pose is the mean of τ·softplus(d/τ) over the points, d the signed distance
   (mm, negative inside) to the template's myocardium and τ = :data:`SOFTNESS_MM`: points
   inside the wall cost little, the deeper the less, points outside cost their distance; a
   volume of particles and a surface of vertices (epi- and endocardium, base) both fit best
   where they lie in the template's wall;
3. :data:`CANDIDATES` orientations (long axis on a Fibonacci sphere × turns about it) are
   scored, the best few refined (rotation and translation, L-BFGS-B);
4. the evidence: the fit of the best pose turned over (apex ↔ base) and turned half-way about
   its long axis (RV ↔ LV side), each with its translation re-fitted, over the best
   (``apex_base_ratio``, ``rv_side_ratio``; 1: indistinguishable).

Where the evidence is weak — either ratio below :data:`MIN_RATIO` (a ball, a plain ellipsoid,
a cylinder), or the best fit above :data:`MAX_FIT_MM` — the pose is ``ambiguous``, and
:func:`align_points` keeps the points as they are (identity) with a warning. An estimate
within :data:`SNAP_DEG` of the identity is taken as the identity as well: such motion is
already in the training frame, and the residual is the shape variation (free-form deformed
hearts, measured up to 12°) that the network saw in training.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from mech2ep.data.observation import Observation
from mech2ep.errors import Mech2epError

__all__ = [
    "ALIGN_MODES",
    "Pose",
    "align_points",
    "check_align",
    "estimate_pose",
    "identity",
    "rotation_angle_deg",
]

Array = NDArray[np.float64]

#: ``predict --align``: estimate the pose and bring the motion into the training frame, or not.
ALIGN_MODES = ("auto", "none")
#: The heart the points are registered to (template number; 1: the reference heart).
REFERENCE_TEMPLATE = 1
#: τ of the fit's softplus, mm.
SOFTNESS_MM = 2.0
#: Orientations scored before refinement: long-axis directions × turns about each.
AXIS_DIRECTIONS = 60
TURNS = 12
CANDIDATES = AXIS_DIRECTIONS * TURNS
#: How many of the best candidates are refined.
REFINED = 3
#: The alternatives (apex ↔ base, RV ↔ LV side) must fit this many times worse than the best.
MIN_RATIO = 1.15
#: A best fit above this (mm) is no bi-ventricular heart's (hearts: 0.6–2.2 mm, module steps).
MAX_FIT_MM = 3.5
#: An estimate this close to the identity is taken as the identity (the training frame), °.
SNAP_DEG = 15.0
#: At most this many points enter the fit (an even stride through them), and the scoring of
#: the candidates.
MAX_POINTS = 1000
SCORED_POINTS = 300


@dataclass(frozen=True)
class Pose:
    """A rigid transform into the training frame, ``x ↦ rotation @ x + translation`` (mm), and
    the evidence it was estimated from.

    Attributes
    ----------
    rotation : (3, 3) proper rotation (det +1)
    translation : (3,) mm
    method : ``"template-fit"`` (estimated) or ``"identity"`` (points kept as given)
    ambiguous : the shape gave too little evidence to apply the estimate
    fit_mm : mean fit cost of the best pose, mm (the module's step 2; about 0.3–0.6 for a
        bi-ventricular heart, larger for a shape unlike one)
    apex_base_ratio : the best fit with apex and base swapped over the best (the long axis'
        sign evidence); nan where not estimated
    rv_side_ratio : the best fit turned half-way about the long axis over the best (the RV
        side's evidence)
    angle_deg : the estimate's rotation angle from the identity, °
    warnings : why the estimate was not applied, or what looked odd
    """

    rotation: Array
    translation: Array
    method: str = "template-fit"
    ambiguous: bool = False
    fit_mm: float = math.nan
    apex_base_ratio: float = math.nan
    rv_side_ratio: float = math.nan
    angle_deg: float = 0.0
    warnings: tuple[str, ...] = field(default=())

    @property
    def is_identity(self) -> bool:
        """Whether it leaves the points exactly as they are."""
        return bool(np.array_equal(self.rotation, np.eye(3)) and not self.translation.any())

    def apply(self, points: NDArray[np.floating]) -> Array:
        """Positions (..., 3), mm → the training frame, mm (float64)."""
        return np.asarray(points, dtype=np.float64) @ self.rotation.T + self.translation

    def apply_vectors(self, vectors: NDArray[np.floating]) -> Array:
        """Displacements (..., 3), mm → the training frame (rotated, not translated)."""
        return np.asarray(vectors, dtype=np.float64) @ self.rotation.T

    def apply_observation(self, observation: Observation) -> Observation:
        """An observation with every frame's points in the training frame (times, mask and
        query kept; the query points and the rest positions transformed too); the identity
        returns it unchanged."""
        if self.is_identity:
            return observation
        query = None if observation.query is None else self.apply(observation.query)
        return Observation(
            self.apply(observation.points),
            observation.times,
            observation.mask,
            query,
            self.apply(observation.rest),
        )

    def inverse(self, points: NDArray[np.floating]) -> Array:
        """Positions in the training frame (..., 3), mm → the input's frame."""
        return (np.asarray(points, dtype=np.float64) - self.translation) @ self.rotation

    def as_attrs(self, mode: str = "auto") -> dict[str, Any]:
        """JSON for a store's attributes (``alignment``)."""
        return {
            "mode": mode,
            "method": self.method,
            "applied": not self.is_identity,
            "rotation": np.round(self.rotation, 9).tolist(),
            "translation_mm": np.round(self.translation, 6).tolist(),
            "estimated_angle_deg": round(self.angle_deg, 3),
            "ambiguous": self.ambiguous,
            "fit_mm": _rounded(self.fit_mm),
            "long_axis_sign_evidence": _rounded(self.apex_base_ratio),
            "rv_side_evidence": _rounded(self.rv_side_ratio),
            "warnings": list(self.warnings),
        }


def identity(**evidence: Any) -> Pose:
    """The transform that keeps points as they are (with any evidence given)."""
    return Pose(np.eye(3), np.zeros(3), method="identity", **evidence)


def check_align(mode: str, what: str = "--align") -> Literal["auto", "none"]:
    """``mode`` if it is one of :data:`ALIGN_MODES`, else a one-line :class:`Mech2epError`
    naming ``what``."""
    if mode == "auto":
        return "auto"
    if mode == "none":
        return "none"
    raise Mech2epError(f"{what} {mode!s}: choose auto or none")


def rotation_angle_deg(rotation: NDArray[np.floating]) -> float:
    """The angle of a rotation matrix about its axis, °."""
    c = (float(np.trace(rotation)) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def estimate_pose(points: NDArray[np.floating]) -> Pose:
    """The rigid transform taking a heart's points (N, 3), mm, into the training frame (the
    module's steps 1–4); ``ambiguous`` where the shape gives too little evidence, the
    transform then still the best guess (:func:`align_points` applies it only when clear)."""
    from scipy.spatial.transform import Rotation

    x = np.asarray(points, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or len(x) < 10 or not np.isfinite(x).all():
        raise Mech2epError(f"points of shape {x.shape}: need (N ≥ 10, 3) finite positions, mm")
    x = x[:: max(1, len(x) // MAX_POINTS)]
    centroid = x.mean(axis=0)
    rms = float(np.sqrt(((x - centroid) ** 2).sum(axis=1).mean()))
    if rms == 0.0:
        raise Mech2epError("all points coincide: no pose to estimate")
    t_centroid, t_rms = _reference_moments()
    scale = t_rms / rms
    z = scale * (x - centroid)  # centred, at the template's size

    def cost(rotation: Array, shift: Array, points: Array = z) -> float:
        return _fit(points @ rotation.T + t_centroid + shift)

    starts = _candidates()
    few = z[:: max(1, len(z) // SCORED_POINTS)]
    scores = np.array([cost(r, np.zeros(3), few) for r in starts])
    refined = [_refine(cost, starts[i]) for i in np.argsort(scores)[:REFINED]]
    best_rotation, best_shift, best = min(refined, key=lambda fit: fit[2])
    flip_apex = Rotation.from_euler("x", 180, degrees=True).as_matrix() @ best_rotation
    flip_side = Rotation.from_euler("z", 180, degrees=True).as_matrix() @ best_rotation
    apex_ratio = _refine(cost, flip_apex, turn=False)[2] / best
    side_ratio = _refine(cost, flip_side, turn=False)[2] / best
    warnings = []
    if best > MAX_FIT_MM:
        warnings.append(
            f"the points fit the reference heart poorly ({best:.2f} mm > {MAX_FIT_MM} mm): "
            "not a bi-ventricular heart?"
        )
    if apex_ratio < MIN_RATIO:
        warnings.append(
            f"apex and base fit alike (ratio {apex_ratio:.2f} < {MIN_RATIO}): not a "
            "bi-ventricular heart?"
        )
    if side_ratio < MIN_RATIO:
        warnings.append(
            f"the RV side and its opposite fit alike (ratio {side_ratio:.2f} < {MIN_RATIO}): "
            "the turn about the long axis is a guess"
        )
    translation = (t_centroid + best_shift) / scale - best_rotation @ centroid
    return Pose(
        best_rotation,
        translation,
        ambiguous=bool(warnings),
        fit_mm=best,
        apex_base_ratio=apex_ratio,
        rv_side_ratio=side_ratio,
        angle_deg=rotation_angle_deg(best_rotation),
        warnings=tuple(warnings),
    )


def align_points(points: NDArray[np.floating], mode: str = "auto") -> Pose:
    """The transform prediction applies to motion whose first frame is ``points`` (N, 3), mm:
    with ``mode`` ``"none"`` the identity; with ``"auto"`` the estimate
    (:func:`estimate_pose`), except the identity where it is ambiguous or within
    :data:`SNAP_DEG` of the identity (its evidence and warnings kept)."""
    if check_align(mode, "align") == "none":
        return identity()
    pose = estimate_pose(points)
    evidence: dict[str, Any] = {
        "fit_mm": pose.fit_mm,
        "apex_base_ratio": pose.apex_base_ratio,
        "rv_side_ratio": pose.rv_side_ratio,
        "angle_deg": pose.angle_deg,
    }
    if pose.ambiguous:
        kept = (*pose.warnings, "kept the input's orientation (identity)")
        return identity(ambiguous=True, warnings=kept, **evidence)
    if pose.angle_deg < SNAP_DEG:
        return identity(**evidence)
    return pose


@lru_cache(maxsize=1)
def _reference() -> Any:
    """The reference template (its signed distance is the fit's)."""
    from mech2ep.geometry.templates import get_template

    return get_template(REFERENCE_TEMPLATE)


@lru_cache(maxsize=1)
def _reference_moments() -> tuple[Array, float]:
    """Centroid (mm) and RMS radius (mm) of the reference template's myocardium (a 1.5 mm
    lattice of it)."""
    template = _reference()
    lo, hi = template.bounds(margin=1.5)
    axes = [np.arange(a, b, 1.5) for a, b in zip(lo, hi, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = grid[template.myocardium(grid) < 0]
    centroid = inside.mean(axis=0)
    return centroid, float(np.sqrt(((inside - centroid) ** 2).sum(axis=1).mean()))


def _fit(y: Array) -> float:
    """Mean τ·softplus(d/τ) of points ``y`` (M, 3) in the template's frame, mm."""
    d = _reference().myocardium(y) / SOFTNESS_MM
    return float(SOFTNESS_MM * np.logaddexp(0.0, d).mean())


@lru_cache(maxsize=1)
def _candidates() -> tuple[Array, ...]:
    """Rotations whose rows (the training frame's axes) put the long axis along each of
    :data:`AXIS_DIRECTIONS` directions, turned :data:`TURNS` times about it."""
    k = np.arange(AXIS_DIRECTIONS) + 0.5
    cz = 1.0 - 2.0 * k / AXIS_DIRECTIONS
    phi = math.pi * (1.0 + math.sqrt(5.0)) * k
    r = np.sqrt(1.0 - cz**2)
    ups = np.stack([r * np.cos(phi), r * np.sin(phi), cz], axis=1)
    out = []
    for up in ups:
        a = np.cross(up, np.eye(3)[int(np.argmin(np.abs(up)))])
        a /= np.linalg.norm(a)
        b = np.cross(up, a)
        for turn in np.arange(TURNS) * 2 * math.pi / TURNS:
            ex = math.cos(turn) * a + math.sin(turn) * b
            out.append(np.stack([ex, np.cross(up, ex), up]))
    return tuple(out)


def _refine(cost: Any, start: Array, *, turn: bool = True) -> tuple[Array, Array, float]:
    """Local minimum of ``cost(rotation, shift)`` from ``start`` (L-BFGS-B over a rotation
    vector and the shift, or with ``turn`` False the shift alone): the rotation, the shift
    (mm) and the cost."""
    from scipy.optimize import minimize
    from scipy.spatial.transform import Rotation

    def unpack(p: Array) -> tuple[Array, Array]:
        if not turn:
            return start, 10.0 * p
        return Rotation.from_rotvec(p[:3]).as_matrix() @ start, 10.0 * p[3:]

    result = minimize(
        lambda p: cost(*unpack(p)),
        np.zeros(6 if turn else 3),
        method="L-BFGS-B",
        options={"ftol": 1e-7},
    )
    rotation, shift = unpack(result.x)
    return rotation, shift, float(result.fun)


def _rounded(value: float) -> float | None:
    return None if not math.isfinite(value) else round(value, 4)

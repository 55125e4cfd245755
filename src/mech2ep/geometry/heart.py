"""The Heart: particles with volumes, regions, transmural coordinate, fibres and sheets.

:func:`make_heart` builds a unique bi-ventricular heart from a template and a seed (paper,
"Automatic Generation of Unique Ventricular Geometries"): template surface → free-form
deformation (redrawn while it folds the surface) → repair → lattice particles → Laplace
transmural coordinate → rule-based fibres. :meth:`Heart.from_surface` does the same for any
closed surface a user brings.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep import __version__
from mech2ep.errors import Mech2epError
from mech2ep.geometry import fibres as fib
from mech2ep.geometry.cavities import label_endocardium, opening_axis
from mech2ep.geometry.ffd import FreeFormDeformation
from mech2ep.geometry.labels import ENDO_FLAGS, Region, SurfaceFlag, SurfaceLabel
from mech2ep.geometry.particles import (
    Lattice,
    fill,
    has_flag,
    surface_flags,
    wall_regions,
    with_base_layer,
)
from mech2ep.geometry.surface import (
    LabelledSurface,
    connected_components,
    read_surface,
    repair,
    self_intersections,
    topology_problems,
)
from mech2ep.geometry.templates import get_template, template_surface
from mech2ep.geometry.transmural import (
    distance_coordinate,
    graph_laplacian,
    solve_laplace,
    transmural_coordinate,
)

#: Table 3 of the paper: ranges drawn uniformly for each heart.
N_DEFORM_RANGE = (8, 20)
SIGMA_DEFORM_RANGE = (0.05, 0.3)
THETA_EPI_RANGE = (-90.0, -60.0)
THETA_SPAN_RANGE = (80.0, 120.0)  # θ_endo − θ_epi

#: A deformation is rejected if det(∂x'/∂x) falls below this anywhere in the heart's box:
#: at 0 it folds space; near 0 it crushes the wall to a sliver.
MIN_JACOBIAN = 0.2
#: Particles within this many spacings of the base surface form the base layer.
BASE_DEPTH = 1.5
#: FFD box margin around the template, as a fraction of its extent per axis.
FFD_MARGIN = 0.1
#: Spacing (mm) of the interior points where the Jacobian is checked, besides every vertex.
JACOBIAN_SPACING = 3.0


@dataclass(frozen=True)
class Heart:
    """A particle heart in its reference (undeformed) configuration.

    Attributes
    ----------
    positions : (N, 3) float64, particle positions, mm
    volume : (N,) float64, particle volumes, mm³ (dp³ on the lattice)
    region : (N,) uint8, :class:`~mech2ep.geometry.labels.Region` codes
    surface : (N,) uint8, :class:`~mech2ep.geometry.labels.SurfaceFlag` bitmask
    phi : (N,) float64, transmural coordinate, 0 endocardium … 1 epicardium
    fiber : (N, 3) float64, unit fibre directions
    sheet : (N, 3) float64, unit sheet (transmural) directions, orthogonal to the fibres
    dp : particle spacing, mm
    long_axis : (3,) unit apex → base direction
    boundary : the labelled closed surface the particles fill
    info : provenance — template, seed, drawn parameters, redraws, timings, version
    """

    positions: NDArray[np.float64]
    volume: NDArray[np.float64]
    region: NDArray[np.uint8]
    surface: NDArray[np.uint8]
    phi: NDArray[np.float64]
    fiber: NDArray[np.float64]
    sheet: NDArray[np.float64]
    dp: float
    long_axis: NDArray[np.float64]
    boundary: LabelledSurface
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def n_particles(self) -> int:
        """Number of particles."""
        return len(self.positions)

    @property
    def total_volume(self) -> float:
        """Myocardial volume of the particles, mm³."""
        return float(self.volume.sum())

    def helix_angle(self) -> NDArray[np.float64]:
        """Helix angle of each fibre in its local (circumferential, longitudinal) frame, degrees."""
        e_c, e_l, _ = fib.local_frames(self.sheet, self.long_axis)
        return fib.helix_angle(self.fiber, e_c, e_l)

    def replace(self, **changes: Any) -> Heart:
        """A copy with some fields replaced."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_surface(
        cls,
        path: str | Path,
        dp: float = 2.0,
        rng: np.random.Generator | int | None = None,
        *,
        long_axis: NDArray[np.float64] | None = None,
        theta_epi: float | None = None,
        theta_endo: float | None = None,
    ) -> Heart:
        """Fill any closed surface file (STL, OBJ, PLY, VTK, VTP) with fibred particles.

        A ``label`` cell array (as in the ``heart.vtp`` written beside every heart) gives
        the surfaces; otherwise the largest of several nested closed components is the
        epicardium and the others are endocardia; a single closed surface has its
        cavity-facing faces taken as endocardium when they form cups open at the base
        (:mod:`~mech2ep.geometry.cavities`: a heart cut at the base), else gets φ and fibres
        from the distance to it (a torus). Regions are unknown unless LV and RV endocardia are
        labelled. The long axis is the mean outward normal of a labelled base, else the
        cavities' opening, else the principal axis of the particles, unless given.

        Raises
        ------
        Mech2epError
            If the file cannot be read or the surface is empty or not closed.
        """
        _check_dp(dp)
        rng = np.random.default_rng(rng)
        angles = _draw_angles(rng, theta_epi, theta_endo)
        started = time.perf_counter()
        surface = read_surface(path)
        problems = topology_problems(surface)
        if problems:
            raise Mech2epError(f"{path}: the surface is not closed ({'; '.join(problems)})")
        if not (surface.labels > 0).any():
            surface = _label_nested(surface)
            if not (surface.labels == SurfaceLabel.ENDO).any():  # one piece: find the cavities
                surface = label_endocardium(surface, dp)
        info = {"source": str(path), "seed": _seed_of(rng), **angles}
        heart = _build(surface, dp, angles, long_axis, info, {})
        return heart.replace(info={**heart.info, "seconds": _since(started)})

    @classmethod
    def from_shape(
        cls,
        name: str,
        dp: float = 2.0,
        rng: np.random.Generator | int | None = None,
        *,
        theta_epi: float | None = None,
        theta_endo: float | None = None,
    ) -> Heart:
        """Fill one of the non-heart shapes of :mod:`~mech2ep.geometry.shapes` (a teapot
        shell, a thick ring, a bent tube, or a random ``blob`` drawn from ``rng``) with fibred
        particles, labelled as a heart is: its
        ``BASE`` face held, φ from the Laplace problem between its outer and cavity faces, the
        long axis the held face's outward normal.

        Raises
        ------
        Mech2epError
            On an unknown shape name or a bad dp.
        """
        from mech2ep.geometry.shapes import RANDOM_SHAPES, shape_surface

        _check_dp(dp)
        rng = np.random.default_rng(rng)
        angles = _draw_angles(rng, theta_epi, theta_endo)
        started = time.perf_counter()
        seed = _seed_of(rng)
        shape_seed = int(rng.integers(0, 2**31 - 1))  # drawn after the angles, used by families
        surface = shape_surface(name, seed=shape_seed)
        info = {"source": f"shape {name}", "shape": name, "seed": seed, **angles}
        if name in RANDOM_SHAPES:
            info["shape_seed"] = shape_seed
        heart = _build(surface, dp, angles, None, info, {})
        return heart.replace(info={**heart.info, "seconds": _since(started)})


def make_heart(
    template: int,
    seed: int | None = 0,
    dp: float = 2.0,
    *,
    n_deform: int | None = None,
    sigma_deform: float | None = None,
    theta_epi: float | None = None,
    theta_endo: float | None = None,
    surface_spacing: float = 1.5,
    max_redraws: int = 50,
) -> Heart:
    """A unique bi-ventricular heart from a template and a seed.

    Parameters drawn from the seed (paper Table 3) unless given: N_deform ∈ [8, 20],
    σ_deform ∈ [0.05, 0.3] (normalised lattice units), θ_epi ∈ [−90°, −60°] and
    θ_endo − θ_epi ∈ [80°, 120°]. The draws happen in that order whether or not a value is
    given, so fixing one parameter leaves the others unchanged.

    Parameters
    ----------
    template : template number, 1 … 10 (``mech2ep geometry --list-templates``)
    seed : seed of the random deformation and fibre angles
    dp : particle spacing, mm (the paper's resolution is 2 mm)
    surface_spacing : vertex spacing of the remeshed surface, mm; independent of dp so a
        seed gives the same shape at every resolution
    max_redraws : how many folding deformations to redraw before giving up

    Raises
    ------
    Mech2epError
        On a bad template number or dp, or if no acceptable deformation is found.
    """
    _check_dp(dp)
    started = time.perf_counter()
    rng = np.random.default_rng(seed)
    drawn_n = int(rng.integers(N_DEFORM_RANGE[0], N_DEFORM_RANGE[1] + 1))
    drawn_sigma = float(rng.uniform(*SIGMA_DEFORM_RANGE))
    angles = _draw_angles(rng, theta_epi, theta_endo)
    n = drawn_n if n_deform is None else int(n_deform)
    sigma = drawn_sigma if sigma_deform is None else float(sigma_deform)
    if not 2 <= n <= 64:
        raise Mech2epError(f"n_deform = {n}: use 2 to 64 control points per axis (paper: 8 to 20)")
    if sigma < 0:
        raise Mech2epError(f"sigma_deform = {sigma}: must be ≥ 0 (paper: 0.05 to 0.3)")

    get_template(template)  # validates the number before the expensive work
    timings: dict[str, float] = {}
    with _timed(timings, "template"):
        base = template_surface(template, surface_spacing)
    with _timed(timings, "deform_and_repair"):
        deformed, redraws, displacement = _deform(base, n, sigma, rng, max_redraws, template)
    info = {
        "template": template,
        "seed": seed,
        "n_deform": n,
        "sigma_deform": sigma,
        **angles,
        "redraws": redraws,
        "ffd_displacement_mm": {
            "mean": round(float(displacement.mean()), 3),
            "max": round(float(displacement.max()), 3),
        },
    }
    heart = _build(deformed, dp, angles, None, info, timings)
    return heart.replace(info={**heart.info, "seconds": _since(started)})


def _deform(
    base: LabelledSurface,
    n: int,
    sigma: float,
    rng: np.random.Generator,
    max_redraws: int,
    template: int,
) -> tuple[LabelledSurface, int, NDArray[np.float64]]:
    """Randomly deform, redrawing folding deformations; returns surface, redraws, |u| per vertex.

    σ = 0 is the template itself: no FFD is drawn (an identity FFD still moves vertices by
    round-off, enough to flip MeshFix's exact intersection test on near-degenerate triangle
    pairs and reject every draw; docs/decisions.md).
    """
    if sigma == 0.0:
        return repair(base), 0, np.zeros(len(base.vertices))
    lo, hi = base.vertices.min(axis=0), base.vertices.max(axis=0)
    pad = FFD_MARGIN * (hi - lo)
    lo, hi = lo - pad, hi + pad
    # Folding matters only where the tissue is: its surface and its interior.
    interior, _ = fill(base, JACOBIAN_SPACING)
    probes = np.vstack([base.vertices, interior.positions])
    for attempt in range(max_redraws + 1):
        ffd = FreeFormDeformation.random(lo, hi, n, sigma, rng)
        if ffd.jacobian_determinant(probes).min() < MIN_JACOBIAN:
            continue
        moved = base.replace(vertices=ffd(base.vertices))
        if self_intersections(moved):
            continue
        fixed = repair(moved)
        if topology_problems(fixed) or abs(fixed.volume / moved.volume - 1.0) > 0.01:
            continue
        displacement = np.linalg.norm(moved.vertices - base.vertices, axis=1)
        return fixed, attempt, displacement
    raise Mech2epError(
        f"template {template}: no deformation with N_deform = {n}, sigma_deform = {sigma:.3f} "
        f"kept the surface unfolded in {max_redraws + 1} draws; use a smaller sigma_deform"
    )


def _build(
    surface: LabelledSurface,
    dp: float,
    angles: dict[str, float],
    long_axis: NDArray[np.float64] | None,
    info: dict[str, Any],
    timings: dict[str, float],
) -> Heart:
    """Particles, flags, regions, φ and fibres for a labelled closed surface."""
    with _timed(timings, "particles"):
        lattice, dropped = fill(surface, dp)
        flags = surface_flags(lattice, surface)
        x = lattice.positions
        wall = wall_regions(x, surface)
        region = with_base_layer(wall, x, surface, base_depth=BASE_DEPTH * dp)
    endo = has_flag(flags, ENDO_FLAGS)
    epi = has_flag(flags, SurfaceFlag.EPI)
    with _timed(timings, "transmural"):
        if endo.any() and epi.any():
            phi = transmural_coordinate(lattice, endo, epi)
            depth, transmural = _fibre_depth(lattice, phi, flags, wall == Region.SEPTUM)
        else:
            phi = depth = distance_coordinate(lattice)
            transmural = fib.lattice_gradient(lattice, phi)
    with _timed(timings, "fibres"):
        axis = _long_axis(surface, x) if long_axis is None else np.asarray(long_axis, np.float64)
        if not (np.isfinite(axis).all() and np.linalg.norm(axis) > 0):
            raise Mech2epError(f"long axis {axis.tolist()}: must be a non-zero finite vector")
        axis = axis / np.linalg.norm(axis)
        fiber, sheet = fib.fibres_and_sheets(
            depth, transmural, axis, angles["theta_epi"], angles["theta_endo"]
        )
    info = {
        **info,
        "dp": dp,
        "n_particles": len(x),
        "dropped_island_particles": dropped,
        "surface_volume_mm3": round(surface.volume, 1),
        "version": __version__,
        "timings_s": {k: round(v, 3) for k, v in timings.items()},
    }
    return Heart(
        positions=x,
        volume=np.full(len(x), dp**3),
        region=region,
        surface=flags,
        phi=phi,
        fiber=fiber,
        sheet=sheet,
        dp=float(dp),
        long_axis=axis,
        boundary=surface,
        info=info,
    )


def _fibre_depth(
    lattice: Lattice,
    phi: NDArray[np.float64],
    flags: NDArray[np.uint8],
    septum: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Depth (0 … 1) and transmural direction that set the helix angle of each fibre.

    In the free walls these are φ and ∇φ. Between the two endocardia φ is harmonic with 0 on
    both sides, so it is ≈ 0 through the septum and ∇φ vanishes: there the septum is taken
    as LV wall, with depth ψ and direction ∇ψ, ψ harmonic with 0 on the LV and 1 on the RV
    endocardium. The septal fibres then rotate from θ_endo at the LV endocardium to θ_epi at
    the RV endocardium in the LV's frame (= θ_endo in the RV's own frame when θ_endo ≈
    −θ_epi), as in Bayer et al. (2012). Outside the septum, particles where ∇φ nearly
    vanishes (< 10 % of its median) take the direction of ∇ψ as well.
    """
    grad = fib.lattice_gradient(lattice, phi)
    depth = phi.copy()
    lv = has_flag(flags, SurfaceFlag.LV_ENDO)
    rv = has_flag(flags, SurfaceFlag.RV_ENDO)
    if not (lv.any() and rv.any()):
        return depth, grad
    psi = solve_laplace(graph_laplacian(lattice), lv | rv, np.where(rv, 1.0, 0.0))
    grad_psi = fib.lattice_gradient(lattice, psi)
    magnitude = np.linalg.norm(grad, axis=1)
    weak = magnitude < 0.1 * np.median(magnitude)
    grad[weak | septum] = grad_psi[weak | septum]
    depth[septum] = psi[septum]
    return depth, grad


def _long_axis(surface: LabelledSurface, positions: NDArray[np.float64]) -> NDArray[np.float64]:
    """Apex → base: the mean outward normal of the base, else the opening of cup-shaped
    endocardia (:func:`~mech2ep.geometry.cavities.opening_axis`), else the principal axis."""
    base = surface.labels == SurfaceLabel.BASE
    if base.any():
        v = surface.vertices[surface.faces[base]]
        normal = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]).sum(axis=0)  # area-weighted
        sign = 1.0 if surface.volume > 0 else -1.0
        if np.linalg.norm(normal) > 0:
            return np.asarray(sign * normal, dtype=np.float64)
    endo = np.isin(surface.labels, [SurfaceLabel.ENDO, SurfaceLabel.LV_ENDO, SurfaceLabel.RV_ENDO])
    if not base.any() and endo.any():
        opening = opening_axis(surface, endo)
        if opening is not None:
            return opening
    centred = positions - positions.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    return np.asarray(vt[0], dtype=np.float64)


def _label_nested(surface: LabelledSurface) -> LabelledSurface:
    """Unlabelled surface: the largest component is epicardium, nested ones endocardia."""
    parts = connected_components(surface)
    labelled = [parts[0].replace(labels=np.full(len(parts[0].faces), SurfaceLabel.EPI, np.uint8))]
    for part in parts[1:]:
        labelled.append(part.replace(labels=np.full(len(part.faces), SurfaceLabel.ENDO, np.uint8)))
    offsets = np.cumsum([0] + [len(p.vertices) for p in labelled[:-1]])
    return LabelledSurface(
        np.vstack([p.vertices for p in labelled]),
        np.vstack([p.faces + o for p, o in zip(labelled, offsets, strict=True)]),
        np.concatenate([p.labels for p in labelled]),
    )


def _draw_angles(
    rng: np.random.Generator, theta_epi: float | None, theta_endo: float | None
) -> dict[str, float]:
    """θ_epi and θ_endo (degrees) from Table 3's ranges, overridden where given."""
    epi = float(rng.uniform(*THETA_EPI_RANGE))
    span = float(rng.uniform(*THETA_SPAN_RANGE))
    epi = epi if theta_epi is None else float(theta_epi)
    endo = epi + span if theta_endo is None else float(theta_endo)
    return {"theta_epi": epi, "theta_endo": endo}


def _since(start: float) -> float:
    """Seconds since a ``time.perf_counter()`` reading, rounded to ms."""
    return round(time.perf_counter() - start, 3)


@contextmanager
def _timed(timings: dict[str, float], step: str) -> Iterator[None]:
    """Add the wall time (s) of a block to ``timings[step]``."""
    start = time.perf_counter()
    try:
        yield
    finally:
        timings[step] = timings.get(step, 0.0) + time.perf_counter() - start


def _check_dp(dp: float) -> None:
    if not (np.isfinite(dp) and dp > 0):
        raise Mech2epError(f"--dp {dp}: the particle spacing must be a positive number of mm")


def _seed_of(rng: np.random.Generator) -> Any:
    state = rng.bit_generator.seed_seq
    return getattr(state, "entropy", None)

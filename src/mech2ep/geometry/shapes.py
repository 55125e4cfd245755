"""Closed tissue shapes that are not hearts, for measuring generalisation (issue 33, part 3).

Each shape is a wall of myocardium-like tissue, built as the zero level set of a field f
(f < 0 in the tissue) on a 1 mm grid, remeshed and repaired like a template
(:func:`~mech2ep.geometry.templates.template_surface`), and labelled: ``EPI`` on the outer
surface, ``ENDO`` where it faces a cavity, ``BASE`` on the face that is held (the particles
within 1.5 dp of it are held by the base springs,
:func:`~mech2ep.sim.electromechanics.held_particles`).

- ``teapot``: the Utah teapot ("VTea" of the paper) as a **shell** of :data:`WALL_MM`: the
  tissue is every point within ``wall / 2`` of Newell's Bézier surface, so waves run through
  its walls as in a ventricle (the paper's video shows "wave patterns moving through the walls
  of the teapot"); a solid pot would be a 70 mm block, unlike any heart wall. The body, lid
  and the spout (closed at its narrow tip by the wall) bound one cavity (``ENDO``); the handle
  is solid. It stands on its bottom, which is held (``BASE``), as a pot on a table.
- ``ring``: a thick ring (a short thick-walled cylinder), held by its bottom face.
- ``bent-tube``: a thick-walled tube bent through :data:`TUBE_BEND_DEG` about a circle,
  open at both ends, clamped at one end (``BASE``), free at the other.

Sizes are set so that at dp 3 mm each holds 4,000–7,000 particles, as the hearts do.

For training, a family of random shapes unlike those three and unlike hearts:

- ``blob``: a closed shell (wall 7–12 mm) around a smooth union of 2–5 Gaussian blobs,
  drawn from the seed, cut open by a random plane in half of the draws (the cut face is
  held, ``BASE``; a closed blob is held at the wider end of its principal axis). Genus 0,
  with no handle, hole or tube, so the test shapes above never appear in such training.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from importlib import resources

import numpy as np
import pyvista as pv
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from mech2ep.errors import Mech2epError
from mech2ep.geometry.labels import SurfaceLabel
from mech2ep.geometry.surface import LabelledSurface, connected_components, remesh, repair

#: Tissue wall thickness of the shell shapes, mm (a left-ventricular free wall is 8–12 mm).
WALL_MM = 9.0
#: The teapot's scale: mm per teapot unit (Newell's pot is 3.15 units tall, 4 across the
#: body): 63 mm tall, 80 mm across the body, 130 mm from spout to handle.
TEAPOT_MM_PER_UNIT = 20.0
#: Sample spacing on the teapot's Bézier patches for its distance field, mm: the distance to
#: the nearest sample overstates the distance to the surface by about h²/(8 d), 0.03 mm at
#: the wall's half thickness.
PATCH_SAMPLE_MM = 1.0
#: Pieces of a shape's level set enclosing less than this fraction of its volume (bubbles
#: where the teapot's lid meets its rim) are dropped.
MIN_PART_FRACTION = 0.01
#: Ring: inner and outer radius and height, mm.
RING_MM = (30.0, 40.0, 50.0)
#: Bent tube: centreline radius, inner and outer tube radius, mm, and the bend.
TUBE_MM = (45.0, 11.0, 20.0)
TUBE_BEND_DEG = 150.0
#: Marching-cubes voxel, mm, and margin around a shape's box, voxels.
GRID_MM = 1.0
MARGIN = 3

Field = Callable[[NDArray[np.float64]], NDArray[np.float64]]


def newell_patches() -> NDArray[np.float64]:
    """(32, 4, 4, 3) control points of the teapot's bicubic Bézier patches, teapot units."""
    text = resources.files("mech2ep.geometry").joinpath("newell_teapot.txt").read_text()
    points, patches = [], []
    for line in text.splitlines():
        kind, *values = line.split()
        if kind == "v":
            points.append([float(v) for v in values])
        elif kind == "p":
            patches.append([int(v) - 1 for v in values])
    return np.asarray(points)[np.asarray(patches)].reshape(-1, 4, 4, 3)


def bezier_surface(
    control: NDArray[np.float64], u: NDArray[np.float64], v: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Points (len(u), len(v), 3) of a bicubic Bézier patch (4, 4, 3) at u, v ∈ [0, 1]."""
    bu, bv = _bernstein(u), _bernstein(v)
    return np.einsum("ui,ijk,vj->uvk", bu, control, bv)


def _bernstein(t: NDArray[np.float64]) -> NDArray[np.float64]:
    t = np.asarray(t, np.float64)[:, None]
    k = np.arange(4)
    return np.array([1, 3, 3, 1]) * t**k * (1 - t) ** (3 - k)


def teapot_samples(scale: float = TEAPOT_MM_PER_UNIT, spacing: float = PATCH_SAMPLE_MM) -> NDArray:
    """Points on the teapot's surface no more than about ``spacing`` mm apart, mm."""
    out = []
    for control in newell_patches() * scale:
        extent = np.linalg.norm(np.diff(control, axis=0), axis=2).sum(axis=0).max()
        extent = max(extent, np.linalg.norm(np.diff(control, axis=1), axis=2).sum(axis=1).max())
        n = max(int(np.ceil(extent / spacing)) + 1, 2)
        t = np.linspace(0.0, 1.0, n)
        out.append(bezier_surface(control, t, t).reshape(-1, 3))
    return np.concatenate(out)


def teapot_surface(
    wall: float = WALL_MM, scale: float = TEAPOT_MM_PER_UNIT, spacing: float = 1.5
) -> LabelledSurface:
    """The teapot as a shell of thickness ``wall`` mm (module docstring), labelled."""
    samples = teapot_samples(scale)
    tree = cKDTree(samples)

    reach = wall / 2.0 + 2.0 * GRID_MM  # farther than this, only the sign matters

    def field(x: NDArray[np.float64]) -> NDArray[np.float64]:
        d = tree.query(x, workers=-1, distance_upper_bound=reach)[0]
        return np.minimum(d, reach) - wall / 2.0

    lo, hi = samples.min(axis=0) - wall, samples.max(axis=0) + wall
    parts = _components(field, lo, hi, spacing)
    base_z = float(samples[:, 2].min()) - wall / 2.0
    labelled = []
    for i, part in enumerate(parts):
        label = np.full(len(part.faces), SurfaceLabel.EPI if i == 0 else SurfaceLabel.ENDO)
        if i == 0:  # the bottom face, where the pot stands
            normal = _unit_normals(part)
            label[(normal[:, 2] < -0.8) & (part.face_centres[:, 2] < base_z + wall / 2.0)] = (
                SurfaceLabel.BASE
            )
        labelled.append(part.replace(labels=label.astype(np.uint8)))
    return _join(labelled)


def ring_surface(
    radii: tuple[float, float, float] = RING_MM, spacing: float = 1.5
) -> LabelledSurface:
    """A thick ring: inner radius, outer radius and height ``radii`` (mm), on z = 0."""
    r_in, r_out, height = radii
    if not (0 < r_in < r_out and height > 0):
        raise Mech2epError(f"ring {radii}: need 0 < inner radius < outer radius, height > 0")

    def parts(x: NDArray[np.float64]) -> list[tuple[SurfaceLabel, NDArray[np.float64]]]:
        r = np.hypot(x[:, 0], x[:, 1])
        return [
            (SurfaceLabel.EPI, r - r_out),
            (SurfaceLabel.ENDO, r_in - r),
            (SurfaceLabel.EPI, x[:, 2] - height),
            (SurfaceLabel.BASE, -x[:, 2]),
        ]

    lo, hi = np.array([-r_out, -r_out, 0.0]), np.array([r_out, r_out, height])
    return _analytic(parts, lo, hi, spacing)


def bent_tube_surface(
    radii: tuple[float, float, float] = TUBE_MM,
    bend_deg: float = TUBE_BEND_DEG,
    spacing: float = 1.5,
) -> LabelledSurface:
    """A tube of inner/outer radius ``radii[1:]`` (mm) whose centreline is an arc of radius
    ``radii[0]`` (mm) in the x–z plane from angle 0 (the held end, ``BASE``) to ``bend_deg``."""
    centre, r_in, r_out = radii
    if not (0 < r_in < r_out < centre and 0 < bend_deg <= 180):
        raise Mech2epError(
            f"bent tube {radii}, {bend_deg}°: need 0 < inner < outer radius < centreline "
            "radius and a bend in (0, 180]°"
        )
    bend = np.radians(bend_deg)

    def parts(x: NDArray[np.float64]) -> list[tuple[SurfaceLabel, NDArray[np.float64]]]:
        rho = np.hypot(np.hypot(x[:, 0], x[:, 2]) - centre, x[:, 1])
        end = x[:, 2] * np.cos(bend) - x[:, 0] * np.sin(bend)
        return [
            (SurfaceLabel.EPI, rho - r_out),
            (SurfaceLabel.ENDO, r_in - rho),
            (SurfaceLabel.BASE, -x[:, 2]),  # the plane of angle 0, beyond it z < 0
            (SurfaceLabel.EPI, end),  # the free end's plane, beyond it the angle > bend
        ]

    reach = centre + r_out
    lo, hi = np.array([-reach, -r_out, -r_out]), np.array([reach, r_out, reach])
    return _analytic(parts, lo, hi, spacing)


#: Blob family: blobs, their spread and widths (mm), the wall (mm), the shell's volume (mL)
#: and the chance of a cut.
BLOB_COUNT = (2, 5)
BLOB_SPREAD_MM = 18.0
BLOB_WIDTH_MM = (16.0, 30.0)
BLOB_WALL_MM = (7.0, 12.0)
BLOB_VOLUME_ML = (120.0, 200.0)
BLOB_CUT_PROBABILITY = 0.5


def blob_surface(seed: int = 0, spacing: float = 1.5) -> LabelledSurface:
    """A random blob shell (module docstring) drawn from ``seed``."""
    from scipy import ndimage

    rng = np.random.default_rng(seed)
    k = int(rng.integers(BLOB_COUNT[0], BLOB_COUNT[1] + 1))
    centres = rng.normal(scale=BLOB_SPREAD_MM, size=(k, 3))
    widths = rng.uniform(*BLOB_WIDTH_MM, size=k)
    wall = float(rng.uniform(*BLOB_WALL_MM))
    volume = float(rng.uniform(*BLOB_VOLUME_ML)) * 1000.0
    cut = bool(rng.random() < BLOB_CUT_PROBABILITY)
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    cut_at = float(rng.uniform(0.65, 0.85))
    for attempt in range(2):  # the first pass finds the scale that gives the drawn volume
        lo = (centres - 2.5 * widths[:, None]).min(axis=0)
        hi = (centres + 2.5 * widths[:, None]).max(axis=0)
        axes = [np.arange(lo[i], hi[i] + GRID_MM, GRID_MM) for i in range(3)]
        g = sum(
            np.einsum(
                "i,j,k->ijk",
                *(np.exp(-((a - ci) ** 2) / (2 * w**2)) for a, ci in zip(axes, c, strict=True)),
            )
            for c, w in zip(centres, widths, strict=True)
        )
        solid = g >= 0.5
        d = GRID_MM * (
            ndimage.distance_transform_edt(~solid) - ndimage.distance_transform_edt(solid)
        )
        d = ndimage.gaussian_filter(d, 1.0)  # the voxel steps smoothed away
        along = sum(
            n * a.reshape([-1 if j == i else 1 for j in range(3)])
            for i, (n, a) in enumerate(zip(normal, axes, strict=True))
        )
        height = float(along[solid].min() + cut_at * np.ptp(along[solid]))  # cut: x·n = height
        tissue = np.maximum(d, -d - wall)
        if cut:
            tissue = np.maximum(tissue, along - height)
        have = float((tissue < 0).sum()) * GRID_MM**3
        if have <= 0:
            raise Mech2epError(f"blob seed {seed}: the drawn shell is empty")
        if attempt == 0:
            factor = (volume / have) ** (1.0 / 3.0)
            centres, widths = centres * factor, widths * factor

    def parts(x: NDArray[np.float64]) -> list[tuple[SurfaceLabel, NDArray[np.float64]]]:
        dx = ndimage.map_coordinates(d, ((x - lo) / GRID_MM).T, order=1, mode="nearest")
        out = [(SurfaceLabel.EPI, dx), (SurfaceLabel.ENDO, -dx - wall)]
        return [*out, (SurfaceLabel.BASE, x @ normal - height)] if cut else out

    return _analytic(parts, lo, hi, spacing)


SHAPES: dict[str, Callable[..., LabelledSurface]] = {
    "teapot": teapot_surface,
    "ring": ring_surface,
    "bent-tube": bent_tube_surface,
}
#: Shape families drawn from a seed: ``blob`` (for training).
RANDOM_SHAPES: dict[str, Callable[..., LabelledSurface]] = {"blob": blob_surface}


def shape_names() -> list[str]:
    """Every shape name ``--shape`` and ``geometry.shape`` accept: the fixed shapes, then the
    random families."""
    return [*SHAPES, *RANDOM_SHAPES]


@lru_cache(maxsize=8)
def shape_surface(name: str, spacing: float = 1.5, seed: int = 0) -> LabelledSurface:
    """The labelled surface of a named shape (:data:`SHAPES`; ``seed`` draws a shape of a
    :data:`RANDOM_SHAPES` family), cached per process."""
    if name in RANDOM_SHAPES:
        return RANDOM_SHAPES[name](seed, spacing=spacing)
    if name not in SHAPES:
        raise Mech2epError(f"--shape {name}: use one of {', '.join(shape_names())}")
    return SHAPES[name](spacing=spacing)


def _analytic(
    parts: Callable[[NDArray[np.float64]], list[tuple[SurfaceLabel, NDArray[np.float64]]]],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    spacing: float,
) -> LabelledSurface:
    """Tissue = max over the parts' fields < 0; each face labelled by the part that bounds it."""

    def field(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.max([f for _, f in parts(x)], axis=0)

    surface = _join(_components(field, lo, hi, spacing))
    fields = parts(surface.face_centres)
    which = np.argmax([f for _, f in fields], axis=0)
    labels = np.array([int(label) for label, _ in fields], np.uint8)[which]
    return surface.replace(labels=labels)


def _components(field: Field, lo: NDArray, hi: NDArray, spacing: float) -> list[LabelledSurface]:
    """The zero level set of ``field``, remeshed and repaired one component at a time,
    largest enclosed volume first, each oriented with its normals out of the tissue."""
    lo = np.asarray(lo, np.float64) - MARGIN * GRID_MM
    hi = np.asarray(hi, np.float64) + MARGIN * GRID_MM
    dims = np.ceil((hi - lo) / GRID_MM).astype(int) + 1
    image = pv.ImageData(dimensions=tuple(dims), spacing=(GRID_MM,) * 3, origin=tuple(lo))
    image.point_data["f"] = field(np.asarray(image.points))
    raw = image.contour([0.0], scalars="f", method="flying_edges").triangulate().clean()
    if raw.n_cells == 0:
        raise Mech2epError("the shape's field has no zero level set in its box")
    parts = []
    for part in connected_components(LabelledSurface.from_pyvista(raw)):
        fixed = repair(remesh(part, spacing))
        if len(fixed.faces) == 0:
            continue
        parts.append(_out_of_tissue(fixed, field))
    parts = sorted(parts, key=lambda s: -abs(s.volume))
    return [p for p in parts if abs(p.volume) >= MIN_PART_FRACTION * abs(parts[0].volume)]


def _out_of_tissue(surface: LabelledSurface, field: Field) -> LabelledSurface:
    """Flip the triangles if their normals point into the tissue (f rises outwards)."""
    step = 0.5 * GRID_MM * _unit_normals(surface)
    centres = surface.face_centres
    rises = np.mean(field(centres + step) > field(centres - step))
    return surface if rises >= 0.5 else surface.replace(faces=surface.faces[:, ::-1].copy())


def _unit_normals(surface: LabelledSurface) -> NDArray[np.float64]:
    v = surface.vertices[surface.faces]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)


def _join(parts: list[LabelledSurface]) -> LabelledSurface:
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
    return LabelledSurface(
        np.vstack([p.vertices for p in parts]),
        np.vstack([p.faces + o for p, o in zip(parts, offsets, strict=True)]),
        np.concatenate([p.labels for p in parts]).astype(np.uint8),
    )

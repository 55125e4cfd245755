"""Parametric bi-ventricular templates: ellipsoidal LV and RV shells truncated at the base.

Each template is a frozen parameter set. Its myocardium is built from four ellipsoids by
constructive solid geometry on approximate signed distances (negative inside), then
triangulated by marching cubes:

- LV endocardium ``E_lv`` and epicardium: concentric, the epicardium larger by the wall
  thickness at the equator and by the apical thickness along the axis;
- RV endocardium ``E_rv``, offset along +x, and its epicardium larger by the RV wall
  thickness; the RV cavity is ``E_rv`` outside the LV epicardium, so the septum is LV wall;
- myocardium = (LV epi ∪ RV epi) minus both cavities, below the base plane z = z_base.

The long axis is z (apex at negative z, base at the top); the LV axis is x = y = 0.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np
import pyvista as pv
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError
from mech2ep.geometry.labels import SurfaceLabel
from mech2ep.geometry.surface import LabelledSurface, remesh, repair


@dataclass(frozen=True)
class BiVentricularTemplate:
    """Parameters of one template geometry (all lengths in mm).

    Attributes
    ----------
    lv_radius : LV endocardial radius at the equator (z = 0)
    lv_depth : LV endocardial depth, equator to endocardial apex
    lv_wall : LV free-wall and septal thickness at the equator
    apex_wall : LV wall thickness at the apex
    rv_radius_x, rv_radius_y : RV endocardial semi-axes across the heart
    rv_depth : RV endocardial semi-axis along z
    rv_offset : x position of the RV ellipsoid's centre (LV–RV offset)
    rv_wall : RV free-wall thickness
    base_height : height of the base plane above the equator
    """

    lv_radius: float
    lv_depth: float
    lv_wall: float
    apex_wall: float
    rv_radius_x: float
    rv_radius_y: float
    rv_depth: float
    rv_offset: float
    rv_wall: float
    base_height: float

    @property
    def long_axis(self) -> float:
        """LV long axis, epicardial apex to base plane, mm."""
        return self.base_height + self.lv_depth + self.apex_wall

    def bounds(self, margin: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Axis-aligned box (lower, upper corners) that contains the myocardium plus margin."""
        r_epi = self.lv_radius + self.lv_wall
        rx = self.rv_radius_x + self.rv_wall
        ry = self.rv_radius_y + self.rv_wall
        lo = np.array([-r_epi, -max(r_epi, ry), -(self.lv_depth + self.apex_wall)])
        hi = np.array([max(r_epi, self.rv_offset + rx), max(r_epi, ry), self.base_height])
        return lo - margin, hi + margin

    def fields(self, x: NDArray[np.float64]) -> dict[SurfaceLabel, NDArray[np.float64]]:
        """Approximate signed distances (mm) to each labelled surface at points x (..., 3).

        The myocardium is where all four are consistent: inside the epicardium, outside
        both cavities, below the base; see :meth:`myocardium`.
        """
        lv_epi_axes = (self.lv_radius + self.lv_wall,) * 2 + (self.lv_depth + self.apex_wall,)
        lv_epi = _ellipsoid_distance(x, (0.0, 0.0, 0.0), lv_epi_axes)
        lv_endo = _ellipsoid_distance(x, (0.0, 0.0, 0.0), (self.lv_radius,) * 2 + (self.lv_depth,))
        rv_axes = np.array([self.rv_radius_x, self.rv_radius_y, self.rv_depth])
        rv_centre = (self.rv_offset, 0.0, 0.0)
        rv_endo = _ellipsoid_distance(x, rv_centre, tuple(rv_axes))
        rv_epi = _ellipsoid_distance(x, rv_centre, tuple(rv_axes + self.rv_wall))
        return {
            SurfaceLabel.EPI: np.minimum(lv_epi, rv_epi),
            SurfaceLabel.LV_ENDO: lv_endo,
            SurfaceLabel.RV_ENDO: np.maximum(rv_endo, -lv_epi),
            SurfaceLabel.BASE: x[..., 2] - self.base_height,
        }

    def myocardium(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Approximate signed distance to the myocardial surface (negative inside), mm."""
        f = self.fields(x)
        cavity = np.minimum(f[SurfaceLabel.LV_ENDO], f[SurfaceLabel.RV_ENDO])
        return np.maximum(np.maximum(f[SurfaceLabel.EPI], -cavity), f[SurfaceLabel.BASE])

    def label_points(self, x: NDArray[np.float64]) -> NDArray[np.uint8]:
        """Label of the surface nearest to each point on (or near) the myocardial surface."""
        f = self.fields(x)
        keys = list(f)
        nearest = np.argmin(np.stack([np.abs(f[k]) for k in keys]), axis=0)
        return np.array([int(k) for k in keys], dtype=np.uint8)[nearest]

    def describe(self) -> str:
        """One line of its parameters, mm."""
        return ", ".join(f"{k}={v:g}" for k, v in asdict(self).items())


def _ellipsoid_distance(
    x: NDArray[np.float64], centre: tuple[float, float, float], axes: tuple[float, ...]
) -> NDArray[np.float64]:
    """Signed distance to an axis-aligned ellipsoid, first-order accurate near its surface.

    Uses k0 (k0 − 1) / k1 with k0 = |(x − c)/a| and k1 = |(x − c)/a²|, which equals the
    true distance on the surface to first order and keeps the sign everywhere.
    """
    a = np.asarray(axes, dtype=np.float64)
    d = x - np.asarray(centre)
    k0 = np.linalg.norm(d / a, axis=-1)
    k1 = np.linalg.norm(d / a**2, axis=-1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


# Ten adult-sized templates differing in wall thickness, LV diameter, height, LV–RV offset
# and RV size (myocardial volumes 100–250 mL, LV long axes 70–100 mm; see docs/geometry.md).
TEMPLATES: tuple[BiVentricularTemplate, ...] = (
    BiVentricularTemplate(25, 62, 10, 7, 34, 37, 56, 21, 4.0, 12),  # 1 reference heart
    BiVentricularTemplate(22, 56, 9, 6, 30, 33, 50, 19, 3.5, 10),  # 2 small
    BiVentricularTemplate(28, 68, 11, 8, 37, 41, 60, 23, 4.5, 14),  # 3 large
    BiVentricularTemplate(24, 60, 13, 9, 32, 38, 54, 22, 4.0, 12),  # 4 thick-walled (hypertrophy)
    BiVentricularTemplate(29, 64, 8, 5, 36, 40, 56, 24, 3.0, 12),  # 5 dilated, thin-walled
    BiVentricularTemplate(23, 70, 10, 7, 31, 35, 62, 20, 4.0, 14),  # 6 long, narrow
    BiVentricularTemplate(27, 54, 10, 7, 36, 39, 48, 22, 4.0, 10),  # 7 short, wide
    BiVentricularTemplate(25, 62, 10, 7, 40, 43, 58, 27, 4.0, 12),  # 8 large RV, far offset
    BiVentricularTemplate(25, 62, 10, 7, 28, 33, 48, 16, 4.5, 12),  # 9 small RV, close offset
    BiVentricularTemplate(26, 66, 9, 7, 38, 38, 64, 25, 3.5, 16),  # 10 tall base, long RV
)


def get_template(number: int) -> BiVentricularTemplate:
    """Template by its number, 1-based as in the paper.

    Raises
    ------
    Mech2epError
        If there is no template of that number.
    """
    if not 1 <= number <= len(TEMPLATES):
        raise Mech2epError(f"--template {number}: there are templates 1 to {len(TEMPLATES)}")
    return TEMPLATES[number - 1]


@lru_cache(maxsize=16)
def template_surface(number: int, spacing: float = 1.5, grid: float = 1.0) -> LabelledSurface:
    """The labelled, uniformly remeshed surface of one template (cached per process).

    Parameters
    ----------
    number : template number (1-based)
    spacing : target edge length after remeshing, mm
    grid : marching-cubes voxel size, mm
    """
    t = get_template(number)
    lo, hi = t.bounds(margin=3.0 * grid)
    dims = np.ceil((hi - lo) / grid).astype(int) + 1
    image = pv.ImageData(dimensions=tuple(dims), spacing=(grid,) * 3, origin=tuple(lo))
    pts = np.asarray(image.points)
    image.point_data["f"] = t.myocardium(pts)
    raw = image.contour([0.0], scalars="f", method="flying_edges").triangulate().clean()
    raw = LabelledSurface.from_pyvista(raw)
    surface = repair(remesh(raw, spacing))
    surface = surface.replace(labels=t.label_points(surface.face_centres))
    return _outward(surface)


def _outward(surface: LabelledSurface) -> LabelledSurface:
    """Orient triangles so that the enclosed volume is positive."""
    if surface.volume < 0:
        return surface.replace(faces=surface.faces[:, ::-1].copy())
    return surface

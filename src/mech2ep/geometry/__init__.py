"""Random, unique bi-ventricular hearts: templates, free-form deformation, remeshing and
repair, lattice particles, transmural coordinate and rule-based fibres (lengths in mm,
angles in degrees)."""

from mech2ep.geometry.ffd import FreeFormDeformation
from mech2ep.geometry.heart import Heart, make_heart
from mech2ep.geometry.io import check_heart_path, load_heart, save_heart
from mech2ep.geometry.labels import Region, SurfaceFlag, SurfaceLabel
from mech2ep.geometry.surface import LabelledSurface, read_surface
from mech2ep.geometry.templates import TEMPLATES, BiVentricularTemplate, get_template


def list_templates() -> list[str]:
    """One line per template: its number, then its parameters (mm)."""
    return [
        f"{k:2d}  {t.describe()}, long_axis={t.long_axis:g}" for k, t in enumerate(TEMPLATES, 1)
    ]


__all__ = [
    "TEMPLATES",
    "BiVentricularTemplate",
    "FreeFormDeformation",
    "Heart",
    "LabelledSurface",
    "Region",
    "SurfaceFlag",
    "SurfaceLabel",
    "check_heart_path",
    "get_template",
    "list_templates",
    "load_heart",
    "make_heart",
    "read_surface",
    "save_heart",
]

"""Random, unique bi-ventricular hearts: templates, free-form deformation, remeshing and
repair, lattice particles, transmural coordinate and rule-based fibres (lengths in mm,
angles in degrees).

Names are imported on first use (PEP 562), so ``mech2ep.geometry.labels`` and the simulator,
which needs only :class:`Heart` and the labels, load without the mesh libraries (pyvista,
trimesh) — a GPU machine running saved hearts need not have them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mech2ep.geometry.ffd import FreeFormDeformation
    from mech2ep.geometry.heart import Heart, make_heart
    from mech2ep.geometry.io import check_heart_path, load_heart, save_heart
    from mech2ep.geometry.labels import Region, SurfaceFlag, SurfaceLabel
    from mech2ep.geometry.surface import LabelledSurface, read_surface
    from mech2ep.geometry.templates import TEMPLATES, BiVentricularTemplate, get_template

#: Public name → the submodule that defines it.
_SOURCES = {
    "FreeFormDeformation": "ffd",
    "Heart": "heart",
    "make_heart": "heart",
    "check_heart_path": "io",
    "load_heart": "io",
    "save_heart": "io",
    "Region": "labels",
    "SurfaceFlag": "labels",
    "SurfaceLabel": "labels",
    "LabelledSurface": "surface",
    "read_surface": "surface",
    "TEMPLATES": "templates",
    "BiVentricularTemplate": "templates",
    "get_template": "templates",
}


def __getattr__(name: str) -> Any:
    source = _SOURCES.get(name)
    if source is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{source}"), name)
    globals()[name] = value
    return value


def list_templates() -> list[str]:
    """One line per template: its number, then its parameters (mm)."""
    from mech2ep.geometry.templates import TEMPLATES

    return [
        f"{k:2d}  {t.describe()}, long_axis={t.long_axis:g}" for k, t in enumerate(TEMPLATES, 1)
    ]


__all__ = [  # the names of _SOURCES, and list_templates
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

"""Templates: adult sizes, closed manifold labelled surfaces, and deformed hearts at dp = 3."""

from __future__ import annotations

from dataclasses import astuple

import numpy as np
import pytest

from mech2ep.geometry import TEMPLATES, SurfaceLabel, make_heart
from mech2ep.geometry.surface import self_intersections, topology_problems
from mech2ep.geometry.templates import template_surface

#: Every template: three of them in the default suite, the rest with ``-m slow``.
NUMBERS = [
    pytest.param(n, marks=() if n in (1, 6, 10) else pytest.mark.slow)
    for n in range(1, len(TEMPLATES) + 1)
]


def test_at_least_ten_distinct_templates() -> None:
    assert len(TEMPLATES) >= 10
    params = {astuple(t) for t in TEMPLATES}
    assert len(params) == len(TEMPLATES)
    # They differ in each of the properties the paper names.
    for name in ("lv_wall", "lv_radius", "rv_offset", "rv_radius_x", "base_height"):
        assert len({getattr(t, name) for t in TEMPLATES}) >= 3, name


@pytest.mark.parametrize("number", NUMBERS)
def test_template_surface_is_closed_labelled_and_adult_sized(number: int) -> None:
    surface = template_surface(number)
    assert topology_problems(surface) == []
    assert self_intersections(surface) == 0
    assert 100e3 <= surface.volume <= 250e3  # mm³: 100–250 mL
    assert 70 <= TEMPLATES[number - 1].long_axis <= 100  # mm
    for label in (SurfaceLabel.EPI, SurfaceLabel.LV_ENDO, SurfaceLabel.RV_ENDO, SurfaceLabel.BASE):
        assert surface.label_area(label) > 1000.0, label  # mm²
    # Remeshing gives uniform triangles near the requested 1.5 mm edge.
    edges = surface.edge_lengths()
    assert 1.3 < np.median(edges) < 1.7
    assert np.percentile(edges, 99) < 3.0


@pytest.mark.parametrize("number", NUMBERS)
def test_deformed_heart_at_dp3_is_closed_and_in_range(number: int) -> None:
    heart = make_heart(number, seed=number, dp=3.0)
    assert topology_problems(heart.boundary) == []
    assert self_intersections(heart.boundary) == 0
    assert 100e3 <= heart.total_volume <= 250e3
    # The particles fill the surface: lattice volume within 5% of the enclosed volume.
    assert abs(heart.total_volume / heart.boundary.volume - 1.0) < 0.05
    assert heart.info["ffd_displacement_mm"]["max"] > 0.1

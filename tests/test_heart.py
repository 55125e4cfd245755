"""Hearts: reproducibility, seed dependence, regions, I/O and user surfaces."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from mech2ep.errors import Mech2epError
from mech2ep.geometry import Heart, Region, SurfaceFlag, load_heart, make_heart, save_heart
from mech2ep.geometry.templates import TEMPLATES, template_surface
from shapes import open_hemisphere, torus

ARRAYS = ("positions", "volume", "region", "surface", "phi", "fiber", "sheet")


def test_same_template_seed_dp_gives_identical_hearts() -> None:
    first = make_heart(2, seed=7, dp=4.0)
    template_surface.cache_clear()  # rebuild the template too: remeshing must be deterministic
    second = make_heart(2, seed=7, dp=4.0)
    for name in ARRAYS:
        assert np.array_equal(getattr(first, name), getattr(second, name)), name
    assert np.array_equal(first.boundary.vertices, second.boundary.vertices)
    assert {k: v for k, v in first.info.items() if k not in ("seconds", "timings_s")} == {
        k: v for k, v in second.info.items() if k not in ("seconds", "timings_s")
    }


def test_different_seeds_give_different_shapes_and_fibres() -> None:
    a = make_heart(2, seed=1, dp=4.0)
    b = make_heart(2, seed=2, dp=4.0)
    # Surface-to-surface distance (vertex to nearest vertex) averages over a millimetre.
    gap, _ = cKDTree(b.boundary.vertices).query(a.boundary.vertices)
    assert gap.mean() > 1.0, gap.mean()
    assert a.info["theta_epi"] != b.info["theta_epi"]


def test_undeformed_heart_is_the_template(undeformed3) -> None:
    assert undeformed3.info["ffd_displacement_mm"]["max"] < 1e-9
    assert np.allclose(undeformed3.long_axis, [0, 0, 1], atol=0.01)  # chamfered base rim


def test_regions_lie_where_the_template_puts_them(undeformed3) -> None:
    """LV free wall at −x, septum between the cavities, RV free wall beyond the LV at +x."""
    t = TEMPLATES[0]
    x = undeformed3.positions
    region = undeformed3.region
    counts = {r: int((region == r).sum()) for r in Region if r != Region.UNKNOWN}
    assert all(n > 50 for n in counts.values()), counts
    mean_x = {r: x[region == r, 0].mean() for r in counts}
    assert mean_x[Region.LV_FREE_WALL] < 0 < mean_x[Region.SEPTUM] < mean_x[Region.RV_FREE_WALL]
    septum = x[region == Region.SEPTUM]
    assert np.all(np.hypot(septum[:, 0], septum[:, 1]) < t.lv_radius + t.lv_wall + 2 * 3.0)
    base = x[region == Region.BASE]
    assert base[:, 2].min() > t.base_height - 1.5 * 3.0 - 1e-9
    # Every base-flagged particle is in the base layer.
    assert np.all(region[(undeformed3.surface & SurfaceFlag.BASE) != 0] == Region.BASE)


def test_save_and_load_round_trip(heart3, tmp_path) -> None:
    path = save_heart(heart3, tmp_path / "out" / "heart.vtu")
    assert path.with_suffix(".vtp").is_file()
    back = load_heart(path)
    for name in ARRAYS:
        assert np.allclose(getattr(back, name), getattr(heart3, name), atol=1e-5), name
    assert back.info == heart3.info
    assert back.dp == heart3.dp
    assert np.array_equal(back.boundary.labels, heart3.boundary.labels)
    assert not list(path.parent.glob(".*"))  # no temporary files left


def test_our_own_surface_file_round_trips_with_labels(heart3, tmp_path) -> None:
    path = save_heart(heart3, tmp_path / "heart.vtu")
    again = Heart.from_surface(path.with_suffix(".vtp"), heart3.dp, 0)
    assert set(np.unique(again.region)) == {0, 1, 2, 3}
    assert abs(again.n_particles - heart3.n_particles) < 0.01 * heart3.n_particles


def test_a_torus_gets_distance_based_phi_and_unknown_regions(tmp_path) -> None:
    heart = Heart.from_surface(torus(tmp_path / "torus.stl"), 3.0, 0)
    assert np.all(heart.region == Region.UNKNOWN)
    outer = (heart.surface & SurfaceFlag.EPI) != 0
    assert np.all(heart.phi[outer & (heart.surface != 0)] <= 1.0)
    assert heart.phi[outer].min() > 0.99 and heart.phi.min() == 0.0
    assert np.allclose(np.linalg.norm(heart.fiber, axis=1), 1.0)
    # The solid torus volume 2π²Rr² = 85.3 mL; the lattice fill is within 5%.
    assert abs(heart.total_volume / (2 * np.pi**2 * 30 * 12**2) - 1.0) < 0.05


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: d / "missing.stl", "not found"),
        (lambda d: _write(d / "garbage.stl", b"this is not an stl file\n"), "cannot read|empty"),
        (lambda d: _write(d / "empty.vtp", b""), "cannot read|empty"),
        (lambda d: _write(d / "heart.xyz", b"1 2 3\n"), "unknown surface format"),
        (lambda d: open_hemisphere(d / "open.stl"), "not closed"),
    ],
)
def test_bad_surfaces_are_refused(tmp_path, make, message) -> None:
    with pytest.raises(Mech2epError, match=message):
        Heart.from_surface(make(tmp_path), 3.0, 0)


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(Mech2epError, match="--template 0"):
        make_heart(0, seed=0, dp=3.0)
    with pytest.raises(Mech2epError, match="--dp"):
        make_heart(1, seed=0, dp=0.0)
    with pytest.raises(Mech2epError, match="sigma_deform"):
        make_heart(1, seed=0, dp=3.0, sigma_deform=-0.1)


def _write(path, data: bytes):
    path.write_bytes(data)
    return path


def test_zero_deformation_is_the_template_itself() -> None:
    """σ_deform = 0 gives the template itself — no FFD, no redraw, zero displacement — also on
    template 7, whose near-degenerate triangles fail MeshFix's exact intersection test under
    even an identity FFD's round-off (docs/decisions.md)."""
    from mech2ep.geometry import make_heart

    heart = make_heart(7, seed=3, dp=6.0, n_deform=14, sigma_deform=0.0)
    assert heart.info["redraws"] == 0 and heart.info["ffd_displacement_mm"]["max"] == 0.0
    assert heart.n_particles > 100

"""Perlin-noise heterogeneity and scar (mech2ep.sim.heterogeneity).

Statistical tolerances are stated next to each check, in units of the measured sampling
spread; every random input is seeded, so each test is deterministic.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

from mech2ep.errors import Mech2epError
from mech2ep.sim.heterogeneity import (
    DEFAULT_BLOCK_SIZE,
    DEFAULT_SCAR_BLOCK_SIZE,
    make_heterogeneity,
    perlin_noise,
    select_top_fraction,
)


@pytest.fixture(scope="module")
def heart4():
    """Template 1, seed 0, dp = 4 mm (~2500 particles, equal volumes dp³)."""
    from mech2ep.geometry import make_heart

    return make_heart(1, seed=0, dp=4.0)


def lattice(block: float, n: int = 5) -> np.ndarray:
    """Points at integer multiples of ``block`` in [−n, n]³ blocks, mm."""
    k = np.arange(-n, n + 1) * block
    return np.stack(np.meshgrid(k, k, k, indexing="ij"), axis=-1).reshape(-1, 3)


def lag_correlation(
    points: np.ndarray, directions: np.ndarray, lag: float, block: float, seed: int
) -> float:
    """Pearson correlation of ξ(x) and ξ(x + lag·e) over the cloud (lag in mm)."""
    a = perlin_noise(points, block, seed)
    b = perlin_noise(points + lag * directions, block, seed)
    return float(np.corrcoef(a, b)[0, 1])


def random_cloud(rng: np.random.Generator, n: int, half_width: float):
    """n uniform points in a cube of the given half width (mm) and n random unit vectors."""
    x = rng.uniform(-half_width, half_width, (n, 3))
    e = rng.normal(size=(n, 3))
    return x, e / np.linalg.norm(e, axis=1, keepdims=True)


# --- Perlin noise -------------------------------------------------------------------------


def test_noise_vanishes_at_lattice_points():
    # A power-of-two block makes x/block exact in float32, so the zero is exact.
    assert np.all(perlin_noise(lattice(16.0), 16.0, seed=3) == 0.0)
    # Otherwise float32 rounding of x·(1/block) leaves |ξ| ≲ 1e-6 (gradient ≤ √2·|offset|).
    assert np.abs(perlin_noise(lattice(15.0), 15.0, seed=4)).max() < 1e-5
    # No hidden offset: the cell centres are not zero (so the checks above can fail).
    centres = lattice(15.0) + 7.5
    assert np.abs(perlin_noise(centres, 15.0, seed=4)).max() > 0.1


def test_noise_range_and_spread():
    x, _ = random_cloud(np.random.default_rng(0), 400_000, 2000.0)
    xi = perlin_noise(x, 10.0, seed=5)
    assert xi.dtype == np.float64 and xi.shape == (len(x),)
    assert np.abs(xi).max() <= 1.0
    # Not degenerate: the range is used and the spread is the documented 0.26 (±0.02).
    assert np.abs(xi).max() > 0.8
    assert 0.24 < xi.std() < 0.28


def test_noise_mean_is_zero():
    # 10⁶ points in a 4 m box with 10 mm blocks: 6.4·10⁷ cells ≫ points, so the samples are
    # nearly independent and the standard error is std/√n ≈ 2.6e-4; allow 5 standard errors.
    x, _ = random_cloud(np.random.default_rng(1), 1_000_000, 2000.0)
    xi = perlin_noise(x, 10.0, seed=6)
    assert abs(xi.mean()) < 5.0 * xi.std() / np.sqrt(len(xi))


def test_correlation_decreases_with_lag():
    block = 10.0
    x, e = random_cloud(np.random.default_rng(2), 100_000, 1000.0)
    near = lag_correlation(x, e, 0.25 * block, block, seed=7)
    far = lag_correlation(x, e, 2.0 * block, block, seed=7)
    # Measured 0.80 and 0.00; the standard error of r with 10⁵ points is ~0.003.
    assert near > 0.7
    assert abs(far) < 0.05
    assert near > far + 0.6


def half_correlation_lag(block: float, seed: int, rng: np.random.Generator) -> float:
    """Lag (mm) at which the correlation first falls below 0.5, interpolated linearly."""
    x, e = random_cloud(rng, 50_000, 100.0 * block)
    lags = np.arange(0.1, 1.01, 0.05) * 10.0  # the same mm grid for every block size
    lags = lags[lags <= 1.2 * block]
    r = np.array([lag_correlation(x, e, h, block, seed) for h in lags])
    i = int(np.flatnonzero(r < 0.5)[0])
    return float(np.interp(0.5, [r[i], r[i - 1]], [lags[i], lags[i - 1]]))


def test_correlation_length_scales_with_block_size():
    rng = np.random.default_rng(3)
    small = half_correlation_lag(5.0, seed=8, rng=rng)
    large = half_correlation_lag(10.0, seed=9, rng=rng)  # another seed and another cloud
    assert 0.3 * 5.0 < small < 0.6 * 5.0  # documented: 0.44·block
    assert large / small == pytest.approx(2.0, rel=0.25)


# --- Heterogeneity fields -----------------------------------------------------------------


def test_diffusion_and_gate_scale_statistics(heart4):
    het = make_heterogeneity(heart4.positions, 0.3, 0.0, rng=11)
    for c in (het.diffusion_scale, het.gate_scale):
        assert c.shape == (heart4.n_particles,)
        assert np.all(c > 0.0)
        assert c.min() >= 1.0 - 0.3 and c.max() <= 1.0 + 0.3
        # A heart holds only ~160 independent noise samples at 15 mm blocks (measured: the
        # correlation of two independent fields has spread 0.08), so std(mean ξ) ≈ 0.26/√160
        # = 0.02 and std(mean c) ≈ 0.006 at ξ_h = 0.3 (0.005 over 50 seeds); allow 5σ.
        assert abs(c.mean() - 1.0) < 0.03
        # std(c)/ξ_h = std(ξ) on this heart: measured 0.24–0.28 over 50 seeds.
        assert 0.2 < c.std() / 0.3 < 0.32


def test_scale_is_linear_in_xi_h(heart4):
    # Same rng → same seeds → same realisation ξ, so c − 1 = ξ_h ξ exactly: the std ratio is
    # the ξ_h ratio up to float64 rounding of 1 + ξ_h ξ (relative ~1e-15/(ξ_h·std ξ)).
    weak = make_heterogeneity(heart4.positions, 0.1, 0.0, rng=12)
    strong = make_heterogeneity(heart4.positions, 0.3, 0.0, rng=12)
    for a, b in (
        (weak.diffusion_scale, strong.diffusion_scale),
        (weak.gate_scale, strong.gate_scale),
    ):
        assert np.std(b) / np.std(a) == pytest.approx(3.0, rel=1e-12)
        np.testing.assert_allclose((b - 1.0) / 0.3, (a - 1.0) / 0.1, rtol=0, atol=1e-13)
    none = make_heterogeneity(heart4.positions, 0.0, 0.0, rng=12)
    assert np.all(none.diffusion_scale == 1.0) and np.all(none.gate_scale == 1.0)


def test_scale_stays_positive_up_to_the_bound(heart4):
    het = make_heterogeneity(heart4.positions, 0.999, 0.0, rng=13)
    assert het.diffusion_scale.min() > 0.0 and het.gate_scale.min() > 0.0


def scar_noise(het, positions) -> np.ndarray:
    return perlin_noise(positions, het.scar_block_size, het.seeds[2])


def test_realisations_are_independent_on_a_large_cloud():
    # 240 mm box, 15 mm blocks: ~4000 blocks, so r between independent fields has a spread of
    # ~0.02 (measured 0.08 on a 150 mL heart); |r| < 0.1 is then ≥ 5σ.
    x, _ = random_cloud(np.random.default_rng(4), 60_000, 120.0)
    het = make_heterogeneity(x, 0.2, 0.1, rng=14)
    fields = (het.diffusion_scale, het.gate_scale, scar_noise(het, x))
    r = np.corrcoef(np.stack(fields))
    assert np.all(np.abs(r[np.triu_indices(3, 1)]) < 0.1)
    assert len(set(het.seeds)) == 3


def test_realisations_are_independent_on_the_heart(heart4):
    # On one heart r has a spread of 0.08 (see above), so test the mean over 30 hearts' worth
    # of draws: standard error 0.08/√30 = 0.015, allow 0.05. Control: same seed gives r = 1.
    x = heart4.positions
    r_dg, r_ds = [], []
    for seed in range(30):
        het = make_heterogeneity(x, 0.2, 0.1, rng=seed)
        r_dg.append(np.corrcoef(het.diffusion_scale, het.gate_scale)[0, 1])
        r_ds.append(np.corrcoef(het.diffusion_scale, scar_noise(het, x))[0, 1])
    for r in (np.array(r_dg), np.array(r_ds)):
        assert abs(r.mean()) < 0.05
        assert np.sqrt(np.mean(r**2)) < 0.15  # rms: measured 0.08
    same = perlin_noise(x, DEFAULT_BLOCK_SIZE, het.seeds[0])
    assert np.corrcoef(same, het.diffusion_scale)[0, 1] == pytest.approx(1.0, abs=1e-12)


def test_provenance_reproduces_the_fields(heart4):
    x = heart4.positions
    het = make_heterogeneity(x, 0.25, 0.1, rng=15, volume=heart4.volume)
    info = json.loads(json.dumps(het.provenance()))
    assert info["xi_h"] == 0.25 and info["p_scar"] == 0.1
    assert info["block_size_mm"] == DEFAULT_BLOCK_SIZE
    assert info["scar_block_size_mm"] == DEFAULT_SCAR_BLOCK_SIZE
    assert info["scar_by_volume"] is True
    s = info["seeds"]
    np.testing.assert_array_equal(
        1.0 + 0.25 * perlin_noise(x, DEFAULT_BLOCK_SIZE, s["diffusion"]), het.diffusion_scale
    )
    np.testing.assert_array_equal(
        1.0 + 0.25 * perlin_noise(x, DEFAULT_BLOCK_SIZE, s["gate"]), het.gate_scale
    )
    xi_scar = perlin_noise(x, DEFAULT_SCAR_BLOCK_SIZE, s["scar"])
    assert xi_scar[het.scar].min() == info["scar_noise_threshold"]
    assert xi_scar[het.scar].min() >= xi_scar[~het.scar].max()  # a threshold on the noise
    assert not het.diffusion_scale.flags.writeable


# --- Scar -----------------------------------------------------------------------------------


@pytest.mark.parametrize("p_scar", [0.0, 0.05, 0.2, 0.5])
def test_scar_fraction_by_count_and_by_volume(p_scar):
    rng = np.random.default_rng(5)
    x = lattice(2.0, n=8) + rng.normal(scale=0.3, size=(17**3, 3))
    volume = rng.uniform(0.5, 2.0, len(x))  # unequal volumes, mm³
    by_count = make_heterogeneity(x, 0.1, p_scar, rng=16)
    n_scar = int(by_count.scar.sum())
    assert p_scar * len(x) <= n_scar < p_scar * len(x) + 1  # within one particle
    by_volume = make_heterogeneity(x, 0.1, p_scar, rng=16, volume=volume)
    f = by_volume.scar_fraction(volume)
    assert p_scar <= f + 1e-12
    assert f < p_scar + volume[by_volume.scar].max(initial=0.0) / volume.sum() + 1e-12
    if p_scar == 0.0:
        assert not by_count.scar.any() and not by_volume.scar.any()
    else:
        assert n_scar > 0 and by_volume.scar.any()


def test_all_scar_and_ties():
    x = np.zeros((6, 3))  # every noise value equal: ties broken by index, lower first
    assert make_heterogeneity(x, 0.1, 1.0, rng=0).scar.all()
    mask = select_top_fraction(np.zeros(6), 0.5)
    np.testing.assert_array_equal(mask, [True, True, True, False, False, False])
    weighted = select_top_fraction([3.0, 2.0, 1.0, 0.0], 0.5, weights=[1.0, 1.0, 6.0, 2.0])
    np.testing.assert_array_equal(weighted, [True, True, True, False])  # 2/10 < 0.5 ≤ 8/10


def neighbour_stats(mask: np.ndarray, neighbours: list[list[int]]) -> tuple[float, float]:
    """Among scar particles: fraction with a scar neighbour; mean scar fraction of neighbours."""
    has, frac = [], []
    for i in np.flatnonzero(mask):
        others = [j for j in neighbours[i] if j != i]
        has.append(mask[others].any())
        frac.append(mask[others].mean())
    return float(np.mean(has)), float(np.mean(frac))


@pytest.mark.parametrize("p_scar", [0.05, 0.1])
def test_scar_is_spatially_coherent(heart4, p_scar):
    x = heart4.positions
    neighbours = cKDTree(x).query_ball_point(x, 1.5 * heart4.dp)  # up to 18 lattice neighbours
    scar = make_heterogeneity(x, 0.2, p_scar, rng=17, volume=heart4.volume).scar
    chosen = np.random.default_rng(6).choice(len(x), int(scar.sum()), replace=False)
    random = np.zeros(len(x), dtype=bool)
    random[chosen] = True
    has_p, frac_p = neighbour_stats(scar, neighbours)
    has_r, frac_r = neighbour_stats(random, neighbours)
    # Measured over 10 seeds: Perlin ≥ 0.96 / ≥ 0.49; random ≤ 0.73 / ≈ p_scar.
    assert has_p > 0.9 and has_p > has_r + 0.2
    assert frac_p > 0.4 and frac_r < 2.5 * p_scar


def test_reproducible_and_seed_dependent(heart4):
    x = heart4.positions
    a = make_heterogeneity(x, 0.2, 0.1, rng=18)
    b = make_heterogeneity(x, 0.2, 0.1, rng=np.random.default_rng(18))
    for field in ("diffusion_scale", "gate_scale", "scar"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert a.seeds == b.seeds
    c = make_heterogeneity(x, 0.2, 0.1, rng=19)
    assert c.seeds != a.seeds
    assert not np.array_equal(c.diffusion_scale, a.diffusion_scale)
    assert not np.array_equal(c.gate_scale, a.gate_scale)
    assert not np.array_equal(c.scar, a.scar)
    # A Generator is advanced: the next draw from it is a new realisation.
    gen = np.random.default_rng(18)
    first, second = (make_heterogeneity(x, 0.2, 0.1, rng=gen) for _ in range(2))
    assert first.seeds == a.seeds and second.seeds != a.seeds
    # The seeds are drawn in a fixed order, whatever p_scar: no scar leaves the fields as is.
    d = make_heterogeneity(x, 0.2, 0.0, rng=18)
    np.testing.assert_array_equal(d.diffusion_scale, a.diffusion_scale)
    assert d.seeds == a.seeds and not d.scar.any()


# --- Bad input ------------------------------------------------------------------------------

GOOD = np.zeros((4, 3))


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"xi_h": 1.5}, ["xi_h = 1.5", "≤ 0", "0 ≤ xi_h < 1"]),
        ({"xi_h": 1.0}, ["xi_h = 1.0", "≤ 0"]),
        ({"xi_h": -0.1}, ["xi_h = -0.1", "≥ 0"]),
        ({"xi_h": float("nan")}, ["xi_h = nan"]),
        ({"p_scar": 1.2}, ["p_scar = 1.2", "[0, 1]"]),
        ({"p_scar": -0.01}, ["p_scar = -0.01", "[0, 1]"]),
        ({"block_size": 0.0}, ["block_size = 0.0", "positive"]),
        ({"block_size": -5.0}, ["block_size = -5.0", "positive"]),
        ({"scar_block_size": float("inf")}, ["scar_block_size = inf", "positive"]),
        ({"positions": np.zeros((4, 2))}, ["positions", "(N, 3)"]),
        ({"positions": np.zeros((0, 3))}, ["positions", "(N, 3)"]),
        ({"positions": np.array([[0.0, np.nan, 0.0]])}, ["positions", "NaN"]),
        ({"volume": np.ones(3)}, ["volume", "shape"]),
        ({"volume": np.array([1.0, 1.0, 0.0, 1.0])}, ["volume", "positive"]),
    ],
)
def test_bad_input_is_a_one_line_error(kwargs, words):
    args = {"positions": GOOD, "xi_h": 0.2, "p_scar": 0.1, "rng": 0, **kwargs}
    with pytest.raises(Mech2epError) as err:
        make_heterogeneity(**args)
    message = str(err.value)
    assert "\n" not in message
    for word in words:
        assert word in message


@pytest.mark.parametrize(
    ("args", "word"),
    [
        ((GOOD, 0.0, 1), "block_size"),
        ((GOOD, 10.0, 2**40), "seed"),
        ((GOOD, 10.0, 1.5), "seed"),
        ((np.zeros(3), 10.0, 1), "positions"),
    ],
)
def test_bad_noise_input(args, word):
    with pytest.raises(Mech2epError, match=word):
        perlin_noise(*args)

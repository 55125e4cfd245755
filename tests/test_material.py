"""The Holzapfel–Ogden law and the active tension ODE against exact results (kPa, ms)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mech2ep.errors import Mech2epError
from mech2ep.sim.active import TIME_UNIT_MS, ActiveTension
from mech2ep.sim.material import MATERIALS, bulk_modulus, pk1_stress, strain_energy
from shapes import random_frames

BULK = bulk_modulus(10.0)  # the default K, 3333 kPa


def random_f(n: int, rng: np.random.Generator, scale: float = 0.15) -> np.ndarray:
    """n random deformation gradients near I with det F > 0."""
    f = np.eye(3) + scale * rng.standard_normal((n, 3, 3))
    assert (np.linalg.det(f) > 0).all()
    return f


def along(n: int, *vector: float) -> np.ndarray:
    return np.tile(np.asarray(vector, float), (n, 1))


@pytest.mark.parametrize("name", MATERIALS)
def test_reference_state_is_stress_free(name: str) -> None:
    rng = np.random.default_rng(0)
    fiber, sheet = random_frames(5, rng)
    eye = np.tile(np.eye(3), (5, 1, 1))
    for k_a in (0.8, 1.0, 1.2):
        m = MATERIALS[name].scaled(k_a)
        assert np.abs(pk1_stress(eye, fiber, sheet, m, BULK)).max() < 1e-12
        assert np.abs(strain_energy(eye, fiber, sheet, m, BULK)).max() < 1e-12


@pytest.mark.parametrize("name", MATERIALS)
@pytest.mark.parametrize("bulk", [10.0, BULK])
def test_stress_is_the_derivative_of_the_energy(name: str, bulk: float) -> None:
    """P = ∂W/∂F by central differences (step 1e-6) on random F, relative 1e-6."""
    rng = np.random.default_rng(1)
    n = 20
    f = random_f(n, rng)
    fiber, sheet = random_frames(n, rng)
    m = MATERIALS[name]
    p = pk1_stress(f, fiber, sheet, m, bulk)
    h = 1e-6
    numeric = np.empty_like(p)
    for a in range(3):
        for b in range(3):
            step = np.zeros((3, 3))
            step[a, b] = h
            up = strain_energy(f + step, fiber, sheet, m, bulk)
            down = strain_energy(f - step, fiber, sheet, m, bulk)
            numeric[:, a, b] = (up - down) / (2 * h)
    scale = np.abs(p).max(axis=(1, 2))[:, None, None]
    assert np.abs(numeric - p).max() < 1e-6 * scale.max()
    assert (np.abs(numeric - p) / scale).max() < 1e-6


@pytest.mark.parametrize("name", MATERIALS)
def test_frame_indifference(name: str) -> None:
    """P(QF) = Q P(F) for rotations Q, with active tension too."""
    rng = np.random.default_rng(2)
    n = 10
    f = random_f(n, rng, 0.2)
    fiber, sheet = random_frames(n, rng)
    q, _ = np.linalg.qr(rng.standard_normal((n, 3, 3)))
    q *= np.sign(np.linalg.det(q))[:, None, None]  # proper rotations
    tension = rng.uniform(0, 10, n)
    m = MATERIALS[name]
    p = pk1_stress(f, fiber, sheet, m, BULK, tension)
    rotated = pk1_stress(q @ f, fiber, sheet, m, BULK, tension)
    assert np.abs(rotated - q @ p).max() < 1e-10 * np.abs(p).max()
    w = strain_energy(f, fiber, sheet, m, BULK)
    assert np.allclose(strain_energy(q @ f, fiber, sheet, m, BULK), w, rtol=1e-12)


@pytest.mark.parametrize("name", MATERIALS)
@pytest.mark.parametrize("stretch", [0.9, 1.05, 1.1, 1.2])
def test_incompressible_uniaxial_closed_form(name: str, stretch: float) -> None:
    """F = diag(λ, λ^-½, λ^-½), f₀ = e₁, s₀ = e₂ (J = 1): σ₁₁ − σ₂₂ of docs/models.md exactly."""
    m = MATERIALS[name]
    lam = stretch
    f = np.diag([lam, lam**-0.5, lam**-0.5])[None]
    p = pk1_stress(f, along(1, 1, 0, 0), along(1, 0, 1, 0), m, BULK)
    sigma = p[0] @ f[0].T
    l2 = lam**2
    matrix = m.a * math.exp(m.b * (l2 + 2 / lam - 3)) * (l2 - 1 / lam)
    fibre = sheet = 0.0
    if lam > 1:  # the fibre term acts in tension only ...
        fibre = 2 * m.a_f * (l2 - 1) * l2 * math.exp(m.b_f * (l2 - 1) ** 2)
    else:  # ... and the sheets, stretched laterally (I₄s = 1/λ), add to σ₂₂ only
        es = 1 / lam - 1
        sheet = 2 * m.a_s * es * math.exp(m.b_s * es**2) / lam
    assert sigma[0, 0] - sigma[1, 1] == pytest.approx(matrix + fibre - sheet, rel=1e-10)
    assert sigma[1, 1] - sigma[2, 2] == pytest.approx(sheet, abs=1e-10 * abs(matrix))


@pytest.mark.parametrize("name", MATERIALS)
@pytest.mark.parametrize("gamma", [0.05, 0.1, 0.2, 0.3])
def test_simple_shear_closed_form(name: str, gamma: float) -> None:
    """F = I + γ e₁⊗e₂ (J = 1): P₁₂ = σ₁₂ = aγe^{bγ²} + 2a_sγ³e^{b_sγ⁴} + a_fsγe^{b_fsγ²}."""
    m = MATERIALS[name]
    f = np.eye(3)[None].copy()
    f[0, 0, 1] = gamma
    p = pk1_stress(f, along(1, 1, 0, 0), along(1, 0, 1, 0), m, BULK)
    g2 = gamma**2
    expected = (
        m.a * gamma * math.exp(m.b * g2)
        + 2 * m.a_s * gamma**3 * math.exp(m.b_s * g2**2)
        + m.a_fs * gamma * math.exp(m.b_fs * g2)
    )
    sigma = p[0] @ f[0].T
    assert sigma[0, 1] == pytest.approx(expected, rel=1e-12)
    assert sigma[1, 0] == pytest.approx(expected, rel=1e-12)  # σ symmetric
    assert p[0, 0, 1] == pytest.approx(expected, rel=1e-12)


def test_active_stress_is_tension_along_the_current_fibre() -> None:
    """P_a = T F f₀⊗f₀: Cauchy σ_a = T f⊗f / J with f = F f₀."""
    rng = np.random.default_rng(3)
    f = random_f(4, rng)
    fiber, sheet = random_frames(4, rng)
    m = MATERIALS["wang"]
    tension = np.array([0.0, 1.0, 5.0, 12.0])
    total = pk1_stress(f, fiber, sheet, m, BULK, tension)
    active = total - pk1_stress(f, fiber, sheet, m, BULK)
    ff = np.einsum("nab,nb->na", f, fiber)
    sigma = np.einsum("nab,ncb->nac", active, f) / np.linalg.det(f)[:, None, None]
    expected = tension[:, None, None] * np.einsum("na,nb->nab", ff, ff)
    expected /= np.linalg.det(f)[:, None, None]
    assert np.abs(sigma - expected).max() < 1e-14 * np.abs(total).max()  # round-off of total


def test_inverted_deformation_is_refused() -> None:
    f = np.tile(np.eye(3), (3, 1, 1))
    f[1, 2, 2] = -0.5
    with pytest.raises(Mech2epError, match="at 1"):
        pk1_stress(f, along(3, 1, 0, 0), along(3, 0, 1, 0), MATERIALS["goktepe"], BULK)


def test_bulk_modulus_and_scaling() -> None:
    assert bulk_modulus(10.0, 0.4995) == pytest.approx(10.0 / (3 * 0.001))
    m = MATERIALS["eriksson"].scaled(0.8)
    assert (m.a, m.a_fs, m.b) == pytest.approx((0.8 * 0.333, 0.8 * 0.417, 9.242))
    with pytest.raises(Mech2epError):
        bulk_modulus(10.0, 0.5)


# ---- active tension ------------------------------------------------------------------------
def test_rate_limits() -> None:
    """ε(0) = ε₀/12.9 ms⁻¹ at rest, ε(1) = ε∞/12.9 ms⁻¹ when excited (rates per AP time unit)."""
    active = ActiveTension()
    rest, excited = active.rate(np.array([0.0, 1.0]))
    assert rest == pytest.approx(active.eps_0 / TIME_UNIT_MS, rel=1e-12)
    assert excited == pytest.approx(active.eps_inf / TIME_UNIT_MS, rel=1e-12)
    assert TIME_UNIT_MS == 12.9


@pytest.mark.parametrize("u", [0.0, 0.04, 0.05, 0.3, 1.0])
def test_tension_step_is_the_exact_solution_for_fixed_voltage(u: float) -> None:
    """One step of any length equals the ODE dT/dt = ε(u)(k_T u − T)/τ solved to 1e-12."""
    active = ActiveTension(k_t=10.0)
    volt = np.array([u])
    t0 = np.array([3.0])
    rate = float(active.rate(volt)[0])
    ode = solve_ivp(
        lambda t, y: rate * (active.k_t * u - y),
        (0.0, 250.0),
        t0,
        rtol=1e-12,
        atol=1e-12,
        t_eval=[1.0, 40.0, 250.0],
    )
    for k, dt in enumerate((1.0, 40.0, 250.0)):
        assert active.step(t0, volt, dt)[0] == pytest.approx(ode.y[0, k], rel=1e-9, abs=1e-10)
    # and many small steps are one big step (the step is exact, not just stable)
    small = t0.copy()
    for _ in range(250):
        small = active.step(small, volt, 1.0)
    assert small[0] == pytest.approx(active.step(t0, volt, 250.0)[0], rel=1e-12)

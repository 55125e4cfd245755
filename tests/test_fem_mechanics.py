"""Quasi-static FEM mechanics (mech2ep.fem.material, .active, .mechanics), each check against an
independent reference: closed forms, complex-step and finite differences, affine patch fields."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mech2ep.errors import Mech2epError
from mech2ep.fem import material as mt
from mech2ep.fem.active import TIME_UNIT_MS, active_rate, active_tension_step
from mech2ep.fem.box import box_mesh
from mech2ep.fem.mechanics import MechanicsOptions, QuasiStaticSolid, active_bar
from mech2ep.verify.fem import patch_test, simple_shear, uniaxial_extension

RNG = np.random.default_rng(7)


def _frames(m: int) -> tuple[np.ndarray, np.ndarray]:
    f0 = RNG.standard_normal((m, 3))
    f0 /= np.linalg.norm(f0, axis=1)[:, None]
    s0 = RNG.standard_normal((m, 3))
    s0 -= (s0 * f0).sum(1)[:, None] * f0
    return f0, s0 / np.linalg.norm(s0, axis=1)[:, None]


def _solid(nodes, tets, fibre, sheet, **kw) -> QuasiStaticSolid:
    n = len(nodes)
    base = kw.pop("base", np.zeros(n, bool))
    return QuasiStaticSolid(
        nodes, tets, np.tile(fibre, (n, 1)), np.tile(sheet, (n, 1)), base, MechanicsOptions(**kw)
    )


@pytest.mark.parametrize("name", list(mt.MATERIALS))
def test_reference_state_is_stress_free(name: str) -> None:
    """(1) P(I) = 0 to round-off, with and without the element volumetric term."""
    f0, s0 = _frames(20)
    eye = np.tile(np.eye(3), (20, 1, 1))
    m = mt.get_material(name)
    assert np.abs(mt.pk1(eye, f0, s0, m)).max() < 1e-13
    assert np.abs(mt.pk1(eye, f0, s0, m, kappa=3333.0)).max() < 1e-12


def test_tangent_matches_complex_step_and_differences() -> None:
    """(2) closed-form ∂P/∂F vs complex step (1e-10) and central differences of P (1e-6);
    P vs central differences of W (1e-6)."""
    f0, s0 = _frames(50)
    f = np.eye(3) + 0.2 * RNG.standard_normal((50, 3, 3))
    t = RNG.uniform(0, 60, 50)
    m = mt.get_material("goktepe").scaled(1.1)
    for kappa in (None, 3333.0):
        p, a = mt.pk1_tangent(f, f0, s0, m, t, kappa)
        p_c, a_c = mt.pk1_tangent_complex(f, f0, s0, m, t, kappa)
        assert np.abs(p - p_c).max() <= 1e-12 * np.abs(p).max()
        assert np.abs(a - a_c).max() <= 1e-10 * np.abs(a).max()
        h = 1e-6
        for k in range(3):
            for q in range(3):
                e = np.zeros((3, 3))
                e[k, q] = h
                dp = (mt.pk1(f + e, f0, s0, m, t, kappa) - mt.pk1(f - e, f0, s0, m, t, kappa)) / (
                    2 * h
                )
                assert np.abs(dp - a[:, :, :, k, q]).max() <= 1e-6 * np.abs(a).max()
                dw = mt.strain_energy(f + e, f0, s0, m, t, kappa) - mt.strain_energy(
                    f - e, f0, s0, m, t, kappa
                )
                assert np.abs(dw / (2 * h) - p[:, k, q]).max() <= 1e-6 * np.abs(p).max()


@pytest.mark.parametrize(
    ("volumetric", "damping"),
    [("nodal", {}), ("element", {}), ("nodal", {"drag": 0.3, "viscosity": 10.0})],
)
def test_global_residual_and_tangent_against_differences(volumetric: str, damping: dict) -> None:
    """(2) assembled residual = ∂Π/∂u and tangent = ∂R/∂u by central differences (1e-6);
    with damping, Π includes the backward-Euler drag and viscosity terms of one 20 ms step."""
    nodes, tets = box_mesh((3.0, 2.0, 2.0), (3, 2, 2))
    n = len(nodes)
    solid = _solid(
        nodes,
        tets,
        [0.8, 0.6, 0.0],
        [-0.6, 0.8, 0.0],
        boundary="elastic",
        base=nodes[:, 2] == 0,
        volumetric=volumetric,
        **damping,
    )
    if damping:
        solid.solve(np.zeros(n), interval=20.0)  # sets the step: from u = 0 over 20 ms
        solid.u = 0.05 * RNG.standard_normal((n, 3))  # the damping's reference displacement
        solid.solve(np.zeros(n), interval=20.0)
        assert np.abs(solid.residual()).max() < 1e-6  # an equilibrium of the damped step
        solid._u_last = 0.05 * RNG.standard_normal(3 * n)
    u = 0.08 * RNG.standard_normal(3 * n)
    t = RNG.uniform(0, 40, len(solid.tets))
    r = solid.residual(u, t)
    h = 1e-6
    grad = np.array(
        [(solid.energy(u + h * e, t) - solid.energy(u - h * e, t)) / (2 * h) for e in np.eye(3 * n)]
    )
    assert np.abs(grad - r).max() <= 1e-6 * np.abs(r).max()
    v = RNG.standard_normal(3 * n)
    fd = (solid.residual(u + h * v, t) - solid.residual(u - h * v, t)) / (2 * h)
    assert np.abs(fd - solid.tangent_product(v, u, t)).max() <= 1e-6 * np.abs(fd).max()


def test_patch_test_reproduces_affine_field() -> None:
    """(3) affine displacement on the boundary of a jittered box, uniform tension: the interior
    nodes reproduce it to 1e-8 relative (verify fem's case)."""
    case = patch_test()
    assert case.rel_error <= 1e-8


@pytest.mark.parametrize("lam", [1.1, 1.2])
def test_uniaxial_extension_closed_form(lam: float) -> None:
    """(4) fibre-aligned block pulled to λ, lateral faces free: σ₁₁ from the end reaction over
    the current area vs the incompressible closed form σ₁₁ − σ₂₂ (σ₂₂ = 0), within 1 %."""
    case = uniaxial_extension(lam)
    assert abs(case.rel_error) < 0.01
    assert case.reference > 0 and case.value > 0


def test_simple_shear_closed_form() -> None:
    """(4) simple shear F = I + γ e₁⊗e₂ (J = 1) with f₀ = e₁, s₀ = e₂: the top-face shear
    reaction over the area vs σ₁₂ = aγe^{bγ²} + 2a_sγ³e^{b_sγ⁴} + a_fsγe^{b_fsγ²} (exact: I₄f = 1,
    I₄s = 1 + γ², I₈ = γ, Ī₁ − 3 = γ²; σ₁₂ = P₁₂ here), to 1e-8."""
    case = simple_shear(0.3)
    assert abs(case.rel_error) < 1e-8


def test_contracting_block_keeps_volume() -> None:
    """(5) 100 kPa along the fibres, the end face clamped: |ΔV/V| ≤ 1 %; with the minimal
    supports the contraction is homogeneous: the same stretch at h and h/2 (1e-6)."""
    clamped = active_bar(2.0, 100.0, "clamped", length=16.0, width=4.0)
    assert abs(clamped["volume_change"]) <= 0.01
    assert clamped["stretch"] < 0.75
    coarse = active_bar(2.0, 100.0, "minimal", length=16.0, width=4.0)
    fine = active_bar(1.0, 100.0, "minimal", length=16.0, width=4.0)
    assert abs(coarse["stretch"] - fine["stretch"]) < 1e-6
    assert abs(fine["volume_change"]) <= 0.01


def _cantilever(h: float, volumetric: str) -> float:
    length, width = 12.0, 3.0
    counts = (round(length / h), round(width / h), round(width / h))
    nodes, tets = box_mesh((length, width, width), counts)
    c = math.cos(math.pi / 4)
    solid = _solid(
        nodes,
        tets,
        [c, 0.0, c],
        [-c, 0.0, c],
        boundary="elastic",
        base_stiffness=0.0,
        volumetric=volumetric,
    )
    mask = np.zeros((len(nodes), 3), bool)
    mask[np.isclose(nodes[:, 0], 0)] = True
    solid.prescribe(mask)
    for t in (2.5, 5.0):
        solid.solve(np.full(len(nodes), t))
    return float(solid.u[np.isclose(nodes[:, 0], length), 2].mean())


@pytest.mark.slow
def test_nodal_pressure_does_not_lock() -> None:
    """(6) clamped block, tension 5 kPa along a fibre at 45° in the x–z plane: the end's u_z
    at h and h/2 agree within 5 % for the nodal-averaged J; the plain P1 penalty is markedly
    stiffer (measured: nodal 3.228 → 3.333 mm, +3.2 %; plain 2.712 → 2.889 mm, 19 % and 13 %
    below; the active contraction is nearly isochoric by itself, so the locking is moderate)."""
    nodal = [_cantilever(h, "nodal") for h in (1.0, 0.5)]
    plain = [_cantilever(h, "element") for h in (1.0, 0.5)]
    assert abs(nodal[1] / nodal[0] - 1) < 0.05
    assert abs(plain[0]) < 0.9 * abs(nodal[1]) and abs(plain[1]) < 0.9 * abs(nodal[1])
    assert abs(plain[1] / plain[0] - 1) > abs(nodal[1] / nodal[0] - 1)


def test_horizontal_boundary() -> None:
    """(7) horizontal: u_z = 0 on the base (1e-12), zero mean horizontal displacement and mean
    rotation about z of the base (1e-10 relative), equilibrium at the gauge pins (1e-7)."""
    nodes, tets = box_mesh((4.0, 4.0, 3.0), (4, 4, 3))
    n = len(nodes)
    ang = np.deg2rad(-50 + 100 * nodes[:, 2] / 3.0)
    fibre = np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1)
    sheet = np.stack([-np.sin(ang), np.cos(ang), 0 * ang], 1)
    base = np.isclose(nodes[:, 2], 0)
    solid = QuasiStaticSolid(
        nodes, tets, fibre, sheet, base, MechanicsOptions(boundary="horizontal")
    )
    for t in (2.0, 4.0):
        solid.solve(np.full(n, t))
    ub = solid.u[base]
    scale = np.abs(solid.u).max()
    assert scale > 0.05
    assert np.abs(ub[:, 2]).max() <= 1e-12
    assert np.abs(ub[:, :2].mean(axis=0)).max() <= 1e-10 * scale
    rel = nodes[base, :2] - nodes[base, :2].mean(axis=0)
    assert (
        abs(np.sum(rel[:, 0] * ub[:, 1] - rel[:, 1] * ub[:, 0]))
        <= 1e-10 * scale * np.abs(rel).sum()
    )
    force = solid.forces()["internal"]
    free = force.copy()
    free[base, 2] = 0.0
    assert np.abs(free).max() <= 1e-7 * np.abs(force[base, 2]).max()


def test_elastic_boundary_reactions_balance() -> None:
    """(7) elastic: the springs' net force and moment vanish (no other load), 1e-7 relative."""
    nodes, tets = box_mesh((4.0, 4.0, 3.0), (4, 4, 3))
    n = len(nodes)
    fibre = np.tile([0.6, 0.8, 0.0], (n, 1))
    sheet = np.tile([-0.8, 0.6, 0.0], (n, 1))
    base = np.isclose(nodes[:, 2], 0)
    solid = QuasiStaticSolid(nodes, tets, fibre, sheet, base, MechanicsOptions(boundary="elastic"))
    for t in (2.0, 4.0):
        solid.solve(np.full(n, t))
    spring = solid.forces()["spring"]
    total = np.abs(spring).sum()
    assert total > 0
    assert np.abs(spring.sum(axis=0)).max() <= 1e-7 * total
    x = nodes + solid.u
    assert np.abs(np.cross(x, spring).sum(axis=0)).max() <= 1e-7 * total * np.ptp(x)


def test_active_tension_exact_step() -> None:
    """Exact step vs a fine explicit Euler integration of dT/dt = ε(u)(k_T u − T)/12.9."""
    u = np.array([0.0, 0.02, 0.05, 0.3, 1.0])
    ta = np.array([50.0, 10.0, 0.0, 5.0, 0.0])
    dt, steps = 20.0, 200000
    ref = ta.copy()
    for _ in range(steps):
        ref += dt / steps * active_rate(u) / TIME_UNIT_MS * (100.0 * u - ref)
    assert np.allclose(active_tension_step(ta, u, dt, 100.0), ref, rtol=1e-4, atol=1e-6)
    assert active_rate(np.array([1.0]))[0] == pytest.approx(0.1, rel=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"material": "steel"}, "material"),
        ({"young": -1.0}, "young"),
        ({"poisson": 0.5}, "poisson"),
        ({"boundary": "glued"}, "boundary"),
    ],
)
def test_bad_options(kwargs: dict, word: str) -> None:
    """(8) one-line Mech2epError naming the parameter."""
    with pytest.raises(Mech2epError) as err:
        MechanicsOptions(**kwargs)
    assert word in str(err.value) and "\n" not in str(err.value)


def test_damped_motion_is_backward_euler_of_the_relaxation() -> None:
    """(7) drag and viscosity: a block whose fibres contract under a tension switched on at t = 0
    relaxes towards the quasi-static equilibrium (for a 12 mm block within ~2 ms; a heart's
    relaxation time is longer by its size squared). Backward Euler is first order: the
    positions at 2 ms from 8, 16 and 32 steps differ by a ratio of 2 (1.7-2.3); the motion lags
    the quasi-static one there and has reached it (1e-3 of its size) after 200 ms."""
    nodes, tets = box_mesh((12.0, 6.0, 6.0), (6, 3, 3))
    n = len(nodes)
    c = math.sqrt(0.5)
    base = np.isclose(nodes[:, 2], 0.0)

    def run(steps: int, until: float, **damping: float) -> np.ndarray:
        solid = _solid(nodes, tets, [c, c, 0.0], [-c, c, 0.0], base=base, **damping)
        for _ in range(steps):
            x = solid.solve(np.full(n, 6.0), interval=until / steps)
        return x - nodes

    static = run(1, 1.0)
    damped = {k: run(k, 2.0, drag=0.3, viscosity=10.0) for k in (8, 16, 32)}
    d1 = np.abs(damped[8] - damped[16]).max()
    d2 = np.abs(damped[16] - damped[32]).max()
    assert 1.7 < d1 / d2 < 2.3, (d1, d2)
    size = np.abs(static).max()
    assert np.abs(damped[32]).max() < 0.95 * size  # it lags
    late = run(20, 200.0, drag=0.3, viscosity=10.0)
    assert np.abs(late - static).max() < 1e-3 * size

"""Checks users run to trust the mechanics solver (``mech2ep verify mechanics``).

Units: mm, ms, kPa; density in kPa·ms²/mm². Every case builds its own body on a cubic lattice
(fibres along e₁, sheets along e₂ unless stated) and compares the SPH solid of
:mod:`mech2ep.sim.solid` with a reference that does not use it (the heart, with
physiological ranges):

1. **patch test** — an affine displacement u = (A − I)X: the SPH deformation gradient must be
   A at every particle and the internal force must vanish wherever the kernel supports of a
   particle and of all its neighbours are full;
2. **uniaxial fibre stretch** — F = diag(λ, λ_t, λ_t), λ_t making the lateral Cauchy stress
   vanish, against the closed form of the incompressible law (docs/models.md), every Table 2 set;
3. **simple shear** — F = I + γ e₁⊗e₂ against σ₁₂ = aγe^{bγ²} + 2a_sγ³e^{b_sγ⁴} + a_fsγe^{b_fsγ²}
   (J = 1, so P₁₂ = σ₁₂ with no pressure in it);
4. **cantilever under gravity** — an isotropic test material, dynamic relaxation to
   equilibrium, tip deflection against Timoshenko beam theory at two or three spacings, with
   the error falling as dp does and the Richardson extrapolation close to the theory;
5. **active bar** — a free bar under a uniform fibre tension T_a, settled, against the
   homogeneous state in which every Cauchy stress component vanishes;
6. **heart** — a focal AP beat on template 1: peak displacement, fibre strain, LV wall
   thickening and the delay from local activation to local fibre shortening.

Cases 1–3 evaluate the solid's operators on prescribed states (no time stepping); 4 and 5 step
the solid to rest; 6 runs the coupled electromechanics. Results are the typed records of
:mod:`mech2ep.verify.results`; the figures are in docs/mechanics.md.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq, root

from mech2ep.errors import Mech2epError
from mech2ep.geometry.labels import Region, SurfaceFlag
from mech2ep.sim.coupled import Frame, run
from mech2ep.sim.electromechanics import heart_solid
from mech2ep.sim.ep import ActivationTimes, EPConfig, EPSimulation
from mech2ep.sim.material import MATERIALS, HolzapfelOgden
from mech2ep.sim.neighbours import H_OVER_DP
from mech2ep.sim.solid import SolidConfig, SPHSolid
from mech2ep.verify.results import (
    ActiveBar,
    CantileverExtrapolation,
    CantileverRun,
    HeartBeat,
    MechanicsReport,
    MechanicsTolerances,
    PatchTest,
    ShearCase,
    UniaxialCase,
)

if TYPE_CHECKING:
    from mech2ep.sim.ep import ActivationTimes, EPSimulation

#: Kernel support over particle spacing (Wendland C2: 2h, h = 1.3 dp).
SUPPORT = 2.0 * H_OVER_DP

#: Pass/fail tolerances, stated in the JSON document (their reasons: MechanicsTolerances).
TOLERANCES = MechanicsTolerances()

#: Table 2 sets with k_a = 1 and 0.8, three fibre stretches; three shears.
UNIAXIAL_K_A = (1.0, 0.8)
UNIAXIAL_STRETCHES = (1.05, 1.1, 1.15)
SHEAR_GAMMAS = (0.1, 0.2, 0.3)

#: Cantilever: length and square section, mm; test material (μ = a, b), kPa; Poisson's ratio.
BEAM_LENGTH, BEAM_HEIGHT = 40.0, 8.0
BEAM_SHEAR_MODULUS, BEAM_B, BEAM_POISSON = 10.0, 0.1, 0.3
#: Load: the Euler–Bernoulli tip deflection as a fraction of the length (linear regime).
BEAM_DEFLECTION = 0.015
#: Layers of held particles behind the clamp plane x = 0 (≥ one kernel support, 2.6 dp).
CLAMP_LAYERS = 3

#: Active bar: length and square section, mm; spacing, mm; uniform tension, kPa.
BAR_LENGTH, BAR_WIDTH, BAR_DP, BAR_TENSION = 16.0, 4.0, 1.0, 1.0

Progress = Callable[[str], None] | None
T = TypeVar("T")


# ---- bodies ---------------------------------------------------------------------------------
def lattice_box(
    counts: tuple[int, int, int],
    dp: float,
    start: tuple[int, int, int] = (0, 0, 0),
    centre_yz: bool = False,
) -> NDArray[np.float64]:
    """Cubic-lattice particle centres, (N, 3) mm: ``counts`` along x, y, z from index ``start``
    (particle k sits at (k + ½) dp); ``centre_yz`` centres the section on the x axis."""
    axes = []
    for axis, (n, k0) in enumerate(zip(counts, start, strict=True)):
        x = (np.arange(k0, k0 + n) + 0.5) * dp
        if centre_yz and axis > 0:
            x -= n * dp / 2
        axes.append(x)
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def box_solid(
    x: NDArray[np.float64],
    dp: float,
    config: SolidConfig,
    fiber: tuple[float, float, float] = (1.0, 0.0, 0.0),
    sheet: tuple[float, float, float] = (0.0, 1.0, 0.0),
    fixed: NDArray[np.bool_] | None = None,
) -> SPHSolid:
    """An SPH solid of lattice particles of volume dp³ with uniform fibres and sheets."""
    n = len(x)
    return SPHSolid(
        x,
        np.full(n, dp**3),
        np.tile(np.asarray(fiber, float), (n, 1)),
        np.tile(np.asarray(sheet, float), (n, 1)),
        dp,
        config,
        fixed=fixed,
    )


def _solid_config(**settings: Any) -> SolidConfig:
    """A SolidConfig from keywords: material names arrive as text, and SolidConfig validates
    them."""
    return SolidConfig(**settings)


def affine(x: NDArray[np.float64], a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Displacements u = (A − I) X of the affine motion x = A X, (N, 3) mm."""
    return x @ (a - np.eye(3)).T


def cauchy(f: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
    """σ = P Fᵀ / J, (N, 3, 3) kPa."""
    return np.einsum("nab,ncb->nac", p, f) / np.linalg.det(f)[:, None, None]


# ---- 1. patch test --------------------------------------------------------------------------
def patch_test(n: int = 14, dp: float = 1.0, seed: int = 0) -> PatchTest:
    """Affine motion of an n³ block (spacing dp, mm): max ‖F_i − A‖/‖A‖ and the interior
    force ratio; A drawn from ``seed``.

    The correction floor is 0.2 here (the default 0.3 clamps the edges and corners of a box,
    whose smallest moment eigenvalues are 0.28 and 0.22), so F is exact at *every* particle.
    ``net_force_rel``: max |f_i| over particles at least two kernel supports from every face
    (their neighbourhoods and their neighbours' are full), over max |f_i| of all particles
    (the boundary particles carry the traction).
    """
    rng = np.random.default_rng(seed)
    a = np.eye(3) + 0.2 * rng.standard_normal((3, 3))
    while np.linalg.det(a) <= 0.2:
        a = np.eye(3) + 0.2 * rng.standard_normal((3, 3))
    x = lattice_box((n, n, n), dp)
    solid = box_solid(x, dp, SolidConfig(correction_floor=0.2))
    f = solid.deformation_gradient(affine(x, a))
    error = np.linalg.norm(f - a, axis=(1, 2)) / np.linalg.norm(a)
    force = np.linalg.norm(solid.internal_force(solid.stress(f)), axis=1)
    margin = 2 * SUPPORT * dp
    inner = np.all((x >= margin) & (x <= n * dp - margin), axis=1)
    return PatchTest(
        particles=solid.n,
        A=tuple(tuple(row) for row in a.tolist()),
        correction_floor=0.2,
        F_rel_error=float(error.max()),
        interior_particles=int(inner.sum()),
        net_force_rel=float(force[inner].max() / force.max()),
    )


# ---- 2. uniaxial fibre stretch --------------------------------------------------------------
def uniaxial_p11(m: HolzapfelOgden, stretch: float) -> float:
    """P₁₁ = σ₁₁/λ of the incompressible law under uniaxial stress along the fibres (e₁),
    sheets e₂: σ₁₁ = a e^{b(λ²+2/λ−3)}(λ² − 1/λ) + 2a_f(λ²−1)λ² e^{b_f(λ²−1)²}, kPa."""
    lam2 = stretch**2
    matrix = m.a * math.exp(m.b * (lam2 + 2 / stretch - 3)) * (lam2 - 1 / stretch)
    fibre = 2 * m.a_f * (lam2 - 1) * lam2 * math.exp(m.b_f * (lam2 - 1) ** 2)
    return (matrix + fibre) / stretch


def uniaxial_fiber(
    materials: tuple[str, ...] = tuple(MATERIALS),
    k_as: tuple[float, ...] = UNIAXIAL_K_A,
    stretches: tuple[float, ...] = UNIAXIAL_STRETCHES,
    n: int = 8,
) -> list[UniaxialCase]:
    """Uniaxial stress along the fibres of an n³ block (dp 1 mm, floor 0.2, K = 3333 kPa).

    F = diag(λ, λ_t, λ_t); λ_t is found (brentq) so that the mean lateral Cauchy stress σ₂₂ of
    the SPH F and the material vanishes (σ₃₃ = σ₂₂: the sheet term is off in compression).
    ``P11_kPa``: mean P₁₁ over the block; ``P11_traction_kPa``: the force the SPH solid
    exerts on its half x > L/2 over the section area — the discrete traction, independent
    of the particle stresses' mean.
    """
    x = lattice_box((n, n, n), 1.0)
    right = x[:, 0] > n / 2
    rows = []
    for name in materials:
        for k_a in k_as:
            solid = box_solid(x, 1.0, _solid_config(material=name, k_a=k_a, correction_floor=0.2))
            for lam in stretches:
                lt = brentq(
                    lambda lt, s=solid, lam=lam: _mean_lateral_stress(s, x, lam, lt),
                    0.7,
                    1.0,
                    xtol=1e-15,
                    rtol=1e-15,
                )
                p = solid.stress(solid.deformation_gradient(affine(x, np.diag([lam, lt, lt]))))
                traction = -solid.internal_force(p)[right, 0].sum() / n**2
                mean = float(p[:, 0, 0].mean())
                exact = uniaxial_p11(solid.material, lam)
                rows.append(
                    UniaxialCase(
                        material=name,
                        k_a=k_a,
                        stretch=lam,
                        lateral_stretch=lt,
                        P11_kPa=mean,
                        P11_traction_kPa=float(traction),
                        P11_analytic_kPa=exact,
                        rel_error=mean / exact - 1,
                    )
                )
    return rows


def _mean_lateral_stress(
    solid: SPHSolid, x: NDArray[np.float64], stretch: float, lateral: float
) -> float:
    """Mean σ₂₂ (kPa) of the block under F = diag(stretch, lateral, lateral)."""
    f = solid.deformation_gradient(affine(x, np.diag([stretch, lateral, lateral])))
    return float(cauchy(f, solid.stress(f))[:, 1, 1].mean())


# ---- 3. simple shear ------------------------------------------------------------------------
def shear_sigma12(m: HolzapfelOgden, gamma: float) -> float:
    """σ₁₂ = P₁₂ under F = I + γ e₁⊗e₂ with f₀ = e₁, s₀ = e₂ (J = 1), kPa.

    From W: I₁ = 3 + γ², I₄f = 1 (fibre term off), I₄s = 1 + γ², I₈ = γ; σ = P Fᵀ gives
    σ₁₂ = aγe^{bγ²} + 2a_sγ³e^{b_sγ⁴} + a_fsγe^{b_fsγ²}, and P = σF⁻ᵀ with (F⁻ᵀ)ₖ₂ = δₖ₂.
    """
    g2 = gamma**2
    return (
        m.a * gamma * math.exp(m.b * g2)
        + 2 * m.a_s * gamma**3 * math.exp(m.b_s * g2**2)
        + m.a_fs * gamma * math.exp(m.b_fs * g2)
    )


def simple_shear(
    materials: tuple[str, ...] = tuple(MATERIALS),
    gammas: tuple[float, ...] = SHEAR_GAMMAS,
    n: int = 8,
) -> list[ShearCase]:
    """Simple shear of an n³ block (dp 1 mm, floor 0.2): mean SPH P₁₂ vs :func:`shear_sigma12`.

    ``P12_traction_kPa``: −(x-force on the half y > L/2)/area — the discrete shear traction.
    """
    x = lattice_box((n, n, n), 1.0)
    top = x[:, 1] > n / 2
    rows = []
    for name in materials:
        solid = box_solid(x, 1.0, _solid_config(material=name, correction_floor=0.2))
        for gamma in gammas:
            a = np.eye(3)
            a[0, 1] = gamma
            f = solid.deformation_gradient(affine(x, a))
            p = solid.stress(f)
            exact = shear_sigma12(solid.material, gamma)
            p12 = float(p[:, 0, 1].mean())
            rows.append(
                ShearCase(
                    material=name,
                    gamma=gamma,
                    P12_kPa=p12,
                    P12_traction_kPa=float(-solid.internal_force(p)[top, 0].sum() / n**2),
                    analytic_kPa=exact,
                    rel_error=p12 / exact - 1,
                )
            )
    return rows


# ---- dynamic relaxation ---------------------------------------------------------------------
def tangent_frequency(solid: SPHSolid, direction: NDArray[np.float64]) -> float:
    """√(dᵀK d / dᵀM d), rad/ms: the Rayleigh quotient of the tangent stiffness at the current
    state along ``direction`` (a central difference of the internal force, tension included)."""
    scale = 1e-6 / max(float(np.abs(direction).max()), 1e-300)

    def force(u: NDArray[np.float64]) -> NDArray[np.float64]:
        return solid.internal_force(solid.stress(solid.deformation_gradient(u)))

    u = solid.u
    kd = -(force(u + scale * direction) - force(u - scale * direction)) / (2 * scale)
    mass = float((solid.mass[:, None] * direction**2).sum())
    return math.sqrt(max(float((direction * kd).sum()), 0.0) / max(mass, 1e-300))


def relax(
    solid: SPHSolid, omega: float, tolerance: float, max_steps: int, burst: int = 100
) -> tuple[int, bool]:
    """Step ``solid`` to rest by dynamic relaxation; returns (sub-steps, converged).

    Each sub-step of :meth:`SPHSolid.substep` is followed by mass-proportional damping
    v ← v e^{−2ω dt}, critical for a mode of frequency ω (rad/ms); it does not move the
    equilibrium. ω starts at the caller's estimate and is re-measured after every ``burst``
    of steps as the tangent Rayleigh quotient along the current displacement: in the
    cantilever u soon has the shape of the first bending mode, which is then damped
    critically; in the nearly incompressible bar the small volumetric part of u makes the
    estimate high (over-damping: slower, still convergent).

    Convergence: with δ_k the RMS (mass-weighted) change of u over burst k and the observed
    ratio ρ = δ_k/δ_{k−1}, the distance still to go is about δ_k ρ/(1 − ρ) (geometric
    decay); converged when that is below ``tolerance`` mm and the body is slower than
    ω · tolerance. (RMS, not maximum: a few particles creeping in a soft, nearly zero-energy
    mode of the summation gradient, damped only by the viscosity, would hold a maximum up
    long after the body as a whole has settled.)
    """
    weight = solid.mass[:, None] / float(solid.mass.sum())

    def rms(w: NDArray[np.float64]) -> float:
        return math.sqrt(float((weight * w**2).sum()))

    steps, previous = 0, math.inf
    while steps < max_steps:
        factor = math.exp(-2.0 * omega * solid.dt)
        before = solid.u.copy()
        for _ in range(burst):
            solid.substep(solid.dt)
            solid.v *= factor
        steps += burst
        increment = solid.u - before
        change = rms(increment)
        if change > 0:
            measured = tangent_frequency(solid, solid.u)
            if measured > 0:
                omega = measured
        ratio = change / previous
        previous = change
        remaining = change * ratio / (1.0 - ratio) if ratio < 1.0 else math.inf
        if remaining < tolerance and rms(solid.v) < omega * tolerance:
            return steps, True
    return steps, False


# ---- 4. cantilever --------------------------------------------------------------------------
def beam_material() -> tuple[HolzapfelOgden, float, float, float]:
    """The isotropic test material of the cantilever: (law, K, E, ν).

    Linearised about F = I the law gives P = a(H + Hᵀ) + (K + 2ab) tr H I, so μ = a and
    λ = K + 2ab; K is chosen for ν = BEAM_POISSON and E = μ(3λ + 2μ)/(λ + μ).
    """
    mu, b, nu = BEAM_SHEAR_MODULUS, BEAM_B, BEAM_POISSON
    lame = 2 * mu * nu / (1 - 2 * nu)
    young = mu * (3 * lame + 2 * mu) / (lame + mu)
    law = HolzapfelOgden("isotropic", mu, b, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0)
    return law, lame - 2 * mu * b, young, nu


def timoshenko_deflection(
    x: float, q: float, length: float, height: float, young: float, poisson: float
) -> tuple[float, float]:
    """Deflection (mm) of a clamped square beam under a uniform load q (kPa·mm) at x:
    (Euler–Bernoulli q x²(6L² − 4Lx + x²)/(24EI), that + shear q(Lx − x²/2)/(κGA)),
    κ = 10(1 + ν)/(12 + 11ν) (Cowper, rectangular section)."""
    inertia, area = height**4 / 12, height**2
    shear = young / (2 * (1 + poisson))
    kappa = 10 * (1 + poisson) / (12 + 11 * poisson)
    bending = q * x**2 * (6 * length**2 - 4 * length * x + x**2) / (24 * young * inertia)
    return bending, bending + q * (length * x - x**2 / 2) / (kappa * shear * area)


def cantilever(dp: float, tolerance: float = 1e-4) -> CantileverRun:
    """Tip deflection of a clamped beam under gravity at spacing dp (NumPy solid).

    Beam [0, L] × [−h/2, h/2]², L = 40 mm, h = 8 mm, clamped by CLAMP_LAYERS layers of held
    particles behind x = 0. Body force ρg along −z with g such that the Euler–Bernoulli tip
    deflection is 1.5 % of L. The test material is set on the solid after construction (a
    SolidConfig names only Table 2 sets) and the step recomputed for it; mass scaling and the
    damping of :func:`relax` change only the way to equilibrium, not the equilibrium. The
    deflection is the mean u_z of the last layer (x = L − dp/2) and is compared with
    Timoshenko at that x. ``tolerance``: of the relaxation, relative to the deflection (1e-4
    stops within ~1.5e-4 of the fully relaxed deflection; 1e-5 takes up to 4× the steps).
    """
    law, bulk, young, nu = beam_material()
    length, height = BEAM_LENGTH, BEAM_HEIGHT
    nx, ny = round(length / dp), round(height / dp)
    x = lattice_box((nx + CLAMP_LAYERS, ny, ny), dp, start=(-CLAMP_LAYERS, 0, 0), centre_yz=True)
    config = SolidConfig(
        young=3 * bulk, poisson=0.0, max_bulk_modulus=None, viscosity=1.0, drag=0.0
    )
    solid = box_solid(x, dp, config, fixed=x[:, 0] < 0)
    solid.material = law
    solid.dt = solid.stable_dt()
    inertia, area = height**4 / 12, height**2
    q = BEAM_DEFLECTION * length * 8 * young * inertia / length**4  # load per length, kPa·mm
    solid.external[:, 2] = -q / area
    rho = config.density * config.mass_scaling
    omega = 1.875**2 * math.sqrt(young * inertia / (rho * area * length**4))
    eb_tip = timoshenko_deflection(length, q, length, height, young, nu)[0]
    started = time.perf_counter()
    steps, converged = relax(solid, omega, tolerance * eb_tip, max_steps=100_000)
    tip = x[:, 0] > (nx - 1) * dp
    x_tip = (nx - 0.5) * dp
    bending, timoshenko = timoshenko_deflection(x_tip, q, length, height, young, nu)
    deflection = -float(solid.u[tip, 2].mean())
    return CantileverRun(
        dp_mm=dp,
        particles=solid.n,
        deflection_mm=deflection,
        analytic_mm=timoshenko,
        euler_bernoulli_mm=bending,
        rel_error=deflection / timoshenko - 1,
        substeps=steps,
        converged=converged,
        wall_s=round(time.perf_counter() - started, 2),
    )


def extrapolate_deflection(
    rows: Sequence[CantileverRun], order: float = 2.0
) -> CantileverExtrapolation:
    """Richardson extrapolation of the tip deflection to dp → 0 from the two finest spacings
    (order 2 assumed; the observed order is reported when there are three), compared with
    Timoshenko at the tip x = L."""
    _, _, young, nu = beam_material()
    rows = sorted(rows, key=lambda r: r.dp_mm)
    (h1, d1), (h2, d2) = [(r.dp_mm, r.deflection_mm) for r in rows[:2]]
    r = (h2 / h1) ** order
    limit = (r * d1 - d2) / (r - 1)
    inertia = BEAM_HEIGHT**4 / 12
    q = BEAM_DEFLECTION * BEAM_LENGTH * 8 * young * inertia / BEAM_LENGTH**4
    exact = timoshenko_deflection(BEAM_LENGTH, q, BEAM_LENGTH, BEAM_HEIGHT, young, nu)[1]
    observed = None
    if len(rows) >= 3:
        e = [abs(row.rel_error) for row in rows[:3]]
        h = [row.dp_mm for row in rows[:3]]
        observed = float(np.polyfit(np.log(h), np.log(e), 1)[0])
    return CantileverExtrapolation(
        deflection_mm=limit,
        analytic_mm=exact,
        rel_error=limit / exact - 1,
        assumed_order=order,
        observed_order=observed,
    )


# ---- 5. active bar --------------------------------------------------------------------------
def free_stretches(m: HolzapfelOgden, bulk: float, tension: float) -> NDArray[np.float64]:
    """Principal stretches (λ_f, λ_s, λ_n) of a free body under a uniform fibre tension T_a.

    The homogeneous state F = diag(λ₁, λ₂, λ₃) (f₀ = e₁, s₀ = e₂) in which the Cauchy stress
    vanishes: J σᵢᵢ = a e^{b(I₁−3)} λᵢ² − a + K ln J + [i = 1](2ψ₄f + T_a)λ₁² + [i = 2]2ψ₄s λ₂²
    = 0 (I₈ = 0). Sheets are stretched laterally, so unlike a 1-D balance the sheet term acts.
    """

    def residual(log_stretch: NDArray[np.float64]) -> NDArray[np.float64]:
        lam2 = np.exp(2 * log_stretch)
        log_j = float(log_stretch.sum())
        ef, es = lam2[0] - 1, lam2[1] - 1
        psi_f = m.a_f * ef * math.exp(m.b_f * ef**2) if ef > 0 else 0.0
        psi_s = m.a_s * es * math.exp(m.b_s * es**2) if es > 0 else 0.0
        s = m.a * math.exp(m.b * (lam2.sum() - 3)) * lam2 - m.a + bulk * log_j
        s[0] += (2 * psi_f + tension) * lam2[0]
        s[1] += 2 * psi_s * lam2[1]
        return np.asarray(s / max(m.a, bulk))

    solution = root(residual, np.zeros(3), method="hybr", tol=1e-15)
    stretches = np.exp(solution.x)
    if np.abs(residual(solution.x)).max() > 1e-10:
        raise RuntimeError(f"free_stretches did not converge: {solution.message}")
    return stretches


def one_d_stretch(m: HolzapfelOgden, tension: float) -> float:
    """λ of the 1-D incompressible balance a e^{b(λ²+2/λ−3)}(λ² − 1/λ) + T λ² = 0 (λ < 1:
    no fibre term; it ignores the sheets' lateral stiffness — reported for contrast)."""

    def balance(lam: float) -> float:
        return m.a * math.exp(m.b * (lam**2 + 2 / lam - 3)) * (lam**2 - 1 / lam) + tension * lam**2

    return float(brentq(balance, 0.2, 1.0, xtol=1e-14))


def active_bar(
    tension: float = BAR_TENSION,
    dp: float = BAR_DP,
    material: str = "goktepe",
    tolerance: float = 1e-4,
) -> ActiveBar:
    """A free bar (no springs, nothing held) along its fibres under a uniform T_a, settled.

    Bar 16 × 4 × 4 mm, default SolidConfig (K = 3333 kPa, η = 10 kPa·ms) without drag; the
    damping of :func:`relax` brings it to rest to ``tolerance`` × L. (Fully relaxed, the
    shortening is within 0.02 % of the exact one, but a soft mode creeps there over ten times
    the steps the contraction itself takes; at 1e-4 the run stops within ~0.2 %.)
    ``stretch``: mean λ_f = |F f₀| over the
    middle third of the bar; ``stretch_analytic``: :func:`free_stretches`; ``rel_error``:
    (λ − λ_exact)/(1 − λ_exact), relative to the shortening.
    """
    counts = (round(BAR_LENGTH / dp), round(BAR_WIDTH / dp), round(BAR_WIDTH / dp))
    x = lattice_box(counts, dp)
    solid = box_solid(x, dp, _solid_config(material=material, drag=0.0))
    solid.tension[:] = tension
    exact = free_stretches(solid.material, solid.bulk, tension)
    rho = solid.config.density * solid.config.mass_scaling
    omega = math.pi / BAR_LENGTH * math.sqrt(3 * solid.material.a / rho)  # first guess
    started = time.perf_counter()
    steps, converged = relax(solid, omega, tolerance * BAR_LENGTH, max_steps=200_000)
    f = solid.deformation_gradient(solid.u)
    middle = np.abs(x[:, 0] - BAR_LENGTH / 2) < BAR_LENGTH / 6
    stretch = np.linalg.norm(f[middle] @ np.array([1.0, 0.0, 0.0]), axis=1).mean()
    sheet = np.linalg.norm(f[middle] @ np.array([0.0, 1.0, 0.0]), axis=1).mean()
    return ActiveBar(
        material=material,
        dp_mm=dp,
        particles=solid.n,
        tension_kPa=tension,
        stretch=float(stretch),
        stretch_analytic=float(exact[0]),
        rel_error=float((stretch - exact[0]) / (1 - exact[0])),
        sheet_stretch=float(sheet),
        sheet_stretch_analytic=float(exact[1]),
        stretch_1d_incompressible=one_d_stretch(solid.material, tension),
        substeps=steps,
        converged=converged,
        wall_s=round(time.perf_counter() - started, 2),
    )


# ---- 6. heart -------------------------------------------------------------------------------
def heart_beat(
    dp: float = 3.0, duration: float = 400.0, device: str = "cpu", seed: int = 116
) -> HeartBeat:
    """A focal AP beat on template 1 (``make_heart(1, seed, dp)``) with the default mechanics.

    EP: AP, S1 at a fixed 1000 ms interval, D_iso = 0.4 mm²/ms (the paper's upper value for
    focal runs, so the wave crosses most of the heart within the quick run) with a 6 mm site
    (a 3 mm site at D_iso 0.4 and dp 3 is drained by diffusion and does not fire a wave),
    frames every 10 ms. Mechanics: :func:`~mech2ep.sim.electromechanics.heart_solid` on
    ``device`` (default SolidConfig), driven by the coupled loop of :mod:`mech2ep.sim.coupled`.

    - ``peak_fiber_strain``: max over particles and frames of |λ_f − 1|, λ_f = |F f₀|;
    - ``wall_thickening``: LV free wall — each epicardial particle of the free wall is paired
      with its nearest LV-endocardial particle of the free wall in the reference
      configuration; the thickness is the mean distance of the pairs; reported: the largest
      relative change over the frames (> 0 thickening);
    - ``activation_contraction_delay_ms``: median over particles of t₅₀ − t_act, where t_act
      is the local activation time (voltage up through ½) and t₅₀ the time at which the local
      fibre shortening 1 − λ_f first reaches half its peak over the run. Only particles
      activated at least 200 ms before the end (so their t₅₀ falls inside the run) and whose
      peak shortening is ≥ 2 % enter the median.
    """
    from mech2ep.geometry import make_heart

    started = time.perf_counter()
    heart = make_heart(1, seed, dp)
    config = EPConfig(
        model="AP",
        protocol="S1",
        interval=1000.0,
        d_iso=0.4,
        stimulus_radius=6.0,
        duration=duration,
        dt_save=10.0,
        seed=0,
    )
    ep = EPSimulation(heart.positions, heart.volume, heart.fiber, heart.dp, config)
    solid = heart_solid(heart, SolidConfig(), device=device)
    activation = ActivationTimes(heart.n_particles)  # fed every EP step, not every frame
    times: list[float] = []
    displacements: list[NDArray[np.float64]] = []

    def record(frame: Frame) -> None:
        if frame.index == 0:  # a new attempt
            times.clear()
            displacements.clear()
        if frame.positions is None:
            raise Mech2epError("heart_beat: the coupled loop gave a frame without positions")
        times.append(frame.time)
        displacements.append(frame.positions - solid.reference)

    result = run(_ActivationEveryStep(ep, activation), solid, [record])
    activation(result.steps * result.dt, ep.voltage())  # after the last step
    substeps = result.mechanics["mechanics_substeps"] if result.mechanics else 0
    t = np.array(times)
    u = np.stack(displacements)
    stretch = np.stack(
        [
            np.linalg.norm(
                np.einsum("nab,nb->na", solid.deformation_gradient(ui), heart.fiber), axis=1
            )
            for ui in u
        ]
    )
    shortening = 1.0 - stretch
    t_act = activation.times

    # LV wall thickness: epicardial free-wall particles paired with their nearest endocardium
    from scipy.spatial import cKDTree

    free_wall = heart.region == Region.LV_FREE_WALL
    epi = np.flatnonzero(free_wall & ((heart.surface & SurfaceFlag.EPI) > 0))
    endo = np.flatnonzero(free_wall & ((heart.surface & SurfaceFlag.LV_ENDO) > 0))
    _, nearest = cKDTree(heart.positions[endo]).query(heart.positions[epi])
    pairs_epi, pairs_endo = epi, endo[nearest]
    keep = pairs_epi != pairs_endo
    pairs_epi, pairs_endo = pairs_epi[keep], pairs_endo[keep]
    x = heart.positions[None] + u
    thickness = np.linalg.norm(x[:, pairs_epi] - x[:, pairs_endo], axis=2).mean(axis=1)
    change = thickness / thickness[0] - 1.0

    peak = shortening.max(axis=0)
    t50 = np.full(heart.n_particles, np.nan)
    for i in np.flatnonzero(peak > 0):
        k = int(np.argmax(shortening[:, i] >= 0.5 * peak[i]))
        if k > 0:
            a, b = shortening[k - 1, i], shortening[k, i]
            t50[i] = t[k - 1] + (0.5 * peak[i] - a) / (b - a) * (t[k] - t[k - 1])
    delay = t50 - t_act
    counted = np.isfinite(delay) & (t_act <= duration - 200.0) & (peak >= 0.02)
    displacement = np.linalg.norm(u, axis=2)
    return HeartBeat(
        template=1,
        seed=seed,
        dp_mm=dp,
        duration_ms=duration,
        device=device,
        particles=heart.n_particles,
        activated_fraction=float(np.isfinite(t_act).mean()),
        peak_displacement_mm=float(displacement.max()),
        peak_displacement_time_ms=float(t[displacement.max(axis=1).argmax()]),
        peak_fiber_strain=float(np.abs(stretch - 1.0).max()),
        fiber_strain_p99=float(np.percentile(np.abs(stretch - 1.0).max(axis=0), 99)),
        wall_thickening=float(change.max()),
        wall_pairs=int(keep.sum()),
        reference_wall_thickness_mm=float(thickness[0]),
        activation_contraction_delay_ms=(
            float(np.median(delay[counted])) if counted.any() else float("nan")
        ),
        delay_particles=int(counted.sum()),
        mechanics_dt_ms=solid.dt,
        mechanics_substeps=substeps,
        wall_s=round(time.perf_counter() - started, 2),
    )


class _ActivationEveryStep:
    """The EP solver, showing the voltage at the start of every step to an
    :class:`~mech2ep.sim.ep.ActivationTimes` (the loop hands its recorders saved frames only,
    and the activation-to-contraction delay needs activation times at the EP step's
    resolution). The caller shows it the state after the last step."""

    def __init__(self, ep: EPSimulation, activation: ActivationTimes) -> None:
        self.ep, self.activation = ep, activation
        self.config = ep.config

    @property
    def dt(self) -> float:
        """The EP step, ms."""
        return self.ep.dt

    @property
    def dp(self) -> float:
        """Particle spacing, mm."""
        return self.ep.dp

    def start(self) -> None:
        """A fresh attempt (the activation times start over at its t = 0)."""
        self.ep.start()

    def voltage(self) -> NDArray[np.float64]:
        """The voltage now."""
        return self.ep.voltage()

    def advance(self, t: float, frame: bool) -> str | None:
        """Show (t, voltage) to the activation times, then step from t to t + dt unless the
        attempt is lost (as the EP solver says)."""
        self.activation(t, self.ep.voltage())
        return self.ep.advance(t, frame)

    def firing_times(self) -> dict[str, Any]:
        """The stimuli of the current attempt."""
        return self.ep.firing_times()


# ---- the suite ------------------------------------------------------------------------------
def verify_mechanics(quick: bool = False, progress: Progress = None) -> MechanicsReport:
    """Run the mechanics checks; :meth:`MechanicsReport.as_dict` is the JSON document of
    ``verify mechanics``.

    ``quick``: cantilever at dp = 2 and 4/3 mm, heart at dp = 3 mm for 400 ms (under a minute);
    full: the cantilever also at dp = 1 mm, the heart at dp = 2 mm for 600 ms. ``progress`` is
    called with the name of each case before it runs.
    """
    wall: dict[str, float] = {}

    def timed(name: str, run: Callable[[], T]) -> T:
        if progress:
            progress(name.replace("_", " "))
        started = time.perf_counter()
        value = run()
        wall[name] = round(time.perf_counter() - started, 2)
        return value

    beam_dps = (2.0, 4.0 / 3.0) if quick else (2.0, 4.0 / 3.0, 1.0)
    heart_dp, heart_duration = (3.0, 400.0) if quick else (2.0, 600.0)
    patch = timed("patch_test", patch_test)
    uniaxial = timed("uniaxial_fiber", uniaxial_fiber)
    shear = timed("shear", simple_shear)
    beam = timed("cantilever", lambda: [cantilever(dp) for dp in beam_dps])
    beam_limit = extrapolate_deflection(beam)
    bar = timed("active_bar", active_bar)
    heart = timed("heart", lambda: heart_beat(heart_dp, heart_duration))
    return MechanicsReport(
        quick=quick,
        cantilever_dp_mm=beam_dps,
        heart_dp_mm=heart_dp,
        heart_duration_ms=heart_duration,
        tolerances=TOLERANCES,
        patch_test=patch,
        uniaxial_fiber=tuple(uniaxial),
        shear=tuple(shear),
        cantilever=tuple(beam),
        cantilever_extrapolated=beam_limit,
        active_bar=bar,
        heart=heart,
        wall_s=wall,
    )

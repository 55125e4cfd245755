"""Holzapfel–Ogden (2009) passive myocardium for the FEM solid (paper Table 2), with its
first Piola–Kirchhoff stress and its exact material tangent (closed form; a complex-step
derivative of the stress checks it).

Strain energy per reference volume, kPa::

    W = a/(2b) (e^{b(Ī₁−3)} − 1)
        + Σ_{i=f,s} a_i/(2b_i) H(I₄ᵢ − 1) (e^{b_i(I₄ᵢ−1)²} − 1)
        + a_fs/(2b_fs) (e^{b_fs I₈²} − 1)                                   (W_dev)
        + U(J),   U(J) = κ (ln J)²/2,   κ = E / (3 (1 − 2ν))                  (W_vol)

with C = FᵀF, J = det F, Ī₁ = J^{−2/3} tr C (isochoric: the reference state is stress-free),
and the *full* invariants I₄f = f₀·Cf₀, I₄s = s₀·Cs₀, I₈ = f₀·Cs₀ for the fibre terms (they
vanish at F = I by themselves). H is decided on the real part (so the complex-step tangent
sees the same branch). Active stress (Nash–Panfilov) adds P_a = T_a F f₀⊗f₀, which is the
derivative of the potential T_a (I₄f − 1)/2, so the total problem stays variational.

:func:`pk1` returns ∂W_dev/∂F + T_a F f₀⊗f₀ only; the volumetric part U(J) belongs to the
discretisation (:mod:`mech2ep.fem.mechanics` averages J over nodes to avoid locking):

    P_dev = a e^{b(Ī₁−3)} J^{−2/3} (F − (I₁/3) F^{−T})
            + 2ψ₄f f⊗f₀ + 2ψ₄s s⊗s₀ + ψ₈ (f⊗s₀ + s⊗f₀) + T_a f⊗f₀,

f = Ff₀, s = Fs₀, ψ₄ᵢ = a_i (I₄ᵢ−1) e^{b_i(I₄ᵢ−1)²} H(I₄ᵢ−1), ψ₈ = a_fs I₈ e^{b_fs I₈²}.
Small-strain shear modulus: a (plus the fibre terms in tension). Units: kPa.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError

__all__ = [
    "MATERIALS",
    "POISSON",
    "HolzapfelOgden",
    "bulk_modulus",
    "cofactor",
    "dcofactor",
    "get_material",
    "pk1",
    "pk1_tangent",
    "pk1_tangent_complex",
    "strain_energy",
    "volumetric",
]

#: Poisson's ratio the paper derives the bulk modulus from.
POISSON = 0.4995
#: Complex step (any tiny value: no subtractive cancellation).
_STEP = 1e-30


@dataclass(frozen=True)
class HolzapfelOgden:
    """One passive parameter set: a, a_f, a_s, a_fs in kPa, the b's dimensionless."""

    name: str
    a: float
    b: float
    a_f: float
    b_f: float
    a_s: float
    b_s: float
    a_fs: float
    b_fs: float

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self)[1:]:
            value = getattr(self, field.name)
            if not (np.isfinite(value) and value > 0):
                raise Mech2epError(f"material {self.name}: {field.name} = {value} must be > 0")

    def scaled(self, k_a: float) -> HolzapfelOgden:
        """The set with a, a_f, a_s, a_fs multiplied by k_a (paper: k_a ∈ [0.8, 1.2])."""
        if not (np.isfinite(k_a) and k_a > 0):
            raise Mech2epError(f"k_a = {k_a} must be > 0")
        return dataclasses.replace(
            self, a=self.a * k_a, a_f=self.a_f * k_a, a_s=self.a_s * k_a, a_fs=self.a_fs * k_a
        )


#: Paper Table 2 as (a, b, a_f, b_f, a_s, b_s, a_fs, b_fs).
MATERIALS: dict[str, HolzapfelOgden] = {
    m.name: m
    for m in (
        HolzapfelOgden("holzapfel", 0.059, 8.023, 18.472, 16.026, 2.481, 11.120, 0.216, 11.436),
        HolzapfelOgden("goktepe", 0.496, 7.209, 15.196, 20.417, 3.283, 11.176, 0.662, 9.466),
        HolzapfelOgden("wang", 0.2362, 10.810, 20.037, 14.154, 3.7245, 5.1645, 0.4108, 11.300),
        HolzapfelOgden("eriksson", 0.333, 9.242, 18.535, 15.972, 2.564, 10.446, 0.417, 11.602),
    )
}


def get_material(name: str) -> HolzapfelOgden:
    """A Table 2 parameter set by name (case-insensitive)."""
    found = MATERIALS.get(str(name).lower())
    if found is None:
        raise Mech2epError(f"material {name!r}: unknown; choose one of {', '.join(MATERIALS)}")
    return found


def bulk_modulus(young: float, poisson: float = POISSON) -> float:
    """κ = E / (3 (1 − 2ν)), kPa (paper: E ∈ [5, 15] kPa, ν = 0.4995)."""
    if not (np.isfinite(young) and young > 0):
        raise Mech2epError(f"young = {young} kPa must be > 0")
    if not (np.isfinite(poisson) and -1.0 < poisson < 0.5):
        raise Mech2epError(f"poisson = {poisson} must be in (-1, 0.5)")
    return young / (3.0 * (1.0 - 2.0 * poisson))


def volumetric(
    j: NDArray[np.float64], kappa: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """U(J) = κ (ln J)²/2 and its first two derivatives U′ = κ ln J / J,
    U″ = κ (1 − ln J) / J² (kPa)."""
    log_j = np.log(j)
    return 0.5 * kappa * log_j**2, kappa * log_j / j, kappa * (1.0 - log_j) / j**2


def _det(f: NDArray) -> NDArray:
    """det of (…, 3, 3), written out so complex arrays work the same way."""
    return (
        f[..., 0, 0] * (f[..., 1, 1] * f[..., 2, 2] - f[..., 1, 2] * f[..., 2, 1])
        - f[..., 0, 1] * (f[..., 1, 0] * f[..., 2, 2] - f[..., 1, 2] * f[..., 2, 0])
        + f[..., 0, 2] * (f[..., 1, 0] * f[..., 2, 1] - f[..., 1, 1] * f[..., 2, 0])
    )


def cofactor(f: NDArray) -> NDArray:
    """cof F = J F^{−T} = ∂J/∂F of (…, 3, 3) (no inverse: valid for any F)."""
    c = np.empty_like(f)
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            c[..., i, j] = f[..., i1, j1] * f[..., i2, j2] - f[..., i1, j2] * f[..., i2, j1]
    return c


def _invariants(
    f: NDArray, f0: NDArray[np.float64], s0: NDArray[np.float64]
) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray, NDArray, NDArray]:
    j = _det(f)
    i1 = np.einsum("...ab,...ab->...", f, f)
    ff = np.einsum("...ab,...b->...a", f, f0)
    ss = np.einsum("...ab,...b->...a", f, s0)
    i4f = np.einsum("...a,...a->...", ff, ff)
    i4s = np.einsum("...a,...a->...", ss, ss)
    i8 = np.einsum("...a,...a->...", ff, ss)
    return j, i1, ff, ss, i4f, i4s, i8, cofactor(f)


def pk1(
    f: NDArray,
    f0: NDArray[np.float64],
    s0: NDArray[np.float64],
    material: HolzapfelOgden,
    tension: NDArray[np.float64] | float = 0.0,
    kappa: float | None = None,
) -> NDArray:
    """First Piola–Kirchhoff stress (…, 3, 3) kPa: the isochoric matrix term, the fibre,
    sheet and fibre–sheet terms and the active stress T_a F f₀⊗f₀ (the module docstring has
    the formula). The volumetric U(J) is *not* included unless ``kappa`` is given (then
    U′(J) cof F with the element's own J: the plain, locking P1 formulation).

    ``f``: deformation gradients (…, 3, 3), real or complex (complex step);
    ``f0``, ``s0``: unit reference fibre and sheet directions (…, 3); ``tension``: T_a, kPa.
    """
    m = material
    j, i1, ff, ss, i4f, i4s, i8, cof = _invariants(f, f0, s0)
    ef, es = i4f - 1.0, i4s - 1.0
    psi_f = np.where(np.real(ef) > 0, m.a_f * ef * np.exp(m.b_f * ef**2), 0.0)
    psi_s = np.where(np.real(es) > 0, m.a_s * es * np.exp(m.b_s * es**2), 0.0)
    psi_fs = m.a_fs * i8 * np.exp(m.b_fs * i8**2)
    j23 = j ** (-2.0 / 3.0)
    # F^{-T} = cof / J
    iso = m.a * np.exp(m.b * (j23 * i1 - 3.0)) * j23
    p = iso[..., None, None] * (f - (i1 / (3.0 * j))[..., None, None] * cof)
    p = p + (2.0 * psi_f + np.asarray(tension))[..., None, None] * (
        ff[..., :, None] * f0[..., None, :]
    )
    p = p + (2.0 * psi_s)[..., None, None] * (ss[..., :, None] * s0[..., None, :])
    p = p + psi_fs[..., None, None] * (
        ff[..., :, None] * s0[..., None, :] + ss[..., :, None] * f0[..., None, :]
    )
    if kappa is not None:
        p = p + (kappa * np.log(j) / j)[..., None, None] * cof
    return p


def strain_energy(
    f: NDArray[np.float64],
    f0: NDArray[np.float64],
    s0: NDArray[np.float64],
    material: HolzapfelOgden,
    tension: NDArray[np.float64] | float = 0.0,
    kappa: float | None = None,
) -> NDArray[np.float64]:
    """W_dev + T_a (I₄f − 1)/2 per reference volume, kPa (…,); :func:`pk1` is its derivative
    (``kappa`` adds U(J) of the element's own J, as there)."""
    m = material
    j, i1, _, _, i4f, i4s, i8, _ = _invariants(f, f0, s0)
    ef, es = np.maximum(i4f - 1.0, 0.0), np.maximum(i4s - 1.0, 0.0)
    w = m.a / (2 * m.b) * (np.exp(m.b * (j ** (-2.0 / 3.0) * i1 - 3)) - 1)
    w = w + m.a_f / (2 * m.b_f) * (np.exp(m.b_f * ef**2) - 1)
    w = w + m.a_s / (2 * m.b_s) * (np.exp(m.b_s * es**2) - 1)
    w = w + m.a_fs / (2 * m.b_fs) * (np.exp(m.b_fs * i8**2) - 1)
    w = w + 0.5 * np.asarray(tension) * (i4f - 1.0)
    if kappa is not None:
        w = w + volumetric(j, kappa)[0]
    return np.asarray(w)


def pk1_tangent_complex(
    f: NDArray[np.float64],
    f0: NDArray[np.float64],
    s0: NDArray[np.float64],
    material: HolzapfelOgden,
    tension: NDArray[np.float64] | float = 0.0,
    kappa: float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(P, A)`` like :func:`pk1_tangent`, by complex-step differentiation of :func:`pk1`
    (9 complex evaluations in one batch; exact to round-off, no step-size error). Slower: the
    independent reference the closed form is tested against."""
    m = len(f)
    perturbed = np.empty((9, m, 3, 3), dtype=np.complex128)
    perturbed[:] = f
    for kl in range(9):
        perturbed[kl, :, kl // 3, kl % 3] += 1j * _STEP
    t = np.broadcast_to(np.asarray(tension, dtype=np.float64), (m,))
    p = pk1(perturbed, f0[None], s0[None], material, t[None], kappa)
    a = np.ascontiguousarray(np.imag(p).transpose(1, 2, 3, 0)).reshape(m, 3, 3, 3, 3) / _STEP
    return np.ascontiguousarray(np.real(p[0])), a


#: The permutations of (0, 1, 2) with their signs: the non-zero entries of ε.
_LEVI_CIVITA = (
    (0, 1, 2, 1), (1, 2, 0, 1), (2, 0, 1, 1), (0, 2, 1, -1), (2, 1, 0, -1), (1, 0, 2, -1),
)  # fmt: skip
#: ε_ikn ε_jlq as a (81, 9) map from F_nq to ∂cof_ij/∂F_kl (index ij·9 + kl).
_DCOF = np.zeros((3, 3, 3, 3, 3, 3))
for _p in _LEVI_CIVITA:
    for _q in _LEVI_CIVITA:
        # i k n from _p, j l q from _q
        _DCOF[_p[0], _q[0], _p[1], _q[1], _p[2], _q[2]] = _p[3] * _q[3]
DCOF = _DCOF.reshape(81, 9)


def dcofactor(f: NDArray[np.float64]) -> NDArray[np.float64]:
    """∂(cof F)_ij/∂F_kl = ε_ikn ε_jlq F_nq, (M, 3, 3, 3, 3) (cof F is quadratic in F)."""
    return np.asarray((f.reshape(len(f), 9) @ DCOF.T).reshape(len(f), 3, 3, 3, 3))


def pk1_tangent(
    f: NDArray[np.float64],
    f0: NDArray[np.float64],
    s0: NDArray[np.float64],
    material: HolzapfelOgden,
    tension: NDArray[np.float64] | float = 0.0,
    kappa: float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(P, A)``: :func:`pk1` (M, 3, 3) and its exact derivative A_ijkl = ∂P_ij/∂F_kl
    (M, 3, 3, 3, 3), in closed form (tests check it against :func:`pk1_tangent_complex`):

    A = N⊗∂α + α (δ_ik δ_jl − ⅔ F^{−T}⊗F + (I₁/3) F^{−T}_il F^{−T}_kj)
        + 4ψ′₄f Q_f⊗Q_f + 4ψ′₄s Q_s⊗Q_s + ψ′₈ S⊗S + δ_ik B_jl  [+ U″ cof⊗cof + U′ ∂cof],

    with α = a e^{b(Ī₁−3)} J^{−2/3}, N = F − (I₁/3)F^{−T}, ∂α = α (2b J^{−2/3} N − ⅔F^{−T}),
    Q_f = f⊗f₀, Q_s = s⊗s₀, S = f⊗s₀ + s⊗f₀, ψ′ the derivatives of the ψ's in their
    invariant and B = 2ψ₄f f₀⊗f₀ + 2ψ₄s s₀⊗s₀ + ψ₈ (f₀⊗s₀ + s₀⊗f₀) + T_a f₀⊗f₀.
    """
    m_ = material
    m = len(f)
    j, i1, ff, ss, i4f, i4s, i8, cof = _invariants(f, f0, s0)
    t = np.broadcast_to(np.asarray(tension, dtype=np.float64), (m,))
    fit = cof / j[:, None, None]
    j23 = j ** (-2.0 / 3.0)
    alpha = m_.a * np.exp(m_.b * (j23 * i1 - 3.0)) * j23
    big_n = f - (i1 / 3.0)[:, None, None] * fit
    ef, es = i4f - 1.0, i4s - 1.0
    on_f, on_s = ef > 0, es > 0
    exp_f = np.exp(m_.b_f * ef**2)
    exp_s = np.exp(m_.b_s * es**2)
    exp_fs = np.exp(m_.b_fs * i8**2)
    psi_f = np.where(on_f, m_.a_f * ef * exp_f, 0.0)
    psi_s = np.where(on_s, m_.a_s * es * exp_s, 0.0)
    dpsi_f = np.where(on_f, m_.a_f * exp_f * (1.0 + 2.0 * m_.b_f * ef**2), 0.0)
    dpsi_s = np.where(on_s, m_.a_s * exp_s * (1.0 + 2.0 * m_.b_s * es**2), 0.0)
    psi_fs = m_.a_fs * i8 * exp_fs
    dpsi_fs = m_.a_fs * exp_fs * (1.0 + 2.0 * m_.b_fs * i8**2)
    q_f = ff[:, :, None] * f0[:, None, :]
    q_s = ss[:, :, None] * s0[:, None, :]
    sym = ff[:, :, None] * s0[:, None, :] + ss[:, :, None] * f0[:, None, :]
    f0f0 = f0[:, :, None] * f0[:, None, :]
    s0s0 = s0[:, :, None] * s0[:, None, :]
    f0s0 = f0[:, :, None] * s0[:, None, :]
    p = alpha[:, None, None] * big_n
    p += (2.0 * psi_f + t)[:, None, None] * q_f
    p += (2.0 * psi_s)[:, None, None] * q_s
    p += psi_fs[:, None, None] * sym
    b_jl = (2.0 * psi_f + t)[:, None, None] * f0f0 + (2.0 * psi_s)[:, None, None] * s0s0
    b_jl += psi_fs[:, None, None] * (f0s0 + f0s0.transpose(0, 2, 1))
    b_jl += alpha[:, None, None] * np.eye(3)
    d_alpha = alpha[:, None, None] * (2.0 * m_.b * j23[:, None, None] * big_n - (2.0 / 3.0) * fit)

    # the five dyads N⊗∂α − ⅔α F^{-T}⊗F + 4ψ′₄f Q_f⊗Q_f + 4ψ′₄s Q_s⊗Q_s + ψ′₈ S⊗S as one
    # batched (9 × 5)(5 × 9) product
    left = np.stack(
        [
            big_n,
            -(2.0 / 3.0) * alpha[:, None, None] * fit,
            (4.0 * dpsi_f)[:, None, None] * q_f,
            (4.0 * dpsi_s)[:, None, None] * q_s,
            dpsi_fs[:, None, None] * sym,
        ],
        axis=-1,
    ).reshape(m, 9, 5)
    right = np.stack([d_alpha, f, q_f, q_s, sym], axis=1).reshape(m, 5, 9)
    a = np.matmul(left, right).reshape(m, 3, 3, 3, 3)
    # (I₁/3) α F^{-T}_il F^{-T}_kj
    a += ((alpha * i1 / 3.0)[:, None, None, None, None] * fit[:, :, None, None, :]) * fit.transpose(
        0, 2, 1
    )[:, None, :, :, None]
    for i in range(3):
        a[:, i, :, i, :] += b_jl
    if kappa is not None:
        _, du, ddu = volumetric(j, kappa)
        p += du[:, None, None] * cof
        a += (ddu[:, None] * cof.reshape(m, 9))[:, :, None].reshape(m, 3, 3, 1, 1) * cof[
            :, None, None, :, :
        ]
        a += du[:, None, None, None, None] * dcofactor(f)
    return p, a

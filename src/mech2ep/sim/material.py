"""Holzapfel–Ogden passive myocardium with a volumetric penalty (paper Table 2, docs/models.md).

Strain energy per reference volume (kPa):

    W = a/(2b) (e^{b(I₁−3)} − 1) − a ln J
        + Σ_{i=f,s} a_i/(2b_i) H(I₄ᵢ − 1) (e^{b_i(I₄ᵢ−1)²} − 1)
        + a_fs/(2b_fs) (e^{b_fs I₈²} − 1) + K (ln J)²/2

with I₁ = tr C, I₄f = f₀·Cf₀, I₄s = s₀·Cs₀, I₈ = f₀·Cs₀, C = FᵀF, J = det F. The −a ln J term
makes the reference state stress-free (without it P(I) = a I, as docs/models.md explains);
fibre and sheet terms act only in tension. First Piola–Kirchhoff stress:

    P = a e^{b(I₁−3)} F − a F⁻ᵀ + 2ψ₄f f⊗f₀ + 2ψ₄s s⊗s₀ + ψ₈ (f⊗s₀ + s⊗f₀) + K ln J F⁻ᵀ,

f = Ff₀, s = Fs₀, ψ₄ᵢ = a_i (I₄ᵢ−1) e^{b_i(I₄ᵢ−1)²} H(I₄ᵢ−1), ψ₈ = a_fs I₈ e^{b_fs I₈²}.
Active stress adds T_a F f₀⊗f₀ (see :mod:`mech2ep.sim.active`). Small-strain shear modulus: a.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError

#: Poisson's ratio the paper derives the bulk modulus from.
POISSON = 0.4995
#: Myocardial density, kPa·ms²/mm² (= 1060 kg/m³; the unit makes ρ ü = ∇·P in kPa/mm).
DENSITY = 1.06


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
        for f in dataclasses.fields(self)[1:]:
            value = getattr(self, f.name)
            if not (np.isfinite(value) and value >= 0):
                raise Mech2epError(f"material {self.name}: {f.name} = {value} must be ≥ 0")
        if self.a <= 0 or min(self.b, self.b_f, self.b_s, self.b_fs) <= 0:
            raise Mech2epError(f"material {self.name}: a and every b must be > 0")

    def scaled(self, k_a: float) -> HolzapfelOgden:
        """The set with a, a_f, a_s, a_fs multiplied by k_a (paper: k_a ∈ [0.8, 1.2])."""
        if not k_a > 0:
            raise Mech2epError(f"k_a = {k_a} must be > 0")
        return dataclasses.replace(
            self, a=self.a * k_a, a_f=self.a_f * k_a, a_s=self.a_s * k_a, a_fs=self.a_fs * k_a
        )

    def as_array(self) -> NDArray[np.float64]:
        """(a, b, a_f, b_f, a_s, b_s, a_fs, b_fs) for the kernels."""
        return np.array([getattr(self, f.name) for f in dataclasses.fields(self)[1:]])


#: Paper Table 2 (fits to the porcine shear data of Dokos et al. 2002), by the names of
#: :data:`mech2ep.registry.MATERIALS` (the configurations' choices; tests/test_registry.py).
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
    try:
        return MATERIALS[name.lower()]
    except KeyError:
        raise Mech2epError(
            f"--material {name}: unknown; choose one of {', '.join(MATERIALS)}"
        ) from None


def bulk_modulus(young: float, poisson: float = POISSON) -> float:
    """μ_k = E / (3 (1 − 2ν)), kPa (paper: E ∈ [5, 15] kPa, ν = 0.4995)."""
    if not (young > 0 and -1 < poisson < 0.5):
        raise Mech2epError(f"E = {young} kPa must be > 0 and ν = {poisson} in (−1, 0.5)")
    return young / (3.0 * (1.0 - 2.0 * poisson))


def pk1_stress(
    f: NDArray[np.float64],
    fiber: NDArray[np.float64],
    sheet: NDArray[np.float64],
    material: HolzapfelOgden,
    bulk: float,
    tension: NDArray[np.float64] | float = 0.0,
) -> NDArray[np.float64]:
    """First Piola–Kirchhoff stress (N, 3, 3) in kPa for deformation gradients ``f`` (N, 3, 3).

    ``fiber``, ``sheet``: (N, 3) reference directions f₀, s₀; ``bulk``: K in kPa;
    ``tension``: active fibre tension T_a, kPa (scalar or (N,)).
    """
    m = material
    j = np.linalg.det(f)
    if np.any(j <= 0):
        raise Mech2epError(f"det F ≤ 0 at {int(np.argmin(j))}: the material is inverted")
    f_inv_t = np.linalg.inv(f).transpose(0, 2, 1)
    i1 = np.einsum("nab,nab->n", f, f)
    ff = np.einsum("nab,nb->na", f, fiber)
    ss = np.einsum("nab,nb->na", f, sheet)
    i4f = np.einsum("na,na->n", ff, ff)
    i4s = np.einsum("na,na->n", ss, ss)
    i8 = np.einsum("na,na->n", ff, ss)
    ef, es = i4f - 1.0, i4s - 1.0
    psi_f = np.where(ef > 0, m.a_f * ef * np.exp(m.b_f * ef**2), 0.0)
    psi_s = np.where(es > 0, m.a_s * es * np.exp(m.b_s * es**2), 0.0)
    psi_fs = m.a_fs * i8 * np.exp(m.b_fs * i8**2)
    p = (m.a * np.exp(m.b * (i1 - 3.0)))[:, None, None] * f
    p += (bulk * np.log(j) - m.a)[:, None, None] * f_inv_t
    p += (2.0 * psi_f + np.asarray(tension))[:, None, None] * np.einsum("na,nb->nab", ff, fiber)
    p += (2.0 * psi_s)[:, None, None] * np.einsum("na,nb->nab", ss, sheet)
    p += psi_fs[:, None, None] * (
        np.einsum("na,nb->nab", ff, sheet) + np.einsum("na,nb->nab", ss, fiber)
    )
    return p


def strain_energy(
    f: NDArray[np.float64],
    fiber: NDArray[np.float64],
    sheet: NDArray[np.float64],
    material: HolzapfelOgden,
    bulk: float,
) -> NDArray[np.float64]:
    """W(F) per reference volume, kPa (N,); the passive part of :func:`pk1_stress` is ∂W/∂F."""
    m = material
    c = np.einsum("nka,nkb->nab", f, f)
    j = np.linalg.det(f)
    i1 = np.trace(c, axis1=1, axis2=2)
    i4f = np.einsum("na,nab,nb->n", fiber, c, fiber)
    i4s = np.einsum("na,nab,nb->n", sheet, c, sheet)
    i8 = np.einsum("na,nab,nb->n", fiber, c, sheet)
    ef, es = np.maximum(i4f - 1.0, 0.0), np.maximum(i4s - 1.0, 0.0)
    w = m.a / (2 * m.b) * (np.exp(m.b * (i1 - 3)) - 1) - m.a * np.log(j)
    w += m.a_f / (2 * m.b_f) * (np.exp(m.b_f * ef**2) - 1)
    w += m.a_s / (2 * m.b_s) * (np.exp(m.b_s * es**2) - 1)
    w += m.a_fs / (2 * m.b_fs) * (np.exp(m.b_fs * i8**2) - 1)
    return w + 0.5 * bulk * np.log(j) ** 2

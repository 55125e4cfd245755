"""Spatial heterogeneity and scar from Perlin noise, one value per particle.

The paper (sections "Spatial Heterogeneity Generation" and "Scar Tissue Generation") perturbs
each simulation with three independent realisations of three-dimensional Perlin noise
ξ(x) ∈ [−1, 1] evaluated at the particles' reference positions x_i (mm):

- diffusion: D_i = c_i (D_iso I + D_aniso f₀⊗f₀) with c_i = 1 + ξ_h ξ_i;
- slow/gating variables: ∂_t v → (1 + ξ_h ξ'_i) ∂_t v;
- scar: a third realisation ξ''_i thresholded so that a fraction p_scar of the tissue (by
  volume) is scar, i.e. non-conducting and non-contracting.

ξ_h is drawn from [0, 0.3] and p_scar from [0, 0.2] in the paper (Table 3).

Noise
-----
:func:`perlin_noise` uses FastNoiseLite's ``NoiseType_Perlin``: improved gradient noise
(Perlin 2002) — quintic fade 6t⁵ − 15t⁴ + 10t³, gradients from the 12 cube-edge vectors (plus a
4-vector tail so a hash picks one of 16), trilinear blend of the eight corner dot products —
with a multiplicative integer hash of (seed, lattice cell) instead of Perlin's permutation
table. It is zero at every lattice point (integer multiples of ``block_size`` in each
coordinate; FastNoiseLite applies no offset or rotation to 3-D Perlin coordinates) and
FastNoiseLite scales it by 0.96492 ≈ 1/1.036 so that |ξ| ≤ 1. We use this raw output as the
paper's ξ_i, without renormalising (a per-heart rescaling would make ξ_h mean something different
in each heart). The noise is computed in float32 and clipped to [−1, 1], so
c_i ∈ [1 − ξ_h, 1 + ξ_h] exactly and c_i > 0 for every ξ_h < 1; its measured one-point and
correlation statistics are in docs/heterogeneity.md.

Block size
----------
``block_size`` is the lattice spacing of the noise in mm (FastNoiseLite ``frequency =
1/block_size``). The defaults are chosen by the size of the blobs they give in an ~80 mm heart:
:data:`DEFAULT_BLOCK_SIZE` = 15 mm gives blobs of 1–2 cm, like the middle panel of the paper's
Fig. 4b; scar uses :data:`DEFAULT_SCAR_BLOCK_SIZE` = 25 mm because thresholding keeps only the
cores of the highest blobs, so a larger block gives a few compact patches rather than many
specks (docs/heterogeneity.md, "Defaults", with the measurements).

References
----------
K. Perlin, "An image synthesizer", SIGGRAPH Comput. Graph. 19(3), 287–296 (1985).
K. Perlin, "Improving noise", ACM Trans. Graph. 21(3), 681–682 (2002).
J. Peck (Auburns), FastNoiseLite, https://github.com/Auburn/FastNoiseLite (MIT).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyfastnoiselite.pyfastnoiselite as fnl
from numpy.typing import ArrayLike, NDArray

from mech2ep.errors import Mech2epError

__all__ = [
    "DEFAULT_BLOCK_SIZE",
    "DEFAULT_SCAR_BLOCK_SIZE",
    "P_SCAR_RANGE",
    "XI_H_MAX",
    "XI_H_RANGE",
    "Heterogeneity",
    "make_heterogeneity",
    "perlin_noise",
    "select_top_fraction",
]

#: Lattice spacing (mm) of the diffusion and gating noise: blobs of 1–2 cm (module docstring).
DEFAULT_BLOCK_SIZE = 15.0
#: Lattice spacing (mm) of the scar noise: about five 1–3 cm patches for p_scar ∈ [0.05, 0.2].
DEFAULT_SCAR_BLOCK_SIZE = 25.0
#: The paper's Table 3 ranges (uniform draws), for callers that sample parameters.
XI_H_RANGE = (0.0, 0.3)
P_SCAR_RANGE = (0.0, 0.2)
#: |ξ| ≤ 1, so 1 + ξ_h ξ > 0 for every ξ_h below this bound.
XI_H_MAX = 1.0
#: Seeds are drawn from [0, 2³¹ − 1): FastNoiseLite takes a C int.
_SEED_HIGH = 2**31 - 1
#: The order in which the three seeds are drawn from the rng.
REALISATIONS = ("diffusion", "gate", "scar")


def _check_positions(positions: ArrayLike) -> NDArray[np.float64]:
    try:
        x = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise Mech2epError(f"positions: not a numeric (N, 3) array ({err})") from None
    if x.ndim != 2 or x.shape[1] != 3 or x.shape[0] == 0:
        raise Mech2epError(f"positions: shape {x.shape}, expected (N, 3) with N ≥ 1, in mm")
    if not np.all(np.isfinite(x)):
        raise Mech2epError("positions: contains NaN or infinite coordinates")
    return x


def _check_length(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise Mech2epError(f"{name} = {value!r}: must be a positive length in mm") from None
    if not (math.isfinite(v) and v > 0.0):
        raise Mech2epError(f"{name} = {value!r}: must be a positive length in mm")
    return v


def perlin_noise(positions: ArrayLike, block_size: float, seed: int) -> NDArray[np.float64]:
    """Improved Perlin noise at particle positions.

    Parameters
    ----------
    positions : (N, 3) array_like
        Evaluation points, mm.
    block_size : float
        Lattice spacing of the noise, mm (FastNoiseLite ``frequency = 1/block_size``). The noise
        is 0 at integer multiples of ``block_size`` in all three coordinates.
    seed : int
        FastNoiseLite seed, a 32-bit signed integer; different seeds give independent fields.

    Returns
    -------
    (N,) float64
        ξ(x_i) ∈ [−1, 1] (dimensionless): mean 0, standard deviation ≈ 0.26, computed in
        float32 by FastNoiseLite and clipped to [−1, 1] against rounding.

    Raises
    ------
    Mech2epError
        If positions are not a finite (N, 3) array, ``block_size`` is not positive or ``seed``
        is not a 32-bit integer.

    Notes
    -----
    Gradient noise of Perlin (1985) with the quintic fade and 12 edge gradients of
    Perlin (2002), as implemented in FastNoiseLite (see the module docstring for its hash and
    scaling). The field is a fixed function of ``x / block_size`` for a given seed.
    """
    x = _check_positions(positions)
    length = _check_length("block_size", block_size)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise Mech2epError(f"seed = {seed!r}: must be an integer")
    if not -(2**31) <= int(seed) < 2**31:
        raise Mech2epError(f"seed = {seed}: must fit a 32-bit signed integer")
    noise = fnl.FastNoiseLite(int(seed))
    noise.noise_type = fnl.NoiseType.NoiseType_Perlin
    noise.fractal_type = fnl.FractalType.FractalType_None
    noise.rotation_type_3d = fnl.RotationType3D.RotationType3D_None
    noise.frequency = 1.0 / length
    coords = np.ascontiguousarray(x.T, dtype=np.float32)
    values = np.asarray(noise.gen_from_coords(coords), dtype=np.float64)
    return np.clip(values, -1.0, 1.0)


def select_top_fraction(
    values: ArrayLike, fraction: float, weights: ArrayLike | None = None
) -> NDArray[np.bool_]:
    """Mark the highest values until their weight reaches a fraction of the total.

    Parameters
    ----------
    values : (N,) array_like
        Scores; the highest are selected first. Ties are broken by index (lower first).
    fraction : float
        Target fraction of the total weight, in [0, 1].
    weights : (N,) array_like, optional
        Positive weights (e.g. particle volumes, mm³); every weight is 1 when omitted.

    Returns
    -------
    (N,) bool
        The selection: the shortest prefix of the ranking whose weight is ≥ fraction · total
        (up to a relative 1e-12 for rounding). The selected fraction therefore lies in
        [fraction, fraction + max(weights)/total); it is exactly 0 for fraction 0.
    """
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    n = v.size
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64).reshape(-1)
    order = np.argsort(-v, kind="stable")
    cumulative = np.concatenate([[0.0], np.cumsum(w[order])])
    total = cumulative[-1]
    target = fraction * total
    count = int(np.searchsorted(cumulative, target - 1e-12 * total, side="left"))
    selected = np.zeros(n, dtype=bool)
    selected[order[: min(count, n)]] = True
    return selected


@dataclass(frozen=True)
class Heterogeneity:
    """Per-particle heterogeneity of one simulation (paper, "Spatial Heterogeneity Generation").

    Attributes
    ----------
    diffusion_scale : (N,) float64
        c_i = 1 + ξ_h ξ_i, the factor on particle i's diffusion tensor; in [1 − ξ_h, 1 + ξ_h].
    gate_scale : (N,) float64
        1 + ξ_h ξ'_i, the factor on the rates of the slow/gating variables.
    scar : (N,) bool
        Non-conducting, non-contracting particles (from a third realisation ξ''). The scales
        are left as drawn on scar particles: the solver switches them off.
    scar_noise_threshold : float
        Smallest ξ'' among scar particles (+inf when there is no scar).
    xi_h, p_scar : float
        Noise strength and requested scar fraction.
    block_size, scar_block_size : float
        Noise lattice spacings, mm.
    seeds : tuple[int, int, int]
        FastNoiseLite seeds of the diffusion, gating and scar realisations, in that order.
    scar_by_volume : bool
        Whether p_scar was met by volume (else by particle count).

    The arrays are read-only, so they stay what :meth:`provenance` says; copy them to modify.
    """

    diffusion_scale: NDArray[np.float64]
    gate_scale: NDArray[np.float64]
    scar: NDArray[np.bool_]
    scar_noise_threshold: float
    xi_h: float
    p_scar: float
    block_size: float
    scar_block_size: float
    seeds: tuple[int, int, int]
    scar_by_volume: bool

    @property
    def n_particles(self) -> int:
        """Number of particles."""
        return int(self.diffusion_scale.size)

    def scar_fraction(self, volume: ArrayLike | None = None) -> float:
        """Scar fraction of the tissue: by volume (mm³ per particle) if given, else by count."""
        if volume is None:
            return float(self.scar.mean())
        v = np.asarray(volume, dtype=np.float64)
        return float(v[self.scar].sum() / v.sum())

    def provenance(self) -> dict[str, Any]:
        """The parameters that reproduce these fields, as plain JSON-ready values."""
        return {
            "xi_h": self.xi_h,
            "p_scar": self.p_scar,
            "block_size_mm": self.block_size,
            "scar_block_size_mm": self.scar_block_size,
            "seeds": dict(zip(REALISATIONS, self.seeds, strict=True)),
            "scar_by_volume": self.scar_by_volume,
            "scar_noise_threshold": (
                self.scar_noise_threshold if math.isfinite(self.scar_noise_threshold) else None
            ),
            "noise": "FastNoiseLite NoiseType_Perlin (Perlin 2002), frequency = 1/block_size",
        }


def make_heterogeneity(
    positions: ArrayLike,
    xi_h: float,
    p_scar: float,
    rng: np.random.Generator | int,
    *,
    block_size: float = DEFAULT_BLOCK_SIZE,
    scar_block_size: float = DEFAULT_SCAR_BLOCK_SIZE,
    volume: ArrayLike | None = None,
) -> Heterogeneity:
    """Draw the diffusion and gating scales and the scar of one simulation.

    Parameters
    ----------
    positions : (N, 3) array_like
        Reference particle positions, mm.
    xi_h : float
        Noise strength ξ_h, 0 ≤ ξ_h < 1 (the paper draws it from [0, 0.3]).
    p_scar : float
        Scar fraction in [0, 1] (the paper draws it from [0, 0.2]).
    rng : numpy.random.Generator or int
        Source of the three FastNoiseLite seeds (diffusion, gating, scar — drawn in that order,
        distinct); an int is passed to :func:`numpy.random.default_rng`. A Generator is advanced.
    block_size : float, optional
        Lattice spacing of the diffusion and gating noise, mm (default 15 mm).
    scar_block_size : float, optional
        Lattice spacing of the scar noise, mm (default 25 mm).
    volume : (N,) array_like, optional
        Particle volumes, mm³: the scar fraction is then met by volume, else by count.

    Returns
    -------
    Heterogeneity
        c_i = 1 + ξ_h ξ_i, 1 + ξ_h ξ'_i and the scar mask, whose fraction lies in
        [p_scar, p_scar + one particle) — the particles with the highest ξ'' (ties by index).

    Raises
    ------
    Mech2epError
        For ξ_h outside [0, 1), p_scar outside [0, 1], non-positive block sizes, positions
        that are not a finite (N, 3) array, or volumes that are not positive.

    References
    ----------
    Perlin (1985, 2002); the paper's sections "Spatial Heterogeneity Generation" and
    "Scar Tissue Generation".
    """
    x = _check_positions(positions)
    xi = float(xi_h)
    if not math.isfinite(xi) or xi < 0.0:
        raise Mech2epError(
            f"xi_h = {xi_h}: noise strength must be ≥ 0; use 0 ≤ xi_h < {XI_H_MAX:g} "
            f"(the paper draws 0 to {XI_H_RANGE[1]})"
        )
    if xi >= XI_H_MAX:
        raise Mech2epError(
            f"xi_h = {xi_h}: diffusion scale 1 + xi_h·ξ would reach ≤ 0 (|ξ| ≤ 1); "
            f"use 0 ≤ xi_h < {XI_H_MAX:g} (the paper draws 0 to {XI_H_RANGE[1]})"
        )
    p = float(p_scar)
    if not (math.isfinite(p) and 0.0 <= p <= 1.0):
        raise Mech2epError(
            f"p_scar = {p_scar}: scar fraction must lie in [0, 1] "
            f"(the paper draws 0 to {P_SCAR_RANGE[1]})"
        )
    length = _check_length("block_size", block_size)
    scar_length = _check_length("scar_block_size", scar_block_size)
    weights: NDArray[np.float64] | None = None
    if volume is not None:
        weights = np.asarray(volume, dtype=np.float64)
        if weights.shape != (x.shape[0],):
            raise Mech2epError(
                f"volume: shape {weights.shape}, expected ({x.shape[0]},) like positions"
            )
        if not (np.all(np.isfinite(weights)) and np.all(weights > 0.0)):
            raise Mech2epError("volume: particle volumes must be positive and finite, mm³")
    if rng is None:
        raise Mech2epError("rng: pass an int seed or a numpy Generator (None is not reproducible)")
    gen = np.random.default_rng(rng)
    seeds = tuple(int(s) for s in gen.choice(_SEED_HIGH, size=3, replace=False))
    seed_d, seed_g, seed_s = seeds

    diffusion = 1.0 + xi * perlin_noise(x, length, seed_d)
    gate = 1.0 + xi * perlin_noise(x, length, seed_g)
    if p > 0.0:
        scar_noise = perlin_noise(x, scar_length, seed_s)
        scar = select_top_fraction(scar_noise, p, weights)
        threshold = float(scar_noise[scar].min()) if scar.any() else math.inf
    else:  # no scar: the third realisation is not needed (its seed is still drawn)
        scar = np.zeros(x.shape[0], dtype=bool)
        threshold = math.inf
    for field in (diffusion, gate, scar):
        field.flags.writeable = False  # the fields belong to their provenance: copy to change
    return Heterogeneity(
        diffusion_scale=diffusion,
        gate_scale=gate,
        scar=scar,
        scar_noise_threshold=threshold,
        xi_h=xi,
        p_scar=p,
        block_size=length,
        scar_block_size=scar_length,
        seeds=(seed_d, seed_g, seed_s),
        scar_by_volume=weights is not None,
    )

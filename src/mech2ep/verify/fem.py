"""Checks users run to trust the FEM simulator (``mech2ep verify fem``).

- **conduction**: planar Aliev–Panfilov waves along and across fibres at three element sizes,
  the observed order and the extrapolated speed against the FEM's own fine 1-D cable and the
  analytic front speed (:func:`mech2ep.fem.ep.verify_conduction`);
- **mechanics**: the affine patch test, uniaxial extension and simple shear against their
  Holzapfel–Ogden closed forms, and the volume of a contracting block (≤ 1 %);
- **SPH against FEM** (:mod:`mech2ep.verify.crosscheck`): the activation map of one slab in
  both simulators, and the shortening of one active bar in both.

Each check is judged against :class:`FEMTolerances` (reasons beside each). The JSON document
has the shape of ``verify ep --json``: the measurements, the tolerances, ``check_results``,
``checks`` and ``passed``. Units: mm, ms, kPa, mm/ms; docs/fem.md has the settings and figures.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from mech2ep.verify.crosscheck import BarComparison, SlabComparison, compare_bar, compare_slab
from mech2ep.verify.results import Check, Record, Section, Table, _to_json, check_results

__all__ = [
    "FEMReport",
    "FEMTolerances",
    "MechanicsCase",
    "contracting_block",
    "patch_test",
    "simple_shear",
    "uniaxial_extension",
    "verify_fem",
]

Progress = Callable[[str], None] | None


@dataclass(frozen=True)
class FEMTolerances(Record):
    """Pass/fail bounds of ``verify fem``, each with its reason."""

    #: extrapolated planar speed vs the 1-D cable and the analytic speed: the FEM's own
    #: convergence reaches 0.1 % of the cable, the analytic speed assumes v = 0 ahead of the
    #: front (0.45 % above the cable); 3 % is the issue's bound for verify ep as well
    cv_rel: float = 0.03
    #: patch test, relative to the largest displacement: exact in exact arithmetic, Newton to
    #: 1e-8 of the forces
    patch_rel: float = 1e-6
    #: uniaxial σ₁₁ vs the incompressible closed form: the nearly incompressible body (ν 0.4995)
    #: differs from it by O(1/κ) and the coarse block's lateral faces bulge slightly
    uniaxial_rel: float = 0.01
    #: simple shear at J = 1 exactly: the closed form holds to Newton's tolerance
    shear_rel: float = 1e-6
    #: volume change of a block contracting along its fibres (the issue's 1 %)
    volume: float = 0.01
    #: SPH vs FEM slab: activation maps correlated at least this much (issue 32.2)
    slab_correlation: float = 0.98
    #: SPH vs FEM slab: mean |difference| of activation times over the total activation time
    slab_rel: float = 0.03
    #: SPH vs FEM bar: end displacements within this fraction (issue 32.2)
    bar_rel: float = 0.05


TOLERANCES = FEMTolerances()


@dataclass(frozen=True)
class MechanicsCase(Record):
    """One mechanics check: the computed value, its reference and the relative error."""

    case: str
    value: float
    reference: float
    rel_error: float
    unit: str
    detail: str


def _block_solid(nodes: Any, tets: Any) -> Any:
    from mech2ep.fem.mechanics import MechanicsOptions, QuasiStaticSolid

    n = len(nodes)
    options = MechanicsOptions(boundary="elastic", base_stiffness=0.0)
    fibre, sheet = np.tile([1.0, 0.0, 0.0], (n, 1)), np.tile([0.0, 1.0, 0.0], (n, 1))
    return QuasiStaticSolid(nodes, tets, fibre, sheet, np.zeros(n, bool), options)


def patch_test(seed: int = 7) -> MechanicsCase:
    """An affine displacement prescribed on the boundary of a box whose interior nodes are
    jittered, under a uniform tension of 20 kPa: the interior must reproduce it."""
    from mech2ep.fem.box import box_mesh

    nodes, tets = box_mesh((4.0, 4.0, 4.0), (4, 4, 4))
    rng = np.random.default_rng(seed)
    boundary = np.any((nodes == 0) | (nodes == 4.0), axis=1)
    nodes = nodes + np.where(boundary[:, None], 0.0, 0.2 * rng.uniform(-1, 1, nodes.shape))
    grad_u = np.array([[0.08, 0.05, -0.02], [0.03, -0.06, 0.04], [-0.05, 0.02, 0.07]])
    exact = nodes @ grad_u.T
    solid = _block_solid(nodes, tets)
    solid.prescribe(np.repeat(boundary[:, None], 3, axis=1), exact)
    solid.solve(np.full(len(nodes), 20.0))
    error = float(np.abs(solid.u - exact).max() / np.abs(exact).max())
    return MechanicsCase("patch test", error, 0.0, error, "", "max |u − u_affine| / max |u|")


def _uniaxial_closed_form(m: Any, lam: float) -> float:
    """σ₁₁ − σ₂₂ of the incompressible HO body stretched to λ along its fibres, kPa."""
    matrix = m.a * math.exp(m.b * (lam**2 + 2 / lam - 3)) * (lam**2 - 1 / lam)
    fibre = 2 * m.a_f * (lam**2 - 1) * lam**2 * math.exp(m.b_f * (lam**2 - 1) ** 2)
    return matrix + fibre


def uniaxial_extension(lam: float) -> MechanicsCase:
    """A fibre-aligned 4 × 2 × 2 mm block pulled to λ, lateral faces free: σ₁₁ from the end
    reaction over the current area against the closed form (σ₂₂ = 0)."""
    from mech2ep.fem.box import box_mesh

    length, width = 4.0, 2.0
    nodes, tets = box_mesh((length, width, width), (4, 2, 2))
    n = len(nodes)
    solid = _block_solid(nodes, tets)
    mask = np.zeros((n, 3), bool)
    end0, end1 = np.isclose(nodes[:, 0], 0), np.isclose(nodes[:, 0], length)
    mask[end0 | end1, 0] = True
    origin = np.flatnonzero(np.all(nodes == 0, axis=1))[0]
    side = np.flatnonzero(np.all(np.isclose(nodes, [0, width, 0]), axis=1))[0]
    mask[origin, 1:] = True
    mask[side, 2] = True
    values = np.zeros((n, 3))
    values[end1, 0] = (lam - 1) * length
    solid.prescribe(mask, values)
    for s in (0.5, 1.0):  # two load steps
        solid.target[3 * np.flatnonzero(end1)] = s * (lam - 1) * length
        solid.solve(np.zeros(n))
    x = nodes + solid.u
    area = np.ptp(x[end1, 1]) * np.ptp(x[end1, 2])
    sigma = float(solid.forces()["internal"][end1, 0].sum() / area)
    expected = _uniaxial_closed_form(solid.material, lam)
    detail = f"λ = {lam:g}, ΔV/V = {solid.volume_change():.1e}"
    return MechanicsCase(
        f"uniaxial λ={lam:g}", sigma, expected, sigma / expected - 1, "kPa", detail
    )


def simple_shear(gamma: float = 0.3) -> MechanicsCase:
    """Simple shear F = I + γ e₁⊗e₂ (J = 1) of a 2 mm cube with f₀ = e₁, s₀ = e₂: the top
    face's shear reaction over its area against σ₁₂ = aγe^{bγ²} + 2a_sγ³e^{b_sγ⁴} +
    a_fsγe^{b_fsγ²} (I₄f = 1, I₄s = 1 + γ², I₈ = γ, Ī₁ − 3 = γ²)."""
    from mech2ep.fem.box import box_mesh

    size = 2.0
    nodes, tets = box_mesh((size, size, size), (2, 2, 2))
    solid = _block_solid(nodes, tets)
    boundary = np.any(np.isclose(nodes, 0) | np.isclose(nodes, size), axis=1)
    exact = np.zeros_like(nodes)
    exact[:, 0] = gamma * nodes[:, 1]
    solid.prescribe(np.repeat(boundary[:, None], 3, axis=1), exact)
    solid.solve(np.zeros(len(nodes)))
    top = np.isclose(nodes[:, 1], size)
    shear = float(solid.forces()["internal"][top, 0].sum() / size**2)
    m = solid.material
    expected = (
        m.a * gamma * math.exp(m.b * gamma**2)
        + 2 * m.a_s * gamma**3 * math.exp(m.b_s * gamma**4)
        + m.a_fs * gamma * math.exp(m.b_fs * gamma**2)
    )
    return MechanicsCase(
        f"simple shear γ={gamma:g}", shear, expected, shear / expected - 1, "kPa", "σ₁₂"
    )


def contracting_block(tension: float = 100.0) -> MechanicsCase:
    """A 16 × 4 × 4 mm block clamped at one end, contracting along its fibres under
    ``tension`` kPa: its volume change (the reference is 0)."""
    from mech2ep.fem.mechanics import active_bar

    bar = active_bar(2.0, tension, "clamped", length=16.0, width=4.0)
    change = float(bar["volume_change"])
    detail = f"T_a = {tension:g} kPa, fibre stretch {bar['stretch']:.3f}"
    return MechanicsCase("contracting block", change, 0.0, change, "", detail)


@dataclass(frozen=True)
class FEMReport:
    """The results of ``verify fem``."""

    quick: bool
    conduction: dict[str, Any]
    mechanics: tuple[MechanicsCase, ...]
    slabs: tuple[SlabComparison, ...]
    bar: BarComparison
    seconds: float
    tolerances: FEMTolerances = TOLERANCES

    @property
    def title(self) -> str:
        """The report for people."""
        return "FEM verification (mm, ms, kPa)"

    def sections(self) -> tuple[Section, ...]:
        """Conduction, mechanics, SPH against FEM."""
        tol = self.tolerances
        speed_checks, rows = [], []
        for direction in ("along", "across"):
            row = self.conduction[direction]
            best = row["extrapolated"] if row["converged"] else row["speeds"][-1]
            for reference in ("cable", "analytic"):
                name = f"{direction}-fibre speed vs {reference}"
                if row["converged"]:
                    speed_checks.append(
                        Check.deviation(
                            name, best, row[reference], row[f"error_vs_{reference}"], tol.cv_rel,
                            "mm/ms",
                        )
                    )  # fmt: skip
                else:
                    speed_checks.append(
                        Check.reported(
                            name, best, row[reference], row[f"error_vs_{reference}"], "mm/ms",
                            "not converged: the finest size's speed, no verdict",
                        )
                    )  # fmt: skip
            order = "not converged" if row["order"] is None else f"{row['order']:.2f}"
            for h, v in zip(row["sizes"], row["speeds"], strict=True):
                rows.append((direction, h, v, order))
        anisotropy = self.conduction["anisotropy"]
        speed_checks.append(
            Check.reported(
                "along/across speed ratio", anisotropy["ratio"], anisotropy["expected"],
                anisotropy["ratio"] / anisotropy["expected"] - 1, "", "√(d_ratio) in the continuum",
            )
        )  # fmt: skip
        conduction = Section(
            "conduction",
            "Planar conduction velocity (Aliev-Panfilov, d_iso 0.3, ratio 3)",
            tuple(speed_checks),
            (Table("speeds", ("direction", "h (mm)", "speed (mm/ms)", "order"), tuple(rows)),),
        )
        bounds = {
            "patch test": tol.patch_rel,
            "simple shear": tol.shear_rel,
            "uniaxial": tol.uniaxial_rel,
            "contracting block": tol.volume,
        }
        mechanics = []
        for case in self.mechanics:
            bound = next(b for key, b in bounds.items() if case.case.startswith(key))
            mechanics.append(
                Check.deviation(
                    case.case, case.value, case.reference, case.rel_error, bound, case.unit
                )
            )
        solid = Section("mechanics", "Holzapfel-Ogden closed forms", tuple(mechanics))
        cross = []
        for slab in self.slabs:
            cross.append(
                Check.holds(
                    f"slab dp {slab.dp_mm:g}: activation correlation",
                    slab.correlation >= tol.slab_correlation,
                    f"≥ {tol.slab_correlation:g}",
                    slab.correlation,
                )
            )
            cross.append(
                Check.below(
                    f"slab dp {slab.dp_mm:g}: mean |Δt| / total activation time",
                    slab.relative_difference,
                    tol.slab_rel,
                )
            )
        b = self.bar
        cross.append(
            Check.deviation(
                f"bar end displacement (T_a {b.tension_kPa:g} kPa)", b.fem_end_displacement_mm,
                b.sph_end_displacement_mm, b.relative_difference, tol.bar_rel, "mm",
            )
        )  # fmt: skip
        slab_rows = tuple(
            (s.dp_mm, s.sph_points, s.fem_nodes, s.correlation, s.mean_abs_difference_ms,
             s.total_activation_ms)
            for s in self.slabs
        )  # fmt: skip
        versus = Section(
            "sph_vs_fem",
            "SPH against FEM: the same slab, the same bar",
            tuple(cross),
            (
                Table(
                    "slabs",
                    ("dp (mm)", "SPH points", "FEM nodes", "r", "mean |Δt| (ms)", "total (ms)"),
                    slab_rows,
                ),
            ),
        )
        return conduction, solid, versus

    def check_results(self) -> list[dict[str, Any]]:
        """Every check as the table shows it (the keys of ``verify ep --json``)."""
        return check_results(self.sections())

    @property
    def checks(self) -> dict[str, bool | None]:
        """Each section's verdict."""
        return {s.name: s.passed for s in self.sections()}

    @property
    def passed(self) -> bool | None:
        """Every judged check passes."""
        verdicts = [v for v in self.checks.values() if v is not None]
        return all(verdicts) if verdicts else None

    def as_dict(self) -> dict[str, Any]:
        """The JSON document of ``verify fem``."""
        conduction = {k: v for k, v in self.conduction.items() if k != "passed"}
        return {
            "conduction": conduction,
            "mechanics": [c.as_dict() for c in self.mechanics],
            "sph_vs_fem": {"slabs": [asdict(s) for s in self.slabs], "bar": asdict(self.bar)},
            "settings": {"quick": self.quick, "seconds": round(self.seconds, 1)},
            "tolerances": self.tolerances.as_dict(),
            "check_results": self.check_results(),
            "checks": self.checks,
            "passed": self.passed,
        }

    def to_json(self) -> str:
        """:meth:`as_dict` as JSON text."""
        return _to_json(self.as_dict())


def verify_fem(quick: bool = False, progress: Progress = None) -> FEMReport:
    """Run every FEM check. ``quick``: three element sizes (1, 0.5, 0.25 mm) for the speeds and
    the SPH/FEM slab at dp 1 mm only (about a minute); else four sizes and the slab at 1 and
    0.5 mm."""
    from mech2ep.fem.ep import verify_conduction

    def say(message: str) -> None:
        if progress is not None:
            progress(message)

    started = time.perf_counter()
    say("FEM conduction velocity")
    conduction = verify_conduction(quick=quick)
    say("FEM mechanics: patch test, closed forms, contracting block")
    mechanics = (
        patch_test(),
        uniaxial_extension(1.1),
        uniaxial_extension(1.2),
        simple_shear(0.3),
        contracting_block(),
    )
    slabs = []
    for dp in (1.0,) if quick else (1.0, 0.5):
        say(f"SPH against FEM: slab at dp {dp:g} mm")
        slabs.append(compare_slab(dp))
    say("SPH against FEM: active bar")
    bar = compare_bar()
    return FEMReport(quick, conduction, mechanics, tuple(slabs), bar, time.perf_counter() - started)

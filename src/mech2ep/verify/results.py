"""Typed results of the verification cases, and the JSON documents they make.

Two layers: :class:`Check`, :class:`Table` and :class:`Section` are the generic view a printer
walks (the CLI prints any report from them alone); the case results (``SingleCell``,
``PatchTest``, …) hold what each case measured, with fields named as the keys of the JSON
documents of ``mech2ep verify ep|mechanics --json``, which ``as_dict()`` reproduces key for key.
A report's verdicts come from its sections' checks, so the printed table and the JSON
``checks`` cannot disagree.

Units: mm, ms, kPa, mm/ms, mm²/ms, as each field's name says.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Protocol

#: A cell of a :class:`Table`: text, a number, a yes/no, or empty.
Cell = str | float | int | bool | None


# ---- the generic view ---------------------------------------------------------------------
class Record:
    """A result record whose JSON is its fields (a frozen dataclass mixes this in)."""

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return asdict(self)  # type: ignore[call-overload]


@dataclass(frozen=True)
class Check:
    """One quantity compared with what it should be.

    ``tolerance``: a number bounds ``|error|`` (or, where there is no ``error``, ``value``
    itself); a pair is the plausible range ``[low, high]`` of ``value``; None with a
    ``requirement`` is a condition stated in words. ``passed`` is None where the case reports
    a comparison without a verdict. Build checks with the class methods, which decide
    ``passed`` the one way the tolerance reads.
    """

    name: str
    value: float | None
    reference: float | None = None
    tolerance: float | tuple[float, float] | None = None
    unit: str = ""
    passed: bool | None = None
    error: float | None = None
    requirement: str = ""

    @classmethod
    def deviation(
        cls,
        name: str,
        value: float,
        reference: float,
        error: float,
        tolerance: float,
        unit: str = "",
    ) -> Check:
        """Passes when ``|error| < tolerance``; ``error`` as the case defines it (relative)."""
        return cls(name, value, reference, tolerance, unit, bool(abs(error) < tolerance), error)

    @classmethod
    def below(cls, name: str, value: float, limit: float, unit: str = "") -> Check:
        """Passes when ``value < limit`` (a quantity that is exactly 0 in exact arithmetic)."""
        return cls(name, value, 0.0, limit, unit, bool(value < limit))

    @classmethod
    def within(cls, name: str, value: float, bounds: tuple[float, float], unit: str = "") -> Check:
        """Passes when ``bounds[0] ≤ value ≤ bounds[1]`` (a plausible range, not a reference)."""
        low, high = bounds
        return cls(name, value, None, (low, high), unit, bool(low <= value <= high))

    @classmethod
    def holds(
        cls,
        name: str,
        passed: bool,
        requirement: str,
        value: float | None = None,
        unit: str = "",
        reference: float | None = None,
        error: float | None = None,
    ) -> Check:
        """Passes when a condition stated in words (``requirement``) holds; ``value``,
        ``reference`` and ``error`` are shown, not judged."""
        return cls(name, value, reference, None, unit, bool(passed), error, requirement)

    @classmethod
    def reported(
        cls,
        name: str,
        value: float,
        reference: float | None = None,
        error: float | None = None,
        unit: str = "",
    ) -> Check:
        """A comparison shown without a verdict."""
        return cls(name, value, reference, None, unit, None, error)


def worst(checks: Sequence[Check], summary: str) -> Check:
    """One check standing for many: the one with the largest ``|error|``, named
    ``"{summary}; worst: {its name}"``, which passes only if every one of ``checks`` passes."""
    if not checks:
        raise ValueError("worst() needs at least one check")
    largest = max(checks, key=lambda c: -1.0 if c.error is None else abs(c.error))
    verdicts = [c.passed for c in checks]
    passed = None if None in verdicts else all(verdicts)
    return replace(largest, name=f"{summary}; worst: {largest.name}", passed=passed)


@dataclass(frozen=True)
class Table:
    """Rows of measurements shown as they are, no verdict."""

    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[Cell, ...], ...]


@dataclass(frozen=True)
class Section:
    """One case of a report: its checks, the tables that detail it, and notes.

    ``name`` is the case's key in the JSON document (and in its ``checks``), ``title`` the
    case for people.
    """

    name: str
    title: str
    checks: tuple[Check, ...] = ()
    tables: tuple[Table, ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def passed(self) -> bool | None:
        """All judged checks pass; None where no check carries a verdict."""
        verdicts = [c.passed for c in self.checks if c.passed is not None]
        return all(verdicts) if verdicts else None


class Report(Protocol):
    """What a printer and a JSON writer need of a verification report."""

    @property
    def title(self) -> str:
        """The report for people, with its units."""
        ...

    @property
    def passed(self) -> bool | None:
        """Every judged check passes; None where the report judges nothing."""
        ...

    def sections(self) -> tuple[Section, ...]:
        """The cases, in order, as checks, tables and notes."""
        ...

    def as_dict(self) -> dict[str, Any]:
        """The JSON document of the report."""
        ...

    def to_json(self) -> str:
        """:meth:`as_dict` as JSON text."""
        ...


def _to_json(doc: Mapping[str, Any]) -> str:
    """The JSON text ``verify --json`` writes (indent 1, no trailing newline)."""
    return json.dumps(doc, indent=1)


# ---- electrophysiology --------------------------------------------------------------------
@dataclass(frozen=True)
class SingleCell(Record):
    """One beat from rest: resting u, peak normalised voltage, APD90 (ms), step (ms)."""

    rest_u: float
    peak: float
    apd90_ms: float
    dt_ms: float


@dataclass(frozen=True)
class PlanarCV:
    """A measured conduction velocity (mm/ms) at one spacing (mm), D_iso in mm²/ms."""

    model: str
    dp_mm: float
    d_iso: float
    d_ratio: float
    along_mm_per_ms: float
    across_mm_per_ms: float

    def as_dict(self) -> dict[str, float | str]:
        """JSON-ready fields, named as in ``verify ep``'s documented keys (D_iso, D_ratio)."""
        row: dict[str, float | str] = asdict(self)
        row["D_iso"], row["D_ratio"] = row.pop("d_iso"), row.pop("d_ratio")
        return row


@dataclass(frozen=True)
class ExtrapolatedCV(Record):
    """Planar speeds (mm/ms) extrapolated to dp → 0, the orders used, and whether the
    spacings were in the asymptotic range (:func:`mech2ep.verify.ep.asymptotic_range`:
    None with two spacings, where second order is assumed, not tested)."""

    along_mm_per_ms: float
    across_mm_per_ms: float
    order_along: float
    order_across: float = 2.0
    converged_along: bool | None = None
    converged_across: bool | None = None


@dataclass(frozen=True)
class ReferenceCV:
    """Front speeds (mm/ms) of the 1-D cable and, where known, of the closed form."""

    cable_along_mm_per_ms: float
    cable_across_mm_per_ms: float
    analytic_along_mm_per_ms: float | None = None
    analytic_across_mm_per_ms: float | None = None

    def as_dict(self) -> dict[str, float]:
        """JSON-ready fields; the analytic speeds only where the model has them."""
        return {k: v for k, v in asdict(self).items() if v is not None}


@dataclass(frozen=True)
class ModelEP:
    """The checks of one ionic model: single cell, planar waves, their references."""

    model: str
    single_cell: SingleCell
    cv: tuple[PlanarCV, ...]
    cv_extrapolated: ExtrapolatedCV
    reference_cv: ReferenceCV

    @property
    def along_vs_cable_percent(self) -> float:
        """Extrapolated along-fibre speed against the cable's, %."""
        ext, ref = self.cv_extrapolated, self.reference_cv
        return 100 * (ext.along_mm_per_ms / ref.cable_along_mm_per_ms - 1)

    @property
    def across_vs_cable_percent(self) -> float:
        """Extrapolated cross-fibre speed against the cable's, %."""
        ext, ref = self.cv_extrapolated, self.reference_cv
        return 100 * (ext.across_mm_per_ms / ref.cable_across_mm_per_ms - 1)

    def as_dict(self) -> dict[str, Any]:
        """The model's entry under ``models`` in the JSON document."""
        return {
            **self.single_cell.as_dict(),
            "cv": [row.as_dict() for row in self.cv],
            "cv_extrapolated": self.cv_extrapolated.as_dict(),
            "reference_cv": self.reference_cv.as_dict(),
            "agreement_percent": {
                "along_vs_cable": self.along_vs_cable_percent,
                "across_vs_cable": self.across_vs_cable_percent,
            },
        }

    def section(self) -> Section:
        """Single cell, planar waves by spacing, and their comparisons with the references."""
        ext, ref = self.cv_extrapolated, self.reference_cv
        speed = "mm/ms"
        finest = min(self.cv, key=lambda r: r.dp_mm)
        checks = []
        for direction, limit, at_finest, converged, cable, exact in (
            ("along", ext.along_mm_per_ms, finest.along_mm_per_ms, ext.converged_along,
             ref.cable_along_mm_per_ms, ref.analytic_along_mm_per_ms),
            ("across", ext.across_mm_per_ms, finest.across_mm_per_ms, ext.converged_across,
             ref.cable_across_mm_per_ms, ref.analytic_across_mm_per_ms),
        ):  # fmt: skip
            # not in the asymptotic range: no extrapolated number, the finest spacing's speed
            value = at_finest if converged is False else limit
            where = f"dp {finest.dp_mm:g} (not converged)" if converged is False else "dp → 0"
            for name, reference in (("1-D cable", cable), ("analytic", exact)):
                if reference is not None:
                    checks.append(
                        Check.reported(
                            f"CV {direction}, {where} vs {name}",
                            value,
                            reference,
                            value / reference - 1,
                            speed,
                        )
                    )
        rows: list[tuple[Cell, ...]] = [
            (r.dp_mm, r.along_mm_per_ms, r.across_mm_per_ms) for r in self.cv
        ]
        rows.append(
            (
                "→ 0",
                ext.along_mm_per_ms if ext.converged_along is not False else "not converged",
                ext.across_mm_per_ms if ext.converged_across is not False else "not converged",
            )
        )
        cell = self.single_cell
        return Section(
            self.model,
            self.model,
            tuple(checks),
            (
                Table(
                    f"{self.model}: planar waves ({_orders(ext)})",
                    ("dp mm", "CV along mm/ms", "CV across mm/ms"),
                    tuple(rows),
                ),
            ),
            (
                f"{self.model} single cell: rest u {cell.rest_u:.3g}, peak {cell.peak:.3f}, "
                f"APD90 {cell.apd90_ms:.1f} ms (dt {cell.dt_ms:g} ms)",
            ),
        )


def _orders(ext: ExtrapolatedCV) -> str:
    """How the dp → 0 row was obtained, in words."""
    if ext.converged_along is None and ext.converged_across is None:
        return "extrapolated at an assumed order 2; two spacings cannot test convergence"
    return (
        f"fitted order along {ext.order_along:.2g}, across {ext.order_across:.2g}; "
        "converged where the observed order is within 1 of the scheme's 2"
    )


@dataclass(frozen=True)
class TissueStatistics(Record):
    """Scar fraction and heterogeneity moments on a heart against their targets."""

    particles: int
    p_scar_target: float
    p_scar: float
    one_particle: float
    xi_h: float
    diffusion_scale_mean: float
    diffusion_scale_min: float
    diffusion_scale_max: float
    gate_scale_mean: float

    def section(self) -> Section:
        """Scar fraction against its target (one particle's share is the resolution)."""
        return Section(
            "tissue",
            f"tissue ({self.particles} particles)",
            (
                Check.reported(
                    "scar fraction (volume)",
                    self.p_scar,
                    self.p_scar_target,
                    self.p_scar - self.p_scar_target,
                ),
            ),
            notes=(
                f"tissue: one particle is {self.one_particle:.1e} of the volume; diffusion "
                f"scale mean {self.diffusion_scale_mean:.3f} in [{self.diffusion_scale_min:.3f}, "
                f"{self.diffusion_scale_max:.3f}], gate scale mean {self.gate_scale_mean:.3f} "
                f"(xi_h {self.xi_h:g})",
            ),
        )


@dataclass(frozen=True)
class Reentry:
    """S1–S2 in a slab: is excitation alive at the end, and re-entrant?"""

    model: str
    slab_mm: float
    s2_radius_mm: float
    duration_ms: float
    s2_ms: tuple[float, ...]
    restarts: int
    alive_at_end: bool
    reentrant: bool
    cycle_length_ms: float | None
    wall_s: float

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields (``s2_ms`` a list)."""
        row = asdict(self)
        row["s2_ms"] = list(self.s2_ms)
        return row


@dataclass(frozen=True)
class EPReport:
    """The document of ``mech2ep verify ep``: per model, tissue statistics, reentry.

    It judges nothing (``passed`` is None): the comparisons are reported, and the tests hold
    them to tolerances.
    """

    quick: bool
    dp_mm: tuple[float, ...]
    d_iso: float
    d_ratio: float
    models: tuple[ModelEP, ...]
    tissue: TissueStatistics
    reentry: tuple[Reentry, ...] = ()

    @property
    def title(self) -> str:
        """The report for people, with its units."""
        return (
            f"Electrophysiology verification (D_iso {self.d_iso:g} mm²/ms, "
            f"fibre ratio {self.d_ratio:g})"
        )

    @property
    def passed(self) -> bool | None:
        """None: ``verify ep`` reports comparisons without a verdict."""
        return None

    def sections(self) -> tuple[Section, ...]:
        """Each model, then the tissue statistics, then the reentry runs."""
        out = [m.section() for m in self.models]
        out.append(self.tissue.section())
        if self.reentry:
            rows = tuple(
                (
                    r.model,
                    r.slab_mm,
                    ", ".join(f"{t:g}" for t in r.s2_ms),
                    r.duration_ms,
                    r.alive_at_end,
                    r.reentrant,
                    r.cycle_length_ms,
                    r.restarts,
                )
                for r in self.reentry
            )
            columns = (
                "model",
                "slab mm",
                "S2 ms",
                "duration ms",
                "alive at end",
                "re-entrant",
                "cycle length ms",
                "restarts",
            )
            out.append(
                Section("reentry", "reentry", tables=(Table("S1–S2 reentry", columns, rows),))
            )
        return tuple(out)

    def as_dict(self) -> dict[str, Any]:
        """The JSON document of ``verify ep``."""
        return {
            "models": {m.model: m.as_dict() for m in self.models},
            "settings": {"quick": self.quick, "dp_mm": list(self.dp_mm)},
            "tissue": self.tissue.as_dict(),
            "reentry": {r.model: r.as_dict() for r in self.reentry},
        }

    def to_json(self) -> str:
        """:meth:`as_dict` as JSON text."""
        return _to_json(self.as_dict())


# ---- mechanics ----------------------------------------------------------------------------
@dataclass(frozen=True)
class MechanicsTolerances(Record):
    """Pass/fail tolerances of ``verify mechanics``, stated in its JSON document.

    Relative ones are dimensionless; ranges are (low, high) in the unit their name says.
    """

    # float64 round-off: F is exact for affine motion where the moment eigenvalues ≥ floor
    patch_F_rel_error: float = 1e-12
    patch_net_force_rel: float = 1e-10
    # compressible law (K = 3333 kPa) vs the incompressible closed form: O(σ/K)
    uniaxial_rel: float = 1e-3
    # J = 1 exactly, so the SPH value equals the closed form to round-off
    shear_rel: float = 1e-9
    # beam: |error| must fall with dp, and the p = 2 extrapolation land within 5 % of Timoshenko
    cantilever_extrapolated_rel: float = 0.05
    # free bar: the middle of the bar against the homogeneous stress-free state
    active_bar_rel: float = 0.01
    # heart: physiological plausibility (ranges, not references)
    heart_delay_ms: tuple[float, float] = (5.0, 150.0)
    heart_peak_displacement_mm: tuple[float, float] = (0.5, 30.0)
    heart_peak_fiber_strain: tuple[float, float] = (0.02, 0.4)


@dataclass(frozen=True)
class PatchTest:
    """Affine motion of a block: the worst ‖F − A‖/‖A‖ and the interior force ratio."""

    particles: int
    A: tuple[tuple[float, ...], ...]
    correction_floor: float
    F_rel_error: float
    interior_particles: int
    net_force_rel: float

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields (``A`` as nested lists)."""
        row = asdict(self)
        row["A"] = [list(r) for r in self.A]
        return row


@dataclass(frozen=True)
class UniaxialCase(Record):
    """Uniaxial fibre stress (kPa) of one material set at one stretch, SPH vs closed form."""

    material: str
    k_a: float
    stretch: float
    lateral_stretch: float
    P11_kPa: float
    P11_traction_kPa: float
    P11_analytic_kPa: float
    rel_error: float


@dataclass(frozen=True)
class ShearCase(Record):
    """Simple-shear stress (kPa) of one material set at one shear, SPH vs closed form."""

    material: str
    gamma: float
    P12_kPa: float
    P12_traction_kPa: float
    analytic_kPa: float
    rel_error: float


@dataclass(frozen=True)
class CantileverRun(Record):
    """Tip deflection (mm) of the clamped beam at one spacing (mm), settled."""

    dp_mm: float
    particles: int
    deflection_mm: float
    analytic_mm: float
    euler_bernoulli_mm: float
    rel_error: float
    substeps: int
    converged: bool
    wall_s: float


@dataclass(frozen=True)
class CantileverExtrapolation:
    """Tip deflection (mm) extrapolated to dp → 0 against Timoshenko at the tip."""

    deflection_mm: float
    analytic_mm: float
    rel_error: float
    assumed_order: float
    observed_order: float | None = None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields; ``observed_order`` only where three spacings give one."""
        return {k: v for k, v in asdict(self).items() if k != "observed_order" or v is not None}


@dataclass(frozen=True)
class ActiveBar(Record):
    """A free bar under a uniform fibre tension (kPa), settled: stretches vs the exact state."""

    material: str
    dp_mm: float
    particles: int
    tension_kPa: float
    stretch: float
    stretch_analytic: float
    rel_error: float
    sheet_stretch: float
    sheet_stretch_analytic: float
    stretch_1d_incompressible: float
    substeps: int
    converged: bool
    wall_s: float


@dataclass(frozen=True)
class HeartBeat(Record):
    """A focal beat on a heart with mechanics: displacement (mm), strain, thickening, delay
    (ms) from activation to shortening."""

    template: int
    seed: int
    dp_mm: float
    duration_ms: float
    device: str
    particles: int
    activated_fraction: float
    peak_displacement_mm: float
    peak_displacement_time_ms: float
    peak_fiber_strain: float
    fiber_strain_p99: float
    wall_thickening: float
    wall_pairs: int
    reference_wall_thickness_mm: float
    activation_contraction_delay_ms: float
    delay_particles: int
    mechanics_dt_ms: float
    mechanics_substeps: int
    wall_s: float


@dataclass(frozen=True)
class MechanicsReport:
    """The document of ``mech2ep verify mechanics``; ``passed`` when every check passes."""

    quick: bool
    cantilever_dp_mm: tuple[float, ...]
    heart_dp_mm: float
    heart_duration_ms: float
    tolerances: MechanicsTolerances
    patch_test: PatchTest
    uniaxial_fiber: tuple[UniaxialCase, ...]
    shear: tuple[ShearCase, ...]
    cantilever: tuple[CantileverRun, ...]
    cantilever_extrapolated: CantileverExtrapolation
    active_bar: ActiveBar
    heart: HeartBeat
    #: wall time per case, s
    wall_s: Mapping[str, float] = field(default_factory=dict)

    @property
    def title(self) -> str:
        """The report for people, with its units."""
        return "Mechanics verification (mm, ms, kPa)"

    @property
    def checks(self) -> dict[str, bool]:
        """Each case's verdict, by the case's key."""
        return {s.name: bool(s.passed) for s in self.sections() if s.checks}

    @property
    def passed(self) -> bool:
        """Every case passes."""
        return all(self.checks.values())

    def sections(self) -> tuple[Section, ...]:
        """Patch test, closed forms, cantilever, active bar, heart, then the wall times."""
        tol = self.tolerances
        patch = self.patch_test
        n_uni, n_shear = len(self.uniaxial_fiber), len(self.shear)
        mean = [
            Check.deviation(
                f"{r.material} k_a {r.k_a:g} λ {r.stretch:g}",
                r.P11_kPa,
                r.P11_analytic_kPa,
                r.rel_error,
                tol.uniaxial_rel,
                "kPa",
            )
            for r in self.uniaxial_fiber
        ]
        traction = [
            Check.deviation(
                f"{r.material} k_a {r.k_a:g} λ {r.stretch:g}",
                r.P11_traction_kPa,
                r.P11_analytic_kPa,
                r.P11_traction_kPa / r.P11_analytic_kPa - 1,
                tol.uniaxial_rel,
                "kPa",
            )
            for r in self.uniaxial_fiber
        ]
        shear = [
            Check.deviation(
                f"{r.material} γ {r.gamma:g}",
                r.P12_kPa,
                r.analytic_kPa,
                r.rel_error,
                tol.shear_rel,
                "kPa",
            )
            for r in self.shear
        ]
        beam = sorted(self.cantilever, key=lambda r: -r.dp_mm)
        errors = [abs(r.rel_error) for r in beam]
        ext = self.cantilever_extrapolated
        bar, heart = self.active_bar, self.heart
        wall = ", ".join(f"{k.replace('_', ' ')} {v:.1f} s" for k, v in self.wall_s.items())
        return (
            Section(
                "patch_test",
                "patch test",
                (
                    Check.below(
                        f"max ‖F − A‖/‖A‖ ({patch.particles} particles)",
                        patch.F_rel_error,
                        tol.patch_F_rel_error,
                    ),
                    Check.below(
                        f"interior |f| / max |f| ({patch.interior_particles} particles)",
                        patch.net_force_rel,
                        tol.patch_net_force_rel,
                    ),
                ),
            ),
            Section(
                "uniaxial_fiber",
                "uniaxial fibre",
                (
                    worst(mean, f"P11, mean stress, {n_uni} cases"),
                    worst(traction, f"P11, traction on a half, {n_uni} cases"),
                ),
            ),
            Section("shear", "simple shear", (worst(shear, f"P12, mean stress, {n_shear} cases"),)),
            Section(
                "cantilever",
                "cantilever",
                (
                    *(
                        Check.holds(
                            f"tip deflection, dp {r.dp_mm:.3g} ({r.particles} particles)",
                            r.converged,
                            "settled",
                            r.deflection_mm,
                            "mm",
                            reference=r.analytic_mm,
                            error=r.rel_error,
                        )
                        for r in beam
                    ),
                    Check.holds(
                        "|error| falls as dp does",
                        all(b < a for a, b in itertools.pairwise(errors)),
                        "falls with dp",
                    ),
                    Check.deviation(
                        f"tip deflection, extrapolated dp → 0 (order {ext.assumed_order:g})",
                        ext.deflection_mm,
                        ext.analytic_mm,
                        ext.rel_error,
                        tol.cantilever_extrapolated_rel,
                        "mm",
                    ),
                ),
            ),
            Section(
                "active_bar",
                "active bar",
                (
                    Check.holds("sub-steps to rest", bar.converged, "settled", float(bar.substeps)),
                    Check.deviation(
                        f"fibre stretch at T_a {bar.tension_kPa:g} kPa (error of 1 − λ)",
                        bar.stretch,
                        bar.stretch_analytic,
                        bar.rel_error,
                        tol.active_bar_rel,
                    ),
                ),
                notes=(
                    f"active bar: sheet stretch {bar.sheet_stretch:.4f} (exact "
                    f"{bar.sheet_stretch_analytic:.4f}); the 1-D incompressible balance, which "
                    f"ignores the sheets, gives λ {bar.stretch_1d_incompressible:.4f}",
                ),
            ),
            Section(
                "heart",
                "heart beat",
                (
                    Check.within(
                        "activation → 50 % shortening (median)",
                        heart.activation_contraction_delay_ms,
                        tol.heart_delay_ms,
                        "ms",
                    ),
                    Check.within(
                        "peak displacement",
                        heart.peak_displacement_mm,
                        tol.heart_peak_displacement_mm,
                        "mm",
                    ),
                    Check.within(
                        "peak |λ_f − 1|", heart.peak_fiber_strain, tol.heart_peak_fiber_strain
                    ),
                ),
                (
                    Table(
                        f"heart {heart.template}, seed {heart.seed}, dp {heart.dp_mm:g} mm, "
                        f"{heart.particles} particles, {heart.duration_ms:g} ms",
                        ("quantity", "value", "unit"),
                        (
                            ("activated by the end", heart.activated_fraction, ""),
                            ("peak displacement at", heart.peak_displacement_time_ms, "ms"),
                            ("|λ_f − 1|, 99th percentile of the peaks", heart.fiber_strain_p99, ""),
                            ("LV free-wall thickening", heart.wall_thickening, ""),
                            ("LV free-wall thickness", heart.reference_wall_thickness_mm, "mm"),
                            ("particles in the delay's median", heart.delay_particles, ""),
                            ("mechanics sub-steps", heart.mechanics_substeps, ""),
                        ),
                    ),
                ),
            ),
            Section("wall_s", "wall time", notes=(f"wall time: {wall}",) if wall else ()),
        )

    def as_dict(self) -> dict[str, Any]:
        """The JSON document of ``verify mechanics``."""
        return {
            "settings": {
                "quick": self.quick,
                "cantilever_dp_mm": list(self.cantilever_dp_mm),
                "heart_dp_mm": self.heart_dp_mm,
                "heart_duration_ms": self.heart_duration_ms,
            },
            "tolerances": self.tolerances.as_dict(),
            "patch_test": self.patch_test.as_dict(),
            "uniaxial_fiber": [r.as_dict() for r in self.uniaxial_fiber],
            "shear": [r.as_dict() for r in self.shear],
            "cantilever": [r.as_dict() for r in self.cantilever],
            "cantilever_extrapolated": self.cantilever_extrapolated.as_dict(),
            "active_bar": self.active_bar.as_dict(),
            "heart": self.heart.as_dict(),
            "wall_s": dict(self.wall_s),
            "checks": self.checks,
            "passed": self.passed,
        }

    def to_json(self) -> str:
        """:meth:`as_dict` as JSON text."""
        return _to_json(self.as_dict())

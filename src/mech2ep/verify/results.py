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
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Protocol

from mech2ep.sim.ionic.mitchell_schaeffer import MSParams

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
        requirement: str = "",
    ) -> Check:
        """A comparison shown without a verdict; ``requirement`` says why there is none."""
        return cls(name, value, reference, None, unit, None, error, requirement)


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


def check_results(sections: Sequence[Section]) -> list[dict[str, Any]]:
    """Every check of ``sections`` as the table shows it, the ``check_results`` of a report's
    JSON: case, quantity, value, reference, error, tolerance, unit, requirement, passed (None:
    reported without a verdict)."""
    out = []
    for section in sections:
        for c in section.checks:
            tolerance = list(c.tolerance) if isinstance(c.tolerance, tuple) else c.tolerance
            out.append(
                {
                    "case": section.name,
                    "quantity": c.name,
                    "value": c.value,
                    "reference": c.reference,
                    "error": c.error,
                    "tolerance": tolerance,
                    "unit": c.unit,
                    "requirement": c.requirement,
                    "passed": c.passed,
                }
            )
    return out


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
def _ms_apd_floor_ms() -> float:
    """MS's APD from rest without the slow passage, τ_close ln(τ_out/(4 τ_in)) (ms): the
    plateau (the upper root of h u(1 − u) = τ_in/τ_out) exists while the closing gate
    h = e^(−t/τ_close) stays above 4 τ_in/τ_out, so APD90 cannot be shorter (docs/models.md)."""
    p = MSParams()
    return p.tau_close * math.log(p.tau_out / (4.0 * p.tau_in))


#: APD90 (ms) of a ventricular action potential at rest: human ventricular APD90 at slow
#: rates is about 250–350 ms, and 50 ms either side admits the sets not fitted to human cells.
PHYSIOLOGICAL_APD90_MS = (200.0, 400.0)


def _apd90_ranges() -> dict[str, tuple[float, float]]:
    """Per-model APD90 ranges (ms): the physiological one, MS's floor from its closed form."""
    low, high = PHYSIOLOGICAL_APD90_MS
    return {
        "AP": (low, high),
        "FK": (low, high),
        "MS": (round(_ms_apd_floor_ms(), 1), high),
        "BOCF": (low, high),
    }


@dataclass(frozen=True)
class EPTolerances(Record):
    """Pass/fail tolerances of ``verify ep``, stated in its JSON document (their measurements:
    docs/electrophysiology.md, "Tolerances and exit status").

    Relative ones are dimensionless; ranges are (low, high) in the unit their name says. A
    planar speed is held to ``cv_*_rel`` plus its extrapolation's uncertainty, (F_s − 1)·|v₀ −
    v_finest|/v₀ with Roache's safety factor F_s (the grid convergence index); a speed outside
    the asymptotic range gets no verdict.
    """

    # single cell: max_dt keeps a resting cell's peak within 1 % of a converged step
    # (docs/ionic.md) and the converged peak lies 0.2 % from the u the voltage maps to 1
    peak_abs: float = 0.02
    # APD90 from rest: physiological ranges (PHYSIOLOGICAL_APD90_MS); MS's floor is its
    # closed-form plateau length τ_close ln(τ_out/(4 τ_in)) = 241.4 ms
    apd90_ms: Mapping[str, tuple[float, float]] = field(default_factory=_apd90_ranges)
    # slab vs 1-D cable: what extrapolating in dp leaves, the slab's fixed 0.05 ms step
    # (halving it moves the dp 0.5 speed by 0.03 % AP, 0.16 % MS, 0.40 % FK, 0.73 % BOCF:
    # ≤ 1.5 % at first order) and the cable's dx (halving it: ≤ 0.03 %)
    cv_cable_rel: float = 0.02
    # slab vs the closed form: the cable's 2 % plus the closed form's own 1 % (next field)
    cv_analytic_rel: float = 0.03
    # the cable vs the closed form, which freezes the recovery variable ahead of the front:
    # the cable, converged in dx, sits 0.55 % below it for AP and MS
    cable_vs_analytic_rel: float = 0.01
    # Roache's safety factors: three spacings in the asymptotic range (observed order), two
    # spacings (order assumed, so (F_s − 1) = 2 covers an order anywhere in [1, ∞))
    gci_safety_three_spacings: float = 1.25
    gci_safety_two_spacings: float = 3.0
    # scar: thresholding by volume lands in [p_scar, p_scar + one particle's volume fraction)
    scar_particles: float = 1.0
    # mean of c = 1 + ξ_h ξ and of the gate scale: 5 σ of the per-draw mean over 20 draws
    # (σ = 0.0038 at ξ_h 0.3, so 0.0127 ξ_h; docs/heterogeneity.md)
    heterogeneity_mean_per_xi_h: float = 0.065
    # std(c)/ξ_h: the noise's std 0.26; 0.249–0.276 over 20 draws on a heart
    heterogeneity_std_per_xi_h: tuple[float, float] = (0.2, 0.32)

    def apd90_range(self, model: str) -> tuple[float, float]:
        """The APD90 range (ms) of ``model``; the physiological one for a model not listed."""
        return self.apd90_ms.get(model.upper(), PHYSIOLOGICAL_APD90_MS)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields (``apd90_ms`` by model)."""
        row = asdict(self)
        row["apd90_ms"] = {k: list(v) for k, v in self.apd90_ms.items()}
        return row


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

    def section(self, tol: EPTolerances | None = None) -> Section:
        """Single cell, planar waves by spacing, and their comparisons with the references,
        judged against ``tol`` (the defaults where None)."""
        tol = tol or EPTolerances()
        ext, ref, cell = self.cv_extrapolated, self.reference_cv, self.single_cell
        apd = tol.apd90_range(self.model)
        checks = [
            Check.deviation(
                "peak of one beat from rest", cell.peak, 1.0, cell.peak - 1, tol.peak_abs
            ),
            Check.within("APD90 of one beat from rest", cell.apd90_ms, apd, "ms"),
        ]
        for direction, limit, converged, cable, exact in (
            ("along", ext.along_mm_per_ms, ext.converged_along, ref.cable_along_mm_per_ms,
             ref.analytic_along_mm_per_ms),
            ("across", ext.across_mm_per_ms, ext.converged_across, ref.cable_across_mm_per_ms,
             ref.analytic_across_mm_per_ms),
        ):  # fmt: skip
            checks += self._speed_checks(direction, limit, converged, cable, exact, tol)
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

    def _speed_checks(
        self,
        direction: str,
        limit: float,
        converged: bool | None,
        cable: float,
        exact: float | None,
        tol: EPTolerances,
    ) -> list[Check]:
        """One direction's speed (mm/ms) against the cable and the closed form, and the cable
        against the closed form.

        Converged (or two spacings, order assumed): the dp → 0 speed, within the reference's
        tolerance plus the extrapolation's uncertainty (F_s − 1)·|v₀ − v_finest|/v₀. Not in
        the asymptotic range: the finest spacing's speed, reported without a verdict (a wave
        that did not cross the slab there still fails).
        """
        finest = min(self.cv, key=lambda r: r.dp_mm)
        at_finest = finest.along_mm_per_ms if direction == "along" else finest.across_mm_per_ms
        unconverged = converged is False and math.isfinite(at_finest)
        value = at_finest if converged is False else limit
        where = f"dp {finest.dp_mm:g} (not converged)" if converged is False else "dp → 0"
        safety = tol.gci_safety_two_spacings if converged is None else tol.gci_safety_three_spacings
        band = (safety - 1.0) * abs(limit - at_finest) / abs(limit) if limit else math.nan
        checks = []
        for name, reference, allowed in (
            ("1-D cable", cable, tol.cv_cable_rel),
            ("analytic", exact, tol.cv_analytic_rel),
        ):
            if reference is None:
                continue
            label = f"CV {direction}, {where} vs {name}"
            error = value / reference - 1
            if unconverged:
                checks.append(
                    Check.reported(label, value, reference, error, "mm/ms", "not converged")
                )
            else:
                checks.append(
                    Check.deviation(label, value, reference, error, allowed + band, "mm/ms")
                )
        if exact is not None:
            checks.append(
                Check.deviation(
                    f"1-D cable {direction} vs analytic",
                    cable,
                    exact,
                    cable / exact - 1,
                    tol.cable_vs_analytic_rel,
                    "mm/ms",
                )
            )
        return checks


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
    diffusion_scale_std: float | None = None

    def section(self, tol: EPTolerances | None = None) -> Section:
        """Scar fraction against its target (one particle's share is the resolution), and the
        moments of c = 1 + ξ_h ξ and of the gate scale against the noise's."""
        tol = tol or EPTolerances()
        xi = self.xi_h
        mean_tol = tol.heterogeneity_mean_per_xi_h * xi
        bounds = (1.0 - xi, 1.0 + xi)
        checks = [
            Check.deviation(
                "scar fraction (volume)",
                self.p_scar,
                self.p_scar_target,
                self.p_scar - self.p_scar_target,
                tol.scar_particles * self.one_particle,
            )
        ]
        if xi > 0:
            checks += [
                Check.deviation(
                    "diffusion scale mean",
                    self.diffusion_scale_mean,
                    1.0,
                    self.diffusion_scale_mean - 1.0,
                    mean_tol,
                ),
                Check.within("diffusion scale min", self.diffusion_scale_min, bounds),
                Check.within("diffusion scale max", self.diffusion_scale_max, bounds),
                Check.deviation(
                    "gate scale mean",
                    self.gate_scale_mean,
                    1.0,
                    self.gate_scale_mean - 1.0,
                    mean_tol,
                ),
            ]
            if self.diffusion_scale_std is not None:
                checks.append(
                    Check.within(
                        "diffusion scale std / ξ_h",
                        self.diffusion_scale_std / xi,
                        tol.heterogeneity_std_per_xi_h,
                    )
                )
        return Section(
            "tissue",
            f"tissue ({self.particles} particles)",
            tuple(checks),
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

    def checks(self) -> tuple[Check, Check]:
        """Alive in the last 200 ms, and re-entrant (no tolerance: either holds or not)."""
        return (
            Check.holds(
                f"{self.model}: alive at the end", self.alive_at_end, "excited, last 200 ms"
            ),
            Check.holds(
                f"{self.model}: re-entrant (cycle length)",
                self.reentrant,
                "2nd activation after S2",
                self.cycle_length_ms,
                "ms",
            ),
        )


@dataclass(frozen=True)
class EPReport:
    """The document of ``mech2ep verify ep``: per model, tissue statistics, reentry.

    ``passed`` is False when a check falls outside its tolerance; a speed outside the
    asymptotic range is reported without a verdict and fails nothing.
    """

    quick: bool
    dp_mm: tuple[float, ...]
    d_iso: float
    d_ratio: float
    models: tuple[ModelEP, ...]
    tissue: TissueStatistics
    reentry: tuple[Reentry, ...] = ()
    tolerances: EPTolerances = field(default_factory=EPTolerances)

    @property
    def title(self) -> str:
        """The report for people, with its units."""
        return (
            f"Electrophysiology verification (D_iso {self.d_iso:g} mm²/ms, "
            f"fibre ratio {self.d_ratio:g})"
        )

    @property
    def checks(self) -> dict[str, bool | None]:
        """Each case's verdict by its key (a model, ``tissue``, ``reentry``); None where the
        case judged nothing."""
        return {s.name: s.passed for s in self.sections() if s.checks}

    @property
    def passed(self) -> bool | None:
        """No judged check fails; None where nothing was judged."""
        verdicts = [v for v in self.checks.values() if v is not None]
        return all(verdicts) if verdicts else None

    def sections(self) -> tuple[Section, ...]:
        """Each model, then the tissue statistics, the reentry runs and the tolerances."""
        tol = self.tolerances
        out = [m.section(tol) for m in self.models]
        out.append(self.tissue.section(tol))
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
                Section(
                    "reentry",
                    "reentry",
                    tuple(c for r in self.reentry for c in r.checks()),
                    (Table("S1–S2 reentry", columns, rows),),
                )
            )
        spacings = "two" if len(self.dp_mm) < 3 else "three"
        safety = (
            tol.gci_safety_two_spacings if len(self.dp_mm) < 3 else tol.gci_safety_three_spacings
        )
        out.append(
            Section(
                "tolerances",
                "tolerances",
                notes=(
                    f"tolerances: CV within {tol.cv_cable_rel:.0%} of the cable "
                    f"({tol.cv_analytic_rel:.0%} of the closed form) plus "
                    f"{safety - 1:g} × |v₀ − v_finest|/v₀ (safety factor {safety:g}, "
                    f"{spacings} spacings); not converged: reported, not judged",
                ),
            )
        )
        return tuple(out)

    def check_results(self) -> list[dict[str, Any]]:
        """Every check as the table shows it (:func:`check_results`)."""
        return check_results(self.sections())

    def as_dict(self) -> dict[str, Any]:
        """The JSON document of ``verify ep``: the measurements, then the tolerances and the
        verdicts (added after the measurements, whose keys are unchanged)."""
        return {
            "models": {m.model: m.as_dict() for m in self.models},
            "settings": {"quick": self.quick, "dp_mm": list(self.dp_mm)},
            "tissue": self.tissue.as_dict(),
            "reentry": {r.model: r.as_dict() for r in self.reentry},
            "tolerances": self.tolerances.as_dict(),
            "check_results": self.check_results(),
            "checks": self.checks,
            "passed": self.passed,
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

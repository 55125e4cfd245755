"""``mech2ep verify ep``: the table and the JSON document users trust the solver by; the typed
results and the rule that the solvers do not import verification."""

from __future__ import annotations

import ast
import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cli_run import mech2ep_in_process
from mech2ep.cli.verify import print_report
from mech2ep.verify import Check, EPReport, Section
from mech2ep.verify.ep import (
    TOLERANCES,
    analytic_speed,
    asymptotic_range,
    extrapolate,
    single_cell,
)
from mech2ep.verify.results import (
    ExtrapolatedCV,
    ModelEP,
    PlanarCV,
    Reentry,
    ReferenceCV,
    SingleCell,
    TissueStatistics,
    worst,
)

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "mech2ep"


def test_verify_ep_quick_writes_the_documented_json(tmp_path) -> None:
    out = tmp_path / "ep.json"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "mech2ep",
            "verify",
            "ep",
            "--quick",
            "--model",
            "AP",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert "AP" in result.stdout and "scar fraction" in result.stdout
    doc = json.loads(out.read_text())
    ap = doc["models"]["AP"]
    assert {"apd90_ms", "peak", "cv", "cv_extrapolated", "reference_cv"} <= set(ap)
    assert [row["dp_mm"] for row in ap["cv"]] == [1.0, 0.5]
    for row in ap["cv"]:
        assert {"dp_mm", "D_iso", "D_ratio", "along_mm_per_ms", "across_mm_per_ms"} <= set(row)
    # Quick mode extrapolates two spacings at second order: within 3 % of the 1-D cable.
    assert abs(ap["agreement_percent"]["along_vs_cable"]) < 3.0
    assert abs(ap["agreement_percent"]["across_vs_cable"]) < 3.0
    assert (
        abs(doc["tissue"]["p_scar"] - doc["tissue"]["p_scar_target"])
        <= doc["tissue"]["one_particle"]
    )
    ap_reentry = doc["reentry"]["AP"]
    assert ap_reentry["alive_at_end"] and ap_reentry["reentrant"], ap_reentry
    # the verdicts: every case and every check passes (AP is resolved at dp 0.5 mm)
    assert doc["passed"] is True and doc["checks"] == {"AP": True, "tissue": True, "reentry": True}
    assert all(c["passed"] is True for c in doc["check_results"]), doc["check_results"]
    assert doc["tolerances"] == json.loads(json.dumps(TOLERANCES.as_dict()))
    assert "all checks passed" in result.stdout and "FAIL" not in result.stdout


def test_single_cell_beat_from_rest() -> None:
    """Peak ≈ 1 in normalised voltage and an APD90 in each model's range (verify ep's
    tolerances)."""
    for name in ("AP", "FK", "MS", "BOCF"):
        beat = single_cell(name)
        assert abs(beat.peak - 1.0) < TOLERANCES.peak_abs, (name, beat)
        low, high = TOLERANCES.apd90_range(name)
        assert low <= beat.apd90_ms <= high, (name, beat)


def test_ms_apd_floor_is_its_closed_form() -> None:
    """The floor of MS's APD90 range is τ_close ln(τ_out/(4 τ_in)) with Table 1's τ_close 150,
    τ_out 6, τ_in 0.3 ms (Mitchell & Schaeffer 2003): 150 ln 5 ms."""
    assert TOLERANCES.apd90_range("MS")[0] == pytest.approx(150.0 * math.log(5.0), abs=0.05)
    assert TOLERANCES.apd90_range("ms") == TOLERANCES.apd90_range("MS")


def test_extrapolation_recovers_a_known_limit() -> None:
    """Three spacings: the order is fitted; two: second order is assumed."""
    dps = np.array([1.0, 0.5, 0.25])
    v0, order = extrapolate(dps, 2.0 - 0.3 * dps**2)
    assert abs(v0 - 2.0) < 1e-12 and abs(order - 2.0) < 1e-9
    v0, order = extrapolate(dps[:2], 2.0 - 0.3 * dps[:2] ** 2)
    assert abs(v0 - 2.0) < 1e-12 and order == 2.0


def test_asymptotic_range_tells_converged_spacings_from_unresolved_ones() -> None:
    """Second-order errors are in range; the issue's BOCF cross-fibre speeds (0.270, 0.507,
    0.655 mm/ms at dp 1, 0.5, 0.25: observed order 0.68) and a non-monotone set are not; two
    spacings cannot be tested."""
    dps = np.array([1.0, 0.5, 0.25])
    assert asymptotic_range(dps, 2.0 - 0.3 * dps**2) is True
    assert asymptotic_range(dps, 2.0 - 0.3 * dps**1.2) is True
    assert asymptotic_range(dps, np.array([0.270, 0.507, 0.655])) is False
    assert asymptotic_range(dps, np.array([0.5, 0.6, 0.55])) is False
    assert asymptotic_range(dps[:2], np.array([0.5, 0.6])) is None


def test_an_unconverged_speed_is_reported_at_the_finest_spacing_not_extrapolated() -> None:
    rows = tuple(
        PlanarCV("BOCF", dp, 0.1, 3.0, along, across)
        for dp, along, across in ((1.0, 0.9, 0.270), (0.5, 1.0, 0.507), (0.25, 1.03, 0.655))
    )
    cell = SingleCell(rest_u=0.0, peak=1.0, apd90_ms=280.0, dt_ms=0.1)
    ext = ExtrapolatedCV(1.04, 0.895, 2.0, 0.68, converged_along=True, converged_across=False)
    section = ModelEP("BOCF", cell, rows, ext, ReferenceCV(1.02, 0.757)).section()
    names = {c.name: c for c in section.checks}
    assert names["CV along, dp → 0 vs 1-D cable"].value == 1.04
    across = names["CV across, dp 0.25 (not converged) vs 1-D cable"]
    assert across.value == 0.655 and across.error == pytest.approx(0.655 / 0.757 - 1)
    assert across.passed is None and across.requirement == "not converged"  # fails nothing
    assert names["CV along, dp → 0 vs 1-D cable"].passed is True
    assert section.passed is True
    assert section.tables[0].rows[-1] == ("→ 0", 1.04, "not converged")
    doc = ModelEP("BOCF", cell, rows, ext, ReferenceCV(1.02, 0.757)).as_dict()
    assert doc["cv_extrapolated"]["converged_across"] is False  # the JSON tells them apart


def test_analytic_speed_is_known_for_ap_and_ms_only() -> None:
    """AP's √(kD/2)(1 − 2a) in model units scales as √D; FK and BOCF have no closed form."""
    assert analytic_speed("ap", 0.4) == pytest.approx(2 * analytic_speed("AP", 0.1), rel=1e-12)
    assert analytic_speed("MS", 0.3) is not None
    assert analytic_speed("FK", 0.3) is None and analytic_speed("BOCF", 0.3) is None


def _report(cycle: float | None = 700.0) -> EPReport:
    """A hand-made report with round numbers (no simulation)."""
    rows = (PlanarCV("AP", 1.0, 0.1, 3.0, 0.17, 0.09), PlanarCV("AP", 0.5, 0.1, 3.0, 0.18, 0.1))
    model = ModelEP(
        "AP",
        SingleCell(rest_u=0.0, peak=0.999, apd90_ms=260.0, dt_ms=0.2),
        rows,
        ExtrapolatedCV(0.183, 0.103, 2.0),
        ReferenceCV(0.182, 0.105, 0.183, 0.106),
    )
    fk = ModelEP("FK", model.single_cell, rows, model.cv_extrapolated, ReferenceCV(0.182, 0.105))
    tissue = TissueStatistics(5000, 0.1, 0.1001, 1.7e-4, 0.3, 0.997, 0.77, 1.2, 1.0, 0.078)
    reentry = Reentry("AP", 60.0, 10.0, 2000.0, (709.6,), 0, True, True, cycle, 4.5)
    return EPReport(True, (1.0, 0.5), 0.1, 3.0, (model, fk), tissue, (reentry,))


def test_ep_report_document_has_the_documented_keys_in_order() -> None:
    """The JSON of the typed report: keys, order and values as ``verify ep`` writes them."""
    doc = json.loads(_report().to_json())
    assert list(doc) == [
        "models",
        "settings",
        "tissue",
        "reentry",
        "tolerances",
        "check_results",
        "checks",
        "passed",
    ]
    assert doc["settings"] == {"quick": True, "dp_mm": [1.0, 0.5]}
    ap = doc["models"]["AP"]
    assert list(ap) == [
        "rest_u",
        "peak",
        "apd90_ms",
        "dt_ms",
        "cv",
        "cv_extrapolated",
        "reference_cv",
        "agreement_percent",
    ]
    assert list(ap["cv"][0]) == [
        "model",
        "dp_mm",
        "along_mm_per_ms",
        "across_mm_per_ms",
        "D_iso",
        "D_ratio",
    ]
    assert ap["agreement_percent"]["along_vs_cable"] == 100 * (0.183 / 0.182 - 1)
    assert ap["agreement_percent"]["across_vs_cable"] == 100 * (0.103 / 0.105 - 1)
    assert "analytic_along_mm_per_ms" in ap["reference_cv"]
    assert set(doc["models"]["FK"]["reference_cv"]) == {
        "cable_along_mm_per_ms",
        "cable_across_mm_per_ms",
    }
    assert doc["reentry"]["AP"]["s2_ms"] == [709.6]
    assert json.loads(_report(cycle=None).to_json())["reentry"]["AP"]["cycle_length_ms"] is None


def test_ep_report_judges_every_case_and_prints(capsys) -> None:
    """Every check of the hand-made report is judged and passes; the table says so, and the
    JSON's verdicts are the table's."""
    report = _report()
    assert report.passed is True
    assert report.checks == {"AP": True, "FK": True, "tissue": True, "reentry": True}
    checks = [c for s in report.sections() for c in s.checks]
    assert checks and all(c.passed is True for c in checks)
    doc = report.as_dict()
    assert [c["passed"] for c in doc["check_results"]] == [c.passed for c in checks]
    assert doc["checks"] == report.checks and doc["passed"] is True
    print_report(report)
    out = capsys.readouterr().out
    assert "Electrophysiology verification" in out and "scar fraction" in out
    assert "all checks passed" in out and "FAIL" not in out


def _converged(along: float, cable: float = 0.182) -> ModelEP:
    """AP with three spacings in the asymptotic range whose dp → 0 along-fibre speed is
    ``along`` (mm/ms), 0.1 % above the finest spacing's, against a cable of ``cable``."""
    rows = tuple(
        PlanarCV("AP", dp, 0.1, 3.0, along * (1 - 4e-3 * dp**2), 0.105 * (1 - 4e-3 * dp**2))
        for dp in (1.0, 0.5, 0.25)
    )
    ext = ExtrapolatedCV(along, 0.105, 2.0, 2.0, converged_along=True, converged_across=True)
    cell = SingleCell(rest_u=0.0, peak=0.999, apd90_ms=260.0, dt_ms=0.2)
    return ModelEP("AP", cell, rows, ext, ReferenceCV(cable, 0.105, 0.183, 0.106))


def _off(report: EPReport, case: str) -> EPReport:
    """``report`` with one value of ``case`` outside its tolerance."""
    model = report.models[0]
    if case == "peak":
        cell = replace(model.single_cell, peak=1.0 + 2 * TOLERANCES.peak_abs)
        return replace(report, models=(replace(model, single_cell=cell), *report.models[1:]))
    if case == "apd90":
        cell = replace(model.single_cell, apd90_ms=TOLERANCES.apd90_range("AP")[1] + 1.0)
        return replace(report, models=(replace(model, single_cell=cell), *report.models[1:]))
    if case == "cv":  # converged, 5 % above the cable: outside 2 % + 0.25 × 0.1 %
        return replace(report, models=(_converged(1.05 * 0.182), *report.models[1:]))
    if case == "cv_quick":  # two spacings, FK: 7 % off, outside 2 % + 2 × |v₀ − v_0.5|/v₀ = 5.3 %
        fk = report.models[1]
        ref = replace(fk.reference_cv, cable_along_mm_per_ms=0.183 / 1.07)
        return replace(report, models=(model, replace(fk, reference_cv=ref)))
    if case == "cable":  # the reference itself 2 % off the closed form
        ref = replace(model.reference_cv, analytic_along_mm_per_ms=0.182 * 1.02)
        return replace(report, models=(replace(model, reference_cv=ref), *report.models[1:]))
    if case == "scar":  # two particles' worth above its target
        tissue = replace(report.tissue, p_scar=0.1 + 2 * report.tissue.one_particle)
        return replace(report, tissue=tissue)
    if case == "heterogeneity":  # mean c 0.03 off 1 (tolerance 0.065 × ξ_h = 0.0195)
        return replace(report, tissue=replace(report.tissue, diffusion_scale_mean=1.03))
    if case == "scale_range":  # c below 1 − ξ_h, which clipping makes impossible
        return replace(report, tissue=replace(report.tissue, diffusion_scale_min=0.69))
    if case == "std":  # std(c)/ξ_h 0.4: the noise's std is 0.26
        return replace(report, tissue=replace(report.tissue, diffusion_scale_std=0.12))
    if case == "reentry":
        dead = replace(report.reentry[0], alive_at_end=False)
        return replace(report, reentry=(dead,))
    raise AssertionError(case)


CASES = {
    "peak": "AP",
    "apd90": "AP",
    "cv": "AP",
    "cv_quick": "FK",
    "cable": "AP",
    "scar": "tissue",
    "heterogeneity": "tissue",
    "scale_range": "tissue",
    "std": "tissue",
    "reentry": "reentry",
}


@pytest.mark.parametrize("case", CASES)
def test_a_value_outside_its_tolerance_fails_its_case_alone(case: str) -> None:
    """One value off its tolerance: its case fails, the others still pass, the report fails."""
    report = _off(_report(), case)
    assert report.passed is False
    failed = {k for k, v in report.checks.items() if v is False}
    assert failed == {CASES[case]}, report.checks
    assert report.as_dict()["passed"] is False


def test_speed_tolerance_is_the_reference_plus_the_extrapolations_uncertainty() -> None:
    """Roache's factors: (F_s − 1)·|v₀ − v_finest|/v₀ is added to the 2 % of the cable, with
    F_s = 1.25 for three spacings in range and 3 for two (order assumed)."""
    three = {c.name: c for c in _converged(0.18).section().checks}
    along = three["CV along, dp → 0 vs 1-D cable"]
    finest = 0.18 * (1 - 4e-3 * 0.25**2)
    assert along.tolerance == pytest.approx(0.02 + 0.25 * (0.18 - finest) / 0.18, rel=1e-12)
    two = {c.name: c for c in _report().models[0].section().checks}
    along = two["CV along, dp → 0 vs 1-D cable"]  # v₀ 0.183, v_0.5 0.18
    assert along.tolerance == pytest.approx(0.02 + 2 * (0.183 - 0.18) / 0.183, rel=1e-12)
    assert two["CV along, dp → 0 vs analytic"].tolerance == pytest.approx(
        0.03 + 2 * (0.183 - 0.18) / 0.183, rel=1e-12
    )


def test_a_speed_not_converged_fails_nothing_but_a_blocked_wave_fails() -> None:
    """Outside the asymptotic range a speed 13 % off the cable is reported with no verdict
    and the report passes; a wave that did not cross the finest slab (NaN) fails."""
    model = _converged(0.182)
    speeds = (0.27, 0.507, 0.655)
    rows = tuple(replace(r, across_mm_per_ms=a) for r, a in zip(model.cv, speeds, strict=True))
    ext = replace(model.cv_extrapolated, across_mm_per_ms=0.895, converged_across=False)
    ref = replace(model.reference_cv, cable_across_mm_per_ms=0.757, analytic_across_mm_per_ms=None)
    unconverged = replace(model, cv=rows, cv_extrapolated=ext, reference_cv=ref)
    report = replace(_report(), models=(unconverged,))
    across = [c for c in report.sections()[0].checks if c.name.startswith("CV across")]
    assert [c.passed for c in across] == [None] and across[0].value == 0.655
    assert report.passed is True and report.checks["AP"] is True
    blocked = (*rows[:2], replace(rows[2], across_mm_per_ms=math.nan))
    failing = replace(report, models=(replace(unconverged, cv=blocked),))
    assert failing.passed is False and failing.checks["AP"] is False


def test_verify_ep_exit_status_follows_the_verdict(monkeypatch, tmp_path) -> None:
    """The command exits 0 for a passing report and 1, with the failing check shown and the
    JSON saying so, for one value off its tolerance (the report builder replaced in-process)."""
    import mech2ep.verify

    reports = {"pass": _report(), "fail": _off(_report(), "cv")}
    for verdict, report in reports.items():
        monkeypatch.setattr(mech2ep.verify, "verify_ep", lambda report=report, **_: report)
        out = tmp_path / f"{verdict}.json"
        result = mech2ep_in_process("verify", "ep", "--quick", "--json", str(out))
        doc = json.loads(out.read_text())
        if verdict == "pass":
            assert result.returncode == 0, result.stdout + result.stderr
            assert "all checks passed" in result.stdout and doc["passed"] is True
        else:
            assert result.returncode == 1, result.stdout + result.stderr
            assert "FAIL" in result.stdout and "SOME CHECKS FAILED" in result.stdout
            assert doc["passed"] is False and doc["checks"]["AP"] is False
            assert "Traceback" not in result.stderr


def test_checks_decide_the_way_their_tolerance_reads() -> None:
    assert Check.deviation("x", 1.01, 1.0, 0.01, 0.02).passed is True
    assert Check.deviation("x", 0.97, 1.0, -0.03, 0.02).passed is False
    assert Check.deviation("x", math.nan, 1.0, math.nan, 0.02).passed is False
    assert Check.below("x", 1e-13, 1e-12).passed is True
    assert Check.below("x", 1e-12, 1e-12).passed is False  # strictly below
    assert Check.within("x", 5.0, (5.0, 150.0)).passed is True  # bounds included
    assert Check.within("x", math.nan, (5.0, 150.0)).passed is False
    assert Check.holds("x", False, "settled").passed is False
    assert Check.reported("x", 1.0, 1.0).passed is None
    assert Check.reported("x", 1.0, 1.0, requirement="not converged").requirement


def test_worst_stands_for_all() -> None:
    """The worst check by |error| is shown, and it passes only if every one passes."""
    checks = [
        Check.deviation("a", 1.0, 1.0, 1e-4, 1e-3),
        Check.deviation("b", 1.0, 1.0, -5e-4, 1e-3),
        Check.deviation("c", math.nan, 1.0, math.nan, 1e-3),
    ]
    summary = worst(checks[:2], "P11")
    assert summary.name == "P11; worst: b" and summary.error == -5e-4 and summary.passed
    assert worst(checks, "P11").passed is False
    section = Section("uniaxial_fiber", "uniaxial", (summary, Check.holds("s", True, "settled")))
    assert section.passed is True
    assert Section("notes", "notes").passed is None


def _imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names |= {f"{node.module}.{alias.name}" for alias in node.names}
    return names


@pytest.mark.parametrize("package", ["sim", "data", "nn"])
def test_solvers_do_not_import_verification(package: str) -> None:
    """Verification imports the solvers, never the other way round."""
    for path in sorted((PACKAGE / package).rglob("*.py")):
        bad = {m for m in _imported_modules(path) if m.startswith("mech2ep.verify")}
        assert not bad, (path, bad)

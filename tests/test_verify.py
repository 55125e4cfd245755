"""``mech2ep verify ep``: the table and the JSON document users trust the solver by; the typed
results and the rule that the solvers do not import verification."""

from __future__ import annotations

import ast
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mech2ep.cli.verify import print_report
from mech2ep.verify import Check, EPReport, Section
from mech2ep.verify.ep import analytic_speed, asymptotic_range, extrapolate, single_cell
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


def test_single_cell_beat_from_rest() -> None:
    """Rest 0, peak ≈ 1 in normalised voltage, and an APD90 in the physiological range."""
    for name in ("AP", "FK", "MS", "BOCF"):
        beat = single_cell(name)
        assert abs(beat.peak - 1.0) < 0.05, (name, beat)
        assert 150.0 < beat.apd90_ms < 450.0, (name, beat)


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
    fk = ModelEP("FK", model.single_cell, rows, model.cv_extrapolated, ReferenceCV(0.5, 0.25))
    tissue = TissueStatistics(5000, 0.1, 0.1001, 1.7e-4, 0.3, 0.997, 0.77, 1.2, 1.0)
    reentry = Reentry("AP", 60.0, 10.0, 2000.0, (709.6,), 0, True, True, cycle, 4.5)
    return EPReport(True, (1.0, 0.5), 0.1, 3.0, (model, fk), tissue, (reentry,))


def test_ep_report_document_has_the_documented_keys_in_order() -> None:
    """The JSON of the typed report: keys, order and values as ``verify ep`` writes them."""
    doc = json.loads(_report().to_json())
    assert list(doc) == ["models", "settings", "tissue", "reentry"]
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


def test_ep_report_judges_nothing_and_prints(capsys) -> None:
    """verify ep reports comparisons without a verdict (exit status 0 whatever they are)."""
    report = _report()
    assert report.passed is None
    assert all(c.passed is None for s in report.sections() for c in s.checks)
    print_report(report)
    out = capsys.readouterr().out
    assert "Electrophysiology verification" in out and "scar fraction" in out
    assert "checks passed" not in out and "FAIL" not in out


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

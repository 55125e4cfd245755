"""``mech2ep verify mechanics``: the documented JSON, its references, and the CLI."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from mech2ep.cli.main import app
from mech2ep.sim.material import MATERIALS, bulk_modulus, pk1_stress
from mech2ep.verify import MechanicsReport
from mech2ep.verify.mechanics import (
    TOLERANCES,
    beam_material,
    free_stretches,
    one_d_stretch,
    timoshenko_deflection,
    verify_mechanics,
)

KEYS = {
    "patch_test": {"F_rel_error", "net_force_rel"},
    "uniaxial_fiber": {"material", "k_a", "stretch", "P11_kPa", "P11_analytic_kPa"},
    "shear": {"material", "gamma", "P12_kPa", "analytic_kPa"},
    "cantilever": {"dp_mm", "deflection_mm", "analytic_mm", "rel_error"},
    "active_bar": {"tension_kPa", "stretch", "stretch_analytic", "rel_error"},
    "heart": {
        "particles",
        "peak_displacement_mm",
        "peak_fiber_strain",
        "wall_thickening",
        "activation_contraction_delay_ms",
    },
}


@pytest.fixture(scope="module")
def quick(tmp_path_factory) -> tuple[int, str, dict]:
    """One quick run through the CLI (about 30 s): exit code, output, JSON document."""
    out = tmp_path_factory.mktemp("verify") / "mech.json"
    result = CliRunner().invoke(app, ["verify", "mechanics", "--quick", "--json", str(out)])
    return result.exit_code, result.output, json.loads(out.read_text())


def check_document(doc: dict, quick: bool) -> None:
    for case, keys in KEYS.items():
        entries = doc[case] if isinstance(doc[case], list) else [doc[case]]
        assert entries, case
        for entry in entries:
            assert keys <= set(entry), (case, keys - set(entry))
    assert doc["passed"] is True, doc["checks"]
    assert all(doc["checks"].values())
    assert doc["settings"]["quick"] is quick
    assert len(doc["uniaxial_fiber"]) == len(MATERIALS) * 2 * 3
    assert len(doc["shear"]) == len(MATERIALS) * 3
    # the cantilever converges: error falls with dp, extrapolation close to Timoshenko
    beam = sorted(doc["cantilever"], key=lambda r: -r["dp_mm"])
    assert len(beam) == (2 if quick else 3)
    errors = [abs(r["rel_error"]) for r in beam]
    assert errors == sorted(errors, reverse=True)
    assert abs(doc["cantilever_extrapolated"]["rel_error"]) < 0.05
    heart = doc["heart"]
    assert 5.0 < heart["activation_contraction_delay_ms"] < 150.0
    assert heart["wall_thickening"] > 0.0


def test_cli_quick_writes_the_documented_json(quick) -> None:
    code, output, doc = quick
    assert code == 0, output
    assert "Mechanics verification" in output and "all checks passed" in output
    check_document(doc, quick=True)
    assert doc["patch_test"]["F_rel_error"] < 1e-12
    assert doc["patch_test"]["net_force_rel"] < 1e-10


@pytest.mark.slow
def test_full_verify_mechanics() -> None:
    """The full suite (cantilever at dp 1 mm too, heart at dp 2 mm for 600 ms): minutes."""
    report = verify_mechanics(quick=False)
    assert isinstance(report, MechanicsReport) and report.passed
    doc = report.as_dict()
    check_document(doc, quick=False)
    assert doc["cantilever_extrapolated"]["observed_order"] > 1.0


# ---- the references themselves -------------------------------------------------------------
@pytest.mark.parametrize("name", MATERIALS)
@pytest.mark.parametrize("tension", [0.5, 1.0, 3.0])
def test_free_stretches_are_stress_free_under_the_material_law(name: str, tension: float) -> None:
    """The active bar's reference, checked with the library's own P: P(diag λ) = 0."""
    m = MATERIALS[name]
    bulk = bulk_modulus(10.0)
    lam = free_stretches(m, bulk, tension)
    assert lam[0] < 1.0 < lam[1] and lam[2] > 1.0  # shorter fibres, wider sheets and normals
    f = np.diag(lam)[None]
    e1, e2 = np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]])
    p = pk1_stress(f, e1, e2, m, bulk, tension)
    assert np.abs(p).max() < 1e-9 * tension
    # the 1-D incompressible balance ignores the sheets and gives a shorter fibre
    assert one_d_stretch(m, tension) < lam[0]


def test_timoshenko_reduces_to_euler_bernoulli() -> None:
    """δ_EB(L) = qL⁴/(8EI); the shear term adds q L²/(2κGA) and vanishes for a slender beam."""
    _, _, young, nu = beam_material()
    q, length, height = 0.01, 40.0, 8.0
    bending, total = timoshenko_deflection(length, q, length, height, young, nu)
    assert bending == pytest.approx(q * length**4 / (8 * young * height**4 / 12), rel=1e-12)
    kappa = 10 * (1 + nu) / (12 + 11 * nu)
    shear = q * length**2 / (2 * kappa * young / (2 * (1 + nu)) * height**2)
    assert total - bending == pytest.approx(shear, rel=1e-12)
    slender = timoshenko_deflection(400.0, q, 400.0, height, young, nu)
    assert slender[1] / slender[0] - 1 < 1e-3
    assert timoshenko_deflection(0.0, q, length, height, young, nu) == (0.0, 0.0)


def test_beam_material_has_the_stated_elastic_constants() -> None:
    """μ = a, λ = K + 2ab: ν = 0.3 and E = 2μ(1 + ν)."""
    law, bulk, young, nu = beam_material()
    lame = bulk + 2 * law.a * law.b
    assert nu == pytest.approx(lame / (2 * (lame + law.a)), rel=1e-12)
    assert young == pytest.approx(2 * law.a * (1 + nu), rel=1e-12)
    # and the linearised law really has that λ: a small uniaxial strain, σ₂₂ = λ ε
    eps = 1e-7
    f = np.diag([1 + eps, 1.0, 1.0])[None]
    p = pk1_stress(f, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]), law, bulk)
    assert p[0, 1, 1] / eps == pytest.approx(lame, rel=1e-5)
    assert p[0, 0, 0] / eps == pytest.approx(lame + 2 * law.a, rel=1e-5)


#: docs/mechanics.md's verification table: the start of a row's first cell → the tolerance
#: that row states.
DOCUMENTED_ROWS = {
    "patch test, max ‖F−A‖": "patch_F_rel_error",
    "patch test, interior": "patch_net_force_rel",
    "uniaxial fibre stretch": "uniaxial_rel",
    "simple shear": "shear_rel",
    "cantilever extrapolated": "cantilever_extrapolated_rel",
    "active bar": "active_bar_rel",
}


def test_tolerances_are_the_documented_ones() -> None:
    """The tolerance column of docs/mechanics.md's verification table ("< 1e-12", "< 5 %")
    states the tolerances the code applies (the heart's ranges are not in that table)."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "mechanics.md").read_text()
    table = text[text.index("## Verification") :]
    stated: dict[str, float] = {}
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        field = next((f for k, f in DOCUMENTED_ROWS.items() if cells[0].startswith(k)), None)
        if field is None or field in stated:
            continue
        found = re.fullmatch(r"< ([0-9.e+-]+)( %)?", cells[-1])
        assert found, (field, cells[-1])
        stated[field] = float(found[1]) / (100 if found[2] else 1)
    assert set(stated) == set(DOCUMENTED_ROWS.values())
    for field, value in stated.items():
        assert getattr(TOLERANCES, field) == pytest.approx(value, rel=1e-12), field


def _moved(report: MechanicsReport, field: str, value: float) -> MechanicsReport:
    """``report`` with the quantity that tolerance ``field`` bounds set to ``value``."""
    if field.startswith("patch_"):
        name = "F_rel_error" if field == "patch_F_rel_error" else "net_force_rel"
        return replace(report, patch_test=replace(report.patch_test, **{name: value}))
    if field == "uniaxial_rel":
        first = replace(report.uniaxial_fiber[0], rel_error=value)
        return replace(report, uniaxial_fiber=(first, *report.uniaxial_fiber[1:]))
    if field == "shear_rel":
        return replace(report, shear=(replace(report.shear[0], rel_error=value), *report.shear[1:]))
    if field == "cantilever_extrapolated_rel":
        ext = replace(report.cantilever_extrapolated, rel_error=value)
        return replace(report, cantilever_extrapolated=ext)
    if field == "active_bar_rel":
        return replace(report, active_bar=replace(report.active_bar, rel_error=value))
    name = {
        "heart_delay_ms": "activation_contraction_delay_ms",
        "heart_peak_displacement_mm": "peak_displacement_mm",
        "heart_peak_fiber_strain": "peak_fiber_strain",
    }[field]
    return replace(report, heart=replace(report.heart, **{name: value}))


def test_stated_tolerances_are_the_ones_applied(quick) -> None:
    """The JSON states the code's tolerances, and each is the one its case applies: a value
    1 % inside it passes, 1 % outside fails that case alone (a check holding a number of its
    own, or the wrong one, fails here)."""
    from mech2ep.verify import results

    _, _, doc = quick
    assert doc["tolerances"] == json.loads(json.dumps(TOLERANCES.as_dict()))
    report = _report_from(doc, results)
    assert report.passed
    for field, tol in doc["tolerances"].items():
        case = next(c for c in doc["checks"] if field.startswith(c.split("_")[0]))
        if isinstance(tol, list):
            inside, outside = (tol[0], tol[1]), (0.99 * tol[0], 1.01 * tol[1])
        else:
            inside, outside = (0.99 * tol,), (1.01 * tol,)
        for value in inside:
            assert _moved(report, field, value).checks[case], (field, value)
        for value in outside:
            verdicts = _moved(report, field, value).checks
            assert verdicts == {**doc["checks"], case: False}, (field, value, verdicts)


def test_document_verdicts_follow_the_checks(quick) -> None:
    """Rebuilt from its JSON, a report judges as the CLI did; a case off its tolerance fails
    alone, and the document then says so."""
    from mech2ep.cli.verify import _finish as finish
    from mech2ep.verify import results

    _, _, doc = quick
    report = _report_from(doc, results)
    assert report.as_dict()["checks"] == doc["checks"] and report.passed
    slow = replace(report.heart, activation_contraction_delay_ms=200.0)
    failing = replace(report, heart=slow)
    assert failing.checks == {**doc["checks"], "heart": False}
    assert failing.as_dict()["passed"] is False
    with pytest.raises(typer.Exit) as stopped:  # the CLI's exit status 1
        finish(failing, None)
    assert stopped.value.exit_code == 1
    rough = replace(report.cantilever[-1], rel_error=report.cantilever[0].rel_error * 2)
    assert replace(report, cantilever=(report.cantilever[0], rough)).checks["cantilever"] is False


def _report_from(doc: dict, results) -> MechanicsReport:
    """The typed report of a JSON document (the inverse of ``as_dict`` for the tests)."""
    settings = doc["settings"]
    ext = dict(doc["cantilever_extrapolated"])
    tol = {k: tuple(v) if isinstance(v, list) else v for k, v in doc["tolerances"].items()}
    patch = dict(doc["patch_test"], A=tuple(tuple(r) for r in doc["patch_test"]["A"]))
    return MechanicsReport(
        quick=settings["quick"],
        cantilever_dp_mm=tuple(settings["cantilever_dp_mm"]),
        heart_dp_mm=settings["heart_dp_mm"],
        heart_duration_ms=settings["heart_duration_ms"],
        tolerances=results.MechanicsTolerances(**tol),
        patch_test=results.PatchTest(**patch),
        uniaxial_fiber=tuple(results.UniaxialCase(**r) for r in doc["uniaxial_fiber"]),
        shear=tuple(results.ShearCase(**r) for r in doc["shear"]),
        cantilever=tuple(results.CantileverRun(**r) for r in doc["cantilever"]),
        cantilever_extrapolated=results.CantileverExtrapolation(**ext),
        active_bar=results.ActiveBar(**doc["active_bar"]),
        heart=results.HeartBeat(**doc["heart"]),
        wall_s=doc["wall_s"],
    )

"""``mech2ep verify fem`` and the cross-check no peer has: SPH against FEM (issue 32.2).

The slab at dp 1 mm runs in the default suite (about 1 s each simulator), the finer one is
``slow``. Tolerances are the issue's: activation maps correlated ≥ 0.98 with a mean
|difference| ≤ 3 % of the total activation time; active-bar end displacements within 5 %.
"""

from __future__ import annotations

import dataclasses
import json

import pytest

from mech2ep.verify.crosscheck import compare_bar, compare_slab
from mech2ep.verify.fem import TOLERANCES, FEMReport, verify_fem


def test_sph_and_fem_activation_maps_agree_on_a_coarse_slab() -> None:
    slab = compare_slab(1.0)
    assert slab.compared > 0.8 * slab.fem_nodes  # the wave reached nearly every node
    assert slab.total_activation_ms > 40.0  # and travelled (not just the stimulus)
    assert slab.correlation >= 0.98
    assert slab.relative_difference <= 0.03


@pytest.mark.slow
def test_sph_and_fem_activation_maps_agree_on_a_fine_slab() -> None:
    slab = compare_slab(0.5)
    assert slab.correlation >= 0.98 and slab.relative_difference <= 0.03


def test_sph_and_fem_bars_shorten_alike() -> None:
    bar = compare_bar()
    assert bar.sph_end_displacement_mm < -1.0  # both shorten by millimetres
    assert abs(bar.relative_difference) <= 0.05
    assert abs(bar.fem_volume_change) <= 0.01


@pytest.fixture(scope="module")
def report() -> FEMReport:
    return verify_fem(quick=True)


def test_the_quick_report_passes_and_has_the_shape_of_verify_ep(report: FEMReport) -> None:
    doc = json.loads(report.to_json())
    assert {"tolerances", "check_results", "checks", "passed"} <= set(doc)
    assert doc["checks"] == {"conduction": True, "mechanics": True, "sph_vs_fem": True}
    assert doc["passed"] is True
    row = doc["check_results"][0]
    assert set(row) == {
        "case", "quantity", "value", "reference", "error", "tolerance", "unit",
        "requirement", "passed",
    }  # fmt: skip
    assert doc["conduction"]["along"]["order"] > 1.5  # second order in h, observed


def test_a_check_outside_its_tolerance_fails_the_report(report: FEMReport) -> None:
    """The verdicts come from the tolerances: tightening one below the measured error fails
    exactly that section."""
    error = abs(report.bar.relative_difference)
    strict = dataclasses.replace(report, tolerances=TOLERANCES.__class__(bar_rel=error / 2))
    assert strict.checks == {"conduction": True, "mechanics": True, "sph_vs_fem": False}
    assert strict.passed is False

"""``mech2ep verify ep``: the table and the JSON document users trust the solver by."""

from __future__ import annotations

import json
import subprocess
import sys

from mech2ep.sim.verification import single_cell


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
        assert abs(beat["peak"] - 1.0) < 0.05, (name, beat)
        assert 150.0 < beat["apd90_ms"] < 450.0, (name, beat)

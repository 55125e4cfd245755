"""benchmarks/imaging_cost.py on a tiny case: the shipped model on a synthetic lattice store
through four observation rows; the rows' point counts and the full motion's own ratio exact."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from stores import SIDE, write_store

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import imaging_cost


def test_the_imaging_cost_benchmark_runs_on_a_tiny_case(tmp_path: Path) -> None:
    store = write_store(tmp_path / "s.zarr", frames=8)
    out = tmp_path / "cost.json"
    args = ["--data", str(store), "--rows", "full,walls,slices-8", "--json", str(out)]
    imaging_cost.main(args)
    result = json.loads(out.read_text())
    by_row = {s["row"]: s for s in result["summary"]}
    assert set(by_row) == {"full", "walls", "slices-8"}
    assert by_row["full"]["ratio_full"] == 1.0 and by_row["full"]["points"] == 1.0
    # the walls of a 6³ lattice are its outer layer
    assert by_row["walls"]["points"] == pytest.approx((SIDE**3 - (SIDE - 2) ** 3) / SIDE**3)
    for row in result["rows"]:
        assert 0 <= row["mae"] <= 1 and 0 <= row["mae_mean"] <= 1

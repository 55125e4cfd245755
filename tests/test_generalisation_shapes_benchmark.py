"""benchmarks/generalisation.py --experiment shapes on a tiny case: one short ring run goes
through geometry, simulation, both predictions, the scores and the motion check."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "generalisation.py"


def test_the_shapes_experiment_runs_on_a_tiny_case(tmp_path: Path) -> None:
    out = tmp_path / "shapes.json"
    args = [
        "--experiment", "shapes", "--root", str(tmp_path), "--shapes", "ring",
        "--protocols", "S1", "--duration", "200", "--no-hearts", "--figure-dir", "",
        "--json", str(out),
    ]  # fmt: skip
    subprocess.run([sys.executable, str(SCRIPT), *args], check=True, capture_output=True)
    result = json.loads(out.read_text())
    (row,) = result["cases"]
    assert row["case"] == "ring-AP-S1" and row["frames"] == 11
    # the best constant is the median of the truth, so no other constant scores better
    store_truth = row["best_constant_mae"]
    assert 0 <= row["best_constant"] <= 1 and store_truth <= row["mae_mean"] + 1e-9
    assert np.isclose(row["ratio_best_constant"], row["mae"] / row["best_constant_mae"])
    assert row["mae_align_none"] is not None
    motion = row["motion"]
    assert motion["held_particles"] > 0 and 0 < motion["min_det_F"] <= 1.5
    assert result["summary"]["shape"]["n"] == 1

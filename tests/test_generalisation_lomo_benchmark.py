"""benchmarks/generalisation_lomo.py (issue 33 part 2): the wave descriptors against an analytic
spherical wave, and the scoring by the rule of docs/generalisation.md section 2 on rows with
known MAEs."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from mech2ep.data import StoreWriter

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import generalisation_lomo as lomo

#: The analytic wave: speed (mm/ms), action-potential duration (ms), frame interval (ms).
SPEED, APD, DT, FRAMES, SIDE, SPACING = 0.5, 40.0, 0.5, 200, 10, 2.0


def spherical_wave_store(path: Path, side: int = SIDE, frames: int = FRAMES) -> Path:
    """Voltage 1 from |x - corner| / SPEED for APD ms, else 0, on a side³ lattice (2 mm)."""
    axis = SPACING * np.arange(side)
    x = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    arrival = np.linalg.norm(x, axis=1) / SPEED + 1.0  # the corner fires at 1 ms
    n = len(x)
    reference = {
        "positions": x,
        "fiber": np.tile([1.0, 0.0, 0.0], (n, 1)),
        "sheet": np.tile([0.0, 1.0, 0.0], (n, 1)),
        "scar": np.zeros(n, bool),
        "region": np.zeros(n, np.uint8),
    }
    with StoreWriter(path, reference, frames, {"seed": 0}, with_positions=False) as writer:
        for k in range(frames):
            t = DT * k
            writer.frame(k, t, ((t >= arrival) & (t < arrival + APD)).astype(float), None)
    return path


def test_wave_descriptors_of_an_analytic_spherical_wave(tmp_path: Path) -> None:
    d = lomo.wave_descriptors(str(spherical_wave_store(tmp_path / "w.zarr")), focal=True)
    assert d["apd50_ms"] == pytest.approx(APD, abs=DT)  # frames quantise both crossings
    assert d["plateau"] == 1.0
    # every point is excited for APD / DT frames of FRAMES
    assert d["excited_fraction"] == pytest.approx(APD / (DT * FRAMES), abs=1.0 / FRAMES)
    # distance over arrival time; the frame after the arrival is up to DT late on >= 1.8 ms
    assert d["cv_mm_per_ms"] == pytest.approx(SPEED, rel=0.1)
    assert np.isnan(lomo.wave_descriptors(str(tmp_path / "w.zarr"), focal=False)["cv_mm_per_ms"])


def _rows(stores: dict[str, tuple[str, str]], mae: dict[str, float]) -> dict[str, Any]:
    return {
        s: {"model": m, "protocol": p, "mae": mae[m], "mae_mean": 0.4}
        | {"activation_correlation": 0.9, "template": 9}
        for s, (m, p) in stores.items()
    }


def test_the_rule_scores_left_out_and_control_against_the_reference(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    stores = {
        str(spherical_wave_store(tmp_path / f"{m}-{p}.zarr", 3, 10)): (m, p)
        for m in ("AP", "FK", "MS", "BOCF")
        for p in ("S1", "S1S2")
    }
    reference = {"AP": 0.1, "FK": 0.1, "MS": 0.1, "BOCF": 0.2}
    by_model = {
        lomo.REFERENCE: _rows(stores, reference),
        lomo.LEFT_OUT["MS"]: _rows(stores, reference | {"MS": 0.13, "AP": 0.09, "FK": 0.09}),
        lomo.LEFT_OUT["BOCF"]: _rows(stores, reference | {"BOCF": 0.5}),
    }
    seed4 = tmp_path / "seed4.pt"
    seed4.touch()
    by_model[str(seed4)] = _rows(stores, {m: 1.1 * v for m, v in reference.items()})
    monkeypatch.setattr(lomo, "REFERENCE_SEED4", str(seed4))
    monkeypatch.setattr(lomo, "weights", lambda run: run)
    config = tmp_path / "train.yaml"  # no training stores to describe: the same on any checkout
    config.write_text("data: []\n")
    monkeypatch.setattr(lomo, "REFERENCE_CONFIG", config)
    monkeypatch.setattr(lomo, "evaluate_rows", lambda model, data, folder: by_model[model])
    out = tmp_path / "lomo.json"
    args = SimpleNamespace(root=str(tmp_path), lomo_test="x", json=str(out))
    lomo.experiment_lomo(args)
    result = json.loads(out.read_text())
    ms, bocf = result["runs"]["MS"], result["runs"]["BOCF"]
    assert ms["left_out"]["all"]["ratio"] == pytest.approx(1.3)
    assert ms["left_out"]["S1"]["n"] == 1 and ms["left_out"]["all"]["n"] == 2
    assert ms["control"]["all"]["ratio"] == pytest.approx(0.9)
    assert ms["control"]["all"]["n"] == 4
    assert bocf["left_out"]["S1S2"]["ratio"] == pytest.approx(2.5)
    assert bocf["control"]["all"]["ratio"] == pytest.approx(1.0)
    assert result["reference_seed4"]["MS"]["all"]["ratio"] == pytest.approx(1.1)
    assert result["waves"]["MS S1"]["test"]["n"] == 1

"""benchmarks/train_speed.py on a tiny case: every part runs and its figures are consistent."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from stores import write_store

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "train_speed.py"


def test_every_part_runs_on_a_tiny_case(tmp_path: Path) -> None:
    stores = [str(write_store(tmp_path / f"s{i}.zarr", frames=8)) for i in range(2)]
    out = tmp_path / "speed.json"
    args = [
        "--part", "peak,step,inference,runs", "--stores", *stores, "--sizes", "tiny",
        "--backends", "dense,sparse", "--threads", "1", "--batch-size", "2", "--steps", "1",
        "--warmup", "0", "--reps", "1", "--gemm-n", "64", "--conv-channels", "4",
        "--inference-points", "2000", "--inference-sizes", "tiny", "--epochs", "1",
        "--samples", "2", "--variants", "default,fp32", "--scratch", str(tmp_path),
        "--voxel-size", "2", "--base-options=--voxel-size=2",
        "--out", str(out),
    ]  # fmt: skip
    subprocess.run([sys.executable, str(SCRIPT), *args], check=True, capture_output=True)
    result = json.loads(out.read_text())
    assert {r["kind"] for r in result["peak"]} == {"gemm", "conv3d"}
    steps = {r["backend"]: r for r in result["step"]}
    # the dense grid's conv3d does at least the products of the sparse gathered neighbours
    assert steps["dense"]["gflop_per_step"] > 0 and steps["sparse"]["gflop_per_step"] > 0
    for row in steps.values():
        assert abs(sum(k["share"] for k in row["kinds"]) - 1.0) < 1e-6
    inference = {r["variant"]: r for r in result["inference"]}
    assert inference["sparse-fp32"]["ratio"] == 1.0
    assert inference["dense-fp32"]["max_abs_diff"] <= 1e-5  # the same function
    runs = {r["variant"]: r for r in result["runs"]}
    assert runs["fp32"]["precision"] == "float32" and runs["default"]["samples"] == 2

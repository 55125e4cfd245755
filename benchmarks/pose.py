"""Pose (issue 33.4): the same heart turned and moved, predicted with ``--align none`` and ``auto``.

Each store's motion is turned (90° about z, the long axis; 90° and 180° about x, a transverse
axis; five random rotations from a fixed seed, each with a random translation of up to 200 mm)
or only moved, then predicted with the shipped model twice: as given (``none``) and brought
into the training frame first (``auto``, :func:`mech2ep.data.pose.align_points`, as
``mech2ep predict`` does). Each row: the MAE against the store's voltage over the predicted
frames, its ratio to the unturned motion's MAE (``none``), the constant predictor's MAE (the
training mean the checkpoint records), the alignment's angle and how far the frame it chose
is from the one the unturned heart is in (the estimate's error, °).

    python benchmarks/pose.py STORE.zarr [STORE.zarr ...] [--frames 30] \
        [--json docs/results/pose.json]

Runs on the CPU (the dense backend, the same numbers as the sparse one). The stores of
``docs/results/pose.json``: ``make demo``'s ``demo-output/focal.zarr`` and

    mech2ep simulate --template 10 --seed 4101 --dp 3 --model AP --protocol S1 --duration 800 \
        --out t10-ap-4101.zarr
    mech2ep simulate --template 9 --seed 4102 --dp 3 --model FK --protocol S1 --duration 800 \
        --out t9-fk-4102.zarr
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

SEED = 33
RANDOM_ROTATIONS = 5
MAX_SHIFT_MM = 200.0


def _axis_rotation(axis: str, degrees: float) -> NDArray[np.float64]:
    from scipy.spatial.transform import Rotation

    return np.asarray(Rotation.from_euler(axis, degrees, degrees=True).as_matrix())


def cases() -> list[tuple[str, NDArray[np.float64], NDArray[np.float64]]]:
    """(name, rotation, translation mm) of every transform tried, the unturned one first."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(SEED)
    out = [
        ("unturned", np.eye(3), np.zeros(3)),
        ("moved (150, -80, 40) mm", np.eye(3), np.array([150.0, -80.0, 40.0])),
        ("90° about z", _axis_rotation("z", 90), np.zeros(3)),
        ("90° about x", _axis_rotation("x", 90), np.zeros(3)),
        ("180° about x", _axis_rotation("x", 180), np.zeros(3)),
    ]
    for k in range(RANDOM_ROTATIONS):
        rotation = np.asarray(Rotation.random(random_state=rng).as_matrix())
        shift = rng.uniform(-MAX_SHIFT_MM, MAX_SHIFT_MM, 3)
        out.append((f"random {k + 1} + shift", rotation, shift))
    return out


def _frame_error(pose_rotation: NDArray[np.float64], turned_by: NDArray[np.float64]) -> float:
    """Angle (°) between the frame prediction ran in and the store's own (training) frame."""
    from mech2ep.data.pose import rotation_angle_deg

    return rotation_angle_deg(pose_rotation @ turned_by)


def run_store(model: Any, path: str, frames: int | None, mean: float) -> list[dict[str, Any]]:
    """Every case of one store, both modes."""
    from mech2ep.data.observation import Observation
    from mech2ep.data.pose import align_points
    from mech2ep.data.store import open_store

    store = open_store(path)
    stop = None if frames is None else frames
    positions = np.asarray(store.positions(slice(0, stop)), dtype=np.float64)
    times = np.asarray(store.time)[:stop]
    truth = np.asarray(store.voltage(), dtype=np.float32)[:stop]
    w = model.config.window
    constant = float(np.mean(np.abs(truth[w - 1 :] - mean)))
    rows: list[dict[str, Any]] = []
    base: float | None = None
    for name, rotation, shift in cases():
        turned = positions @ rotation.T + shift
        row: dict[str, Any] = {"store": path, "case": name, "constant_mae": round(constant, 4)}
        for mode in ("none", "auto"):
            started = time.perf_counter()
            pose = align_points(turned[0], mode)
            seen = pose.apply_observation(Observation(turned.astype(np.float32), times))
            prediction = model.predict_observation(seen, batch_size=4)
            mae = float(np.mean(np.abs(prediction[w - 1 :] - truth[w - 1 :])))
            if base is None:
                base = mae
            row[f"mae_{mode}"] = round(mae, 4)
            row[f"ratio_{mode}"] = round(mae / base, 3)
            row[f"seconds_{mode}"] = round(time.perf_counter() - started, 2)
            if mode == "auto":
                row["auto_applied"] = not pose.is_identity
                row["auto_estimated_deg"] = round(pose.angle_deg, 2)
                row["auto_frame_error_deg"] = round(_frame_error(pose.rotation, rotation), 2)
                row["auto_ambiguous"] = pose.ambiguous
        rows.append(row)
        print(
            f"{Path(path).name:24s} {name:26s} none {row['mae_none']:.4f} "
            f"({row['ratio_none']:.2f}×)"
            f"  auto {row['mae_auto']:.4f} ({row['ratio_auto']:.2f}×, frame off "
            f"{row['auto_frame_error_deg']:5.1f}°)  constant {constant:.4f}",
            flush=True,
        )
    return rows


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Worst and mean ratios to the unturned MAE over the turned and moved cases."""
    turned = [r for r in rows if r["case"] != "unturned"]
    return {
        mode: {
            "worst_ratio": max(r[f"ratio_{mode}"] for r in turned),
            "mean_ratio": round(float(np.mean([r[f"ratio_{mode}"] for r in turned])), 3),
            "within_1.1x": sum(r[f"ratio_{mode}"] <= 1.1 for r in turned),
            "cases": len(turned),
        }
        for mode in ("none", "auto")
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("stores", nargs="+", help="simulation stores (held-out hearts)")
    parser.add_argument("--model", default="pretrained")
    parser.add_argument("--frames", type=int, default=None, help="first frames only")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    from mech2ep.nn.checkpoint import load, read_checkpoint

    model = load(args.model, backend="dense")
    recorded = read_checkpoint(args.model).get("data") or {}
    mean = float(recorded["target_mean"])
    started = time.perf_counter()
    rows = [row for store in args.stores for row in run_store(model, store, args.frames, mean)]
    result = {
        "model": args.model,
        "frames": args.frames,
        "seed": SEED,
        "constant": "the training mean voltage the checkpoint records",
        "summary": summary(rows),
        "rows": rows,
        "wall_s": round(time.perf_counter() - started, 1),
    }
    print(json.dumps(result["summary"], indent=1))
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.json}")
    if not math.isfinite(result["wall_s"]):
        raise SystemExit(1)


if __name__ == "__main__":
    main()

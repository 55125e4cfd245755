"""What each step of imaging realism costs the shipped model, at the observed points (issue 35).

Each held-out test store (templates 9-10, never trained on) is seen through every row of
``ROWS`` (:mod:`mech2ep.data.imaging`: the full motion, grids of 2/4/8 mm, the 4 mm grid with
noise, the walls only, short-axis slices; and, as a lever rather than an imager, the motion
smoothed in time before prediction) at the store's own frames, and the model predicts the
voltage at the observed points (``Mech2epModel.predict_observation``, the motion as given:
the stores are in the training frame). Scored with
:func:`mech2ep.analysis.metrics.score_simulation` (the function ``mech2ep evaluate`` uses)
against the truth at those points: a wall or slice point is a particle, its own voltage; a
grid node takes the voltage of the particle nearest it at rest (within √3/2 dp). Beside each
MAE the mean predictor's (the model's training mean) on the same points and frames.

With ``--at particles`` (a model with a mask channel, trained with imaging augmentation)
the voltage is predicted at every particle from the motion observed at the row's points (the
particles at rest are the query points, :mod:`mech2ep.data.query`) and scored against every
particle's voltage.

    python benchmarks/imaging_cost.py [--model pretrained] [--data data/cpu-test-v2 ...]
        [--rows full,grid-4] [--at observed|particles]
        [--json docs/results/imaging_cost_shipped.json] [--merge]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from generalisation import _f, _finite_mean

REPO = Path(__file__).resolve().parents[1]
#: (name, observation model or None for the full motion, its parameters)
ROWS: tuple[tuple[str, str | None, dict[str, Any]], ...] = (
    ("full", None, {}),
    ("grid-2", "grid", {"spacing": 2.0, "smoothing": 1.0}),
    ("grid-4", "grid", {"spacing": 4.0, "smoothing": 2.0}),
    ("grid-8", "grid", {"spacing": 8.0, "smoothing": 4.0}),
    ("grid-4-noise-0.25", "grid", {"spacing": 4.0, "smoothing": 2.0, "noise": 0.25}),
    ("grid-4-noise-0.5", "grid", {"spacing": 4.0, "smoothing": 2.0, "noise": 0.5}),
    ("grid-4-noise-1", "grid", {"spacing": 4.0, "smoothing": 2.0, "noise": 1.0}),
    ("walls", "walls", {}),
    ("slices-8", "slices", {"spacing": 8.0}),
    # a lever, not an imager: the motion smoothed in time (Gaussian, std in frames) first
    ("full-smooth-2", None, {"time_smoothing": 2.0}),
    ("grid-4-noise-0.25-smooth-2", "grid",
     {"spacing": 4.0, "smoothing": 2.0, "noise": 0.25, "time_smoothing": 2.0}),
    ("grid-4-noise-0.5-smooth-2", "grid",
     {"spacing": 4.0, "smoothing": 2.0, "noise": 0.5, "time_smoothing": 2.0}),
)  # fmt: skip
DATA = ("data/cpu-test-v2", "data/cpu-test-reentry-c")


def stores_of(data: list[str]) -> list[Path]:
    """The complete stores of each dataset directory (or the stores given)."""
    from mech2ep.data.collect import collect_stores

    return [Path(s) for s in collect_stores(data)]


def observed(store: Any, kind: str | None, parameters: dict[str, Any]) -> tuple[Any, Any, Any]:
    """(observation, rest positions (M, 3), the truth (T, M)) of one row."""
    from scipy.spatial import cKDTree

    from mech2ep.data.imaging import ImagedMotion, observe, smooth_in_time
    from mech2ep.data.observation import Observation

    x0 = store.reference("positions").astype(np.float64)
    voltage = store.voltage().astype(np.float32)
    parameters = dict(parameters)
    frames = parameters.pop("time_smoothing", None)
    if kind is None:  # every particle
        full = Observation(store.positions(), np.asarray(store.time))
        if frames is None:
            return full, x0, voltage
        every = ImagedMotion(full, x0, np.arange(len(x0)), "full")
        return smooth_in_time(every, frames).observation, x0, voltage
    imaged = observe(store, kind, **parameters)
    if frames is not None:
        imaged = smooth_in_time(imaged, frames)
    if imaged.particles is not None:
        return imaged.observation, imaged.reference, voltage[:, imaged.particles]
    _, nearest = cKDTree(x0).query(imaged.reference)
    return imaged.observation, imaged.reference, voltage[:, nearest]


def at_particles(store: Any, observation: Any, rest: Any) -> tuple[Any, Any, Any]:
    """(observation asking for every particle, the particles at rest, their voltage)."""
    from mech2ep.data.observation import Observation

    x0 = store.reference("positions").astype(np.float64)
    asked = Observation(observation.points, observation.times, query=x0, reference=rest)
    return asked, x0, store.voltage().astype(np.float32)


def score_row(
    model: Any,
    mean_value: float,
    store_path: Path,
    row: tuple[str, str | None, dict[str, Any]],
    at: str = "observed",
) -> dict[str, Any]:
    """The figures of one store under one row, at the observed points or every particle."""
    from mech2ep.analysis.evaluate import store_parameters
    from mech2ep.analysis.metrics import score_simulation
    from mech2ep.data import open_store

    name, kind, parameters = row
    store = open_store(store_path)
    observation, rest, truth = observed(store, kind, parameters)
    tracked = observation.n_points
    if at == "particles":
        observation, rest, truth = at_particles(store, observation, rest)
    start = time.perf_counter()
    prediction = model.predict_observation(observation)
    wall = time.perf_counter() - start
    score = score_simulation(truth, prediction, np.asarray(store.time), rest, mean_value)
    info = store_parameters(store.attrs, str(store_path))
    return {
        "row": name,
        "store": str(store_path),
        "model": info.get("model"),
        "protocol": info.get("protocol"),
        "at": at,
        "points": int(tracked),
        "particles": len(store.reference("positions")),
        "mae": score.mae,
        "mae_mean": score.mae_mean,
        "activation_correlation": score.activation_correlation,
        "origin_distance_mm": score.origin_distance_mm,
        "predict_s": wall,
    }


def summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Means by row and protocol, and each row's MAE over the full motion's on the same
    stores."""
    full = {(r["store"]): r["mae"] for r in rows if r["row"] == "full"}
    out = []
    protocols = sorted({r["protocol"] for r in rows}, key=str)
    for name, *_ in ROWS:
        for protocol in protocols:
            group = [r for r in rows if r["row"] == name and r["protocol"] == protocol]
            if not group:
                continue
            both = [r for r in group if r["store"] in full]
            out.append({
                "row": name,
                "protocol": protocol,
                "n": len(group),
                "points": float(np.mean([r["points"] / r["particles"] for r in group])),
                "mae": float(np.mean([r["mae"] for r in group])),
                "mae_mean": float(np.mean([r["mae_mean"] for r in group])),
                "ratio_mean_predictor": float(
                    np.mean([r["mae"] for r in group]) / np.mean([r["mae_mean"] for r in group])
                ),
                "ratio_full": float(
                    np.mean([r["mae"] for r in both]) / np.mean([full[r["store"]] for r in both])
                ) if both else None,
                "activation_r": _finite_mean([r["activation_correlation"] for r in group]),
                "origin_mm": _finite_mean([r["origin_distance_mm"] for r in group])
                if protocol == "S1" else None,
            })  # fmt: skip
    return out


def table(summary_rows: list[dict[str, Any]]) -> str:
    lines = [
        "| observation | protocol | stores | points / particles | MAE | mean predictor "
        "| ÷ mean predictor | ÷ full motion | activation r | origin mm |",
        "|" + "---|" * 10,
    ]
    for s in summary_rows:
        lines.append(
            f"| {s['row']} | {s['protocol']} | {s['n']} | {s['points']:.2f} | {s['mae']:.3f} "
            f"| {s['mae_mean']:.3f} | {s['ratio_mean_predictor']:.2f} | {_f(s['ratio_full'], 2)} "
            f"| {_f(s['activation_r'], 2)} | {_f(s['origin_mm'], 1)} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    import torch

    from mech2ep.nn.checkpoint import load, read_checkpoint

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="pretrained")
    parser.add_argument("--data", nargs="+", default=list(DATA))
    parser.add_argument("--rows", default=",".join(name for name, *_ in ROWS))
    parser.add_argument(
        "--at",
        choices=("observed", "particles"),
        default="observed",
        help="predict at the observed points, or at every particle (a mask-channel model)",
    )
    parser.add_argument("--threads", type=int, default=None, help="torch threads [torch's]")
    parser.add_argument("--json", default=str(REPO / "docs/results/imaging_cost_shipped.json"))
    parser.add_argument(
        "--merge", action="store_true", help="keep --json's other rows (same model), replace these"
    )
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    wanted = args.rows.split(",")
    rows_spec = [r for r in ROWS if r[0] in wanted]
    model = load(args.model, backend="dense")
    mean_value = float(read_checkpoint(args.model)["data"]["target_mean"])
    rows = []
    for store in stores_of(args.data):
        for row in rows_spec:
            rows.append(score_row(model, mean_value, store, row, args.at))
            r = rows[-1]
            print(f"{store.name} {r['row']}: MAE {r['mae']:.3f} (mean {r['mae_mean']:.3f})")
    if args.merge and Path(args.json).exists():
        before = json.loads(Path(args.json).read_text())
        if (before["model"], before.get("at", "observed")) != (args.model, args.at):
            held = f"{before['model']} at {before.get('at', 'observed')}"
            raise SystemExit(f"--merge: {args.json} holds {held}, not {args.model} at {args.at}")
        new = {(r["store"], r["row"]) for r in rows}
        rows = [r for r in before["rows"] if (r["store"], r["row"]) not in new] + rows
    result = {
        "model": args.model,
        "at": args.at,
        "machine": platform.processor() or platform.machine(),
        "rows": rows,
        "summary": summary(rows),
    }
    print(table(result["summary"]))
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()

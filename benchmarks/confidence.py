"""Is the predicted uncertainty honest? Calibrate on validation stores, test on held-out ones
(issue 35 part 4; the rule in docs/imaging.md, "Confidence").

1. Calibration: the model's σ is scaled by one factor (``mech2ep.nn.calibrate``) so that its
   90 % interval covers 90 % of the pooled points of the validation stores (template 8) seen
   through the nine imager rows of ``benchmarks/imaging_cost.py`` at the particles; the
   calibrated checkpoint is written (``--calibrated``).
2. Test: the held-out test stores (templates 9-10) through the same rows, and non-heart
   shapes the model never saw (full motion): per store and row the MAE, the mean predictor's,
   the coverage of the 90 % interval, Spearman's ρ between each frame's mean σ and its MAE,
   the mean σ; pooled per row the coverage and a reliability diagram (``--figure``).

    python benchmarks/confidence.py --model runs/imaging-aug-nll/last.pt \\
        [--calibrated models/experiments/imaging-aug-nll.pt] \\
        [--json docs/results/confidence.json] [--figure docs/figures/confidence.png]
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path
from typing import Any

import numpy as np

from generalisation import _f, _finite_mean
from imaging_cost import DATA, REPO, ROWS, at_particles, observed, stores_of

#: the imager rows (the lever rows smooth in time: not an imager)
IMAGER_ROWS = tuple(r for r in ROWS if "smooth" not in r[0])
VALIDATION = (
    "data/cpu-train-focal/sims/00000.zarr",
    "data/cpu-train-focal/sims/00005.zarr",
    "data/cpu-train-reentry-c/sims/00001.zarr",
)
SHAPES = ("data/shapes-val-blob",)


def cases(stores: list[Path], rows: tuple[Any, ...]) -> list[tuple[str, str, Any, Any, Any]]:
    """(store, row, observation asking every particle, truth (T, N), rest (N, 3)) of each."""
    from mech2ep.data import open_store

    out = []
    for path in stores:
        store = open_store(path)
        for name, kind, parameters in rows:
            observation, rest, _ = observed(store, kind, parameters)
            asked, x0, truth = at_particles(store, observation, rest)
            out.append((str(path), name, asked, truth, x0))
    return out


def score(model: Any, mean_value: float, case: tuple[str, str, Any, Any, Any]) -> dict[str, Any]:
    """One store under one row: errors, calibration and the counts that pool exactly."""
    from mech2ep.analysis.calibration import LEVELS, calibration_score, z_of
    from mech2ep.analysis.evaluate import store_parameters
    from mech2ep.data import open_store

    path, row, asked, truth, _ = case
    mean, std = model.predict_uncertainty(asked)
    keep = np.isfinite(mean).all(axis=1)
    y, m, s = truth[keep], mean[keep], std[keep]
    error = np.abs(m - y)
    info = store_parameters(open_store(path).attrs, path)
    calibration = calibration_score(y, m, s)
    return {
        "store": path,
        "row": row,
        "model": info.get("model"),
        "protocol": info.get("protocol"),
        "mae": float(error.mean()),
        "mae_mean": float(np.abs(y - mean_value).mean()),
        "coverage_90": calibration.coverage_90,
        "frame_spearman": calibration.frame_spearman,
        "point_spearman": calibration.point_spearman,
        "mean_std": calibration.mean_std,
        "points": int(error.size),
        "inside": [int((error <= z_of(p) * s).sum()) for p in LEVELS],
    }


def pooled(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per row (and all rows): coverage pooled over points, reliability, mean ρ and σ."""
    from mech2ep.analysis.calibration import LEVELS

    names = [name for name, *_ in IMAGER_ROWS if any(r["row"] == name for r in results)]
    out = []
    for name in [*names, "all rows"]:
        group = [r for r in results if name in ("all rows", r["row"])]
        points = sum(r["points"] for r in group)
        inside = np.sum([r["inside"] for r in group], axis=0) / points
        out.append({
            "row": name,
            "n": len(group),
            "mae": float(np.mean([r["mae"] for r in group])),
            "mae_mean": float(np.mean([r["mae_mean"] for r in group])),
            "coverage_90": float(inside[LEVELS.index(0.9)]),
            "reliability": [[p, float(c)] for p, c in zip(LEVELS, inside, strict=True)],
            "frame_spearman": _finite_mean([r["frame_spearman"] for r in group]),
            "point_spearman": _finite_mean([r["point_spearman"] for r in group]),
            "mean_std": float(np.mean([r["mean_std"] for r in group])),
        })  # fmt: skip
    return out


def table(rows: list[dict[str, Any]], full_std: float) -> str:
    lines = [
        "| observation | cases | MAE | mean predictor | 90 % coverage | frame ρ(σ, MAE) "
        "| point ρ(σ, error) | mean σ | σ ÷ full motion's |",
        "|" + "---|" * 9,
    ]
    for r in rows:
        lines.append(
            f"| {r['row']} | {r['n']} | {r['mae']:.3f} | {r['mae_mean']:.3f} "
            f"| {r['coverage_90']:.3f} | {_f(r['frame_spearman'], 2)} "
            f"| {_f(r['point_spearman'], 2)} | {r['mean_std']:.3f} "
            f"| {r['mean_std'] / full_std:.2f} |"
        )
    return "\n".join(lines)


def figure(summary: dict[str, list[dict[str, Any]]], path: Path) -> None:
    """Reliability diagrams (nominal against observed coverage) and the mean σ per row."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.4))
    left.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="calibrated")
    test = {r["row"]: r for r in summary["test"]}
    for name, style in (("full", "-o"), ("grid-4-noise-0.5", "-s"), ("walls", "-^"),
                        ("all rows", "-k")):  # fmt: skip
        if name in test:
            p, c = np.array(test[name]["reliability"]).T
            left.plot(p, c, style, ms=4, label=f"test: {name}")
    shapes = {r["row"]: r for r in summary.get("shapes", [])}
    if "full" in shapes:
        p, c = np.array(shapes["full"]["reliability"]).T
        left.plot(p, c, "-x", color="tab:red", ms=5, label="unseen shapes: full")
    left.set(xlabel="nominal coverage of the central interval",
             ylabel="observed coverage", xlim=(0, 1), ylim=(0, 1), title="Reliability")  # fmt: skip
    left.legend(fontsize=8)
    rows = [r for r in summary["test"] if r["row"] != "all rows"]
    right.bar(range(len(rows)), [r["mean_std"] for r in rows], color="tab:blue", label="mean σ")
    right.plot(range(len(rows)), [r["mae"] for r in rows], "o", color="k", label="MAE")
    if "full" in shapes:
        right.axhline(shapes["full"]["mean_std"], color="tab:red", lw=1.2,
                      label="mean σ, unseen shapes (full motion)")  # fmt: skip
    right.set_xticks(range(len(rows)), [r["row"] for r in rows], rotation=40, ha="right",
                     fontsize=8)  # fmt: skip
    right.set(ylabel="normalised voltage", title="Held-out hearts: σ and error by observation")
    right.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    from mech2ep.nn.calibrate import calibrated_checkpoint
    from mech2ep.nn.checkpoint import load, read_checkpoint

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(REPO / "runs/imaging-aug-nll/last.pt"))
    parser.add_argument("--calibrated", default=str(REPO / "runs/imaging-aug-nll-calibrated.pt"))
    parser.add_argument("--validation", nargs="+", default=list(VALIDATION))
    parser.add_argument("--data", nargs="+", default=list(DATA))
    parser.add_argument("--shapes", nargs="+", default=list(SHAPES))
    parser.add_argument("--rows", default=",".join(name for name, *_ in IMAGER_ROWS))
    parser.add_argument("--json", default=str(REPO / "docs/results/confidence.json"))
    parser.add_argument("--figure", default=str(REPO / "docs/figures/confidence.png"))
    args = parser.parse_args(argv)
    rows = tuple(r for r in IMAGER_ROWS if r[0] in args.rows.split(","))
    validation = [Path(s) for s in args.validation]
    fit = calibrated_checkpoint(
        args.model,
        validation,
        args.calibrated,
        cases=[(c[2], c[3]) for c in cases(validation, rows)],
    )
    before, after = fit["coverage_before"], fit["coverage_after"]
    print(f"calibration: σ × {fit['scale']:.3f}; the 90 % interval covered {before:.3f} of the "
          f"validation points, now {after:.3f}")  # fmt: skip
    model = load(args.calibrated, backend="dense")
    mean_value = float(read_checkpoint(args.model)["data"]["target_mean"])
    results: dict[str, list[dict[str, Any]]] = {"test": [], "shapes": []}
    for part, stores, part_rows in (
        ("test", stores_of(args.data), rows),
        ("shapes", stores_of(args.shapes) if args.shapes else [], rows[:1]),
    ):
        for case in cases(stores, part_rows):
            results[part].append(score(model, mean_value, case))
            r = results[part][-1]
            print(f"{part} {Path(r['store']).name} {r['row']}: MAE {r['mae']:.3f}, coverage "
                  f"{r['coverage_90']:.3f}, frame rho {_f(r['frame_spearman'], 2)}")  # fmt: skip
    summary = {part: pooled(found) for part, found in results.items() if found}
    full_std = next(r["mean_std"] for r in summary["test"] if r["row"] == rows[0][0])
    for part, found in summary.items():
        print(f"\n{part}\n" + table(found, full_std))
    result = {
        "model": args.model,
        "calibrated": args.calibrated,
        "calibration": fit,
        "machine": platform.processor() or platform.machine(),
        "rows": results,
        "summary": summary,
    }
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    figure(summary, Path(args.figure))
    print(f"wrote {args.json} and {args.figure}")


if __name__ == "__main__":
    main()

"""Issue 33 part 3: the shipped model on tissue shapes that are not hearts (run through
``benchmarks/generalisation.py --experiment shapes``).

Shapes (:mod:`mech2ep.geometry.shapes`, ``mech2ep geometry --shape NAME --dp 3``): the Utah
teapot as a 9 mm shell ("VTea"), a thick ring and a bent tube, each held by one face. Each is
simulated as a user would, ``mech2ep simulate --heart SHAPE.vtu --model AP --protocol P``
with the protocol's default duration (S1 focal 2,600 ms, S1S2 reentry 3,900 ms), and so are
held-out hearts (templates 9 and 10, never trained on) for reference. Every store is
predicted with ``mech2ep predict`` at its defaults (``--align auto``) and with
``--align none`` (the pose estimate assumes a heart), and scored with
:func:`mech2ep.analysis.metrics.score_simulation` (the function ``mech2ep evaluate`` uses),
beside two constants: the model's training mean (the mean predictor) and the best constant,
the median of the true voltage over the scored frames (the constant with the least MAE).

The motion is checked for being physical: the peak displacement, the smallest det F of any
particle in any frame (F fitted by least squares to the particle's reference neighbours
within 1.5 dp, where they span three dimensions) and the closest approach of two particles
more than 2 dp apart at rest (a wall passing through another would bring them within a
fraction of dp).

Nothing is tuned; the shapes are never trained on. Resumable: existing files are kept.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from generalisation import MODEL, REPO, Case, _f, mech2ep, score, simulate, store_path, write_result

SHAPES = ("teapot", "ring", "bent-tube")
#: (template, seed, protocol) of the held-out heart references.
HEARTS = ((9, 4301, "S1"), (10, 4302, "S1"), (9, 4303, "S1S2"), (10, 4304, "S1S2"))
SHAPE_SEED = 4400
PROTOCOLS = ("S1", "S1S2")
DT_SAVE_MS = 20.0
#: F is fitted to each particle's reference neighbours within this many dp.
NEIGHBOUR_DP = 1.5
#: Two particles farther apart than this many dp at rest are "not neighbours" for the
#: closest-approach check: beyond the lattice cube's body diagonal (√3 dp), which a strongly
#: sheared cube brings close without any wall passing through another.
APART_DP = 2.0


def shape_cases(
    root: Path,
    shapes: tuple[str, ...] = SHAPES,
    protocols: tuple[str, ...] = PROTOCOLS,
    hearts: bool = True,
    duration: float | None = None,
) -> list[Case]:
    """The experiment's simulations (``duration`` None: each protocol's default)."""
    extra = () if duration is None else ("--duration", f"{duration:g}")
    cases = []
    for shape in shapes:
        for protocol in protocols:
            seed = SHAPE_SEED + 10 * SHAPES.index(shape) + PROTOCOLS.index(protocol)
            name = f"{shape}-AP-{protocol}"
            command = (
                mech2ep(), "simulate", "--heart", str(root / "shapes" / f"{shape}.vtu"),
                "--seed", str(seed), "--model", "AP", "--protocol", protocol, *extra,
                "--dt-save", f"{DT_SAVE_MS:g}", "--out", str(root / "shapes" / f"{name}.zarr"),
            )  # fmt: skip
            kind = "focal" if protocol == "S1" else "reentry"
            cases.append(Case(name, "sph", shape, command, f"{shape}, AP {kind} (seed {seed})"))
    for template, seed, protocol in HEARTS if hearts else ():
        if protocol not in protocols:
            continue
        name = f"heart-t{template}-AP-{protocol}"
        command = (
            mech2ep(), "simulate", "--template", str(template), "--seed", str(seed),
            "--dp", "3", "--model", "AP", "--protocol", protocol, *extra,
            "--dt-save", f"{DT_SAVE_MS:g}", "--out", str(root / "shapes" / f"{name}.zarr"),
        )  # fmt: skip
        kind = "focal" if protocol == "S1" else "reentry"
        label = f"heart, template {template}, AP {kind} (seed {seed})"
        cases.append(Case(name, "sph", "heart", command, label))
    return cases


def make_shapes(root: Path, shapes: tuple[str, ...] = SHAPES) -> None:
    """``mech2ep geometry --shape S --dp 3`` for each shape whose heart file is missing."""
    for shape in shapes:
        i = SHAPES.index(shape)
        out = root / "shapes" / f"{shape}.vtu"
        if out.exists():
            continue
        out.parent.mkdir(parents=True, exist_ok=True)
        command = [mech2ep(), "geometry", "--shape", shape, "--dp", "3",
                   "--seed", str(SHAPE_SEED + 10 * i), "--out", str(out),
                   "--png", str(out.with_name(f"{shape}-fibres.png"))]  # fmt: skip
        subprocess.run(command, check=True)


def model_tag(model: str) -> str:
    """A folder name for a model: ``pretrained``, the run folder of ``RUN/best.pt``, or
    ``RUN-last`` for ``RUN/last.pt``."""
    path = Path(model)
    if path.suffix == ".pt" and path.name in ("best.pt", "last.pt"):
        return path.parent.name + ("-last" if path.name == "last.pt" else "")
    return path.stem


def predict_with(model: str, case: Case, pred_dir: Path, align: str) -> Path:
    """``mech2ep predict --model MODEL --align ALIGN`` of the case's store, unless done."""
    out = pred_dir / model_tag(model) / f"{case.name}-align-{align}.zarr"
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        command = [mech2ep(), "predict", "--model", model, "--input", str(store_path(case)),
                   "--align", align, "--backend", "dense", "--out", str(out)]  # fmt: skip
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return out


def score_shape(
    model: str, case: Case, pred_dir: Path, mean_value: float, common_ms: float
) -> dict[str, Any]:
    """The figures of one case for one model: ``score`` of the prediction at predict's
    defaults (align auto), the best constant beside it, and the MAE with ``--align none``."""
    auto = predict_with(model, case, pred_dir, "auto")
    row = score(case, auto, mean_value, common_ms)
    row["best_constant"], row["best_constant_mae"] = best_constant_mae(case, auto)
    row["ratio_best_constant"] = row["mae"] / row["best_constant_mae"]
    none = score(case, predict_with(model, case, pred_dir, "none"), mean_value, common_ms)
    row["mae_align_none"] = none["mae"]
    row["ratio_best_constant_align_none"] = none["mae"] / row["best_constant_mae"]
    row["activation_r_align_none"] = none["activation_r_beat"]
    row.pop("common_window", None)
    return row


def best_constant_mae(case: Case, pred_path: Path) -> tuple[float, float]:
    """(the best constant, its MAE) over the frames the prediction covers."""
    from mech2ep.data.store import open_store

    truth = open_store(store_path(case)).voltage().astype(np.float64)
    guess = open_store(pred_path).frames_array("voltage_pred")
    scored = truth[np.isfinite(guess).all(axis=1)]
    c = float(np.median(scored))
    return c, float(np.abs(scored - c).mean())


def motion_check(case: Case) -> dict[str, Any]:
    """Peak displacement, the smallest det F, and the closest approach of non-neighbours."""
    from scipy.spatial import cKDTree

    from mech2ep.data.store import open_store

    store = open_store(store_path(case))
    x0 = np.asarray(store.reference("positions"), np.float64)
    dp = float(store.attrs.get("dp_mm") or np.median(cKDTree(x0).query(x0, k=2)[0][:, 1]))
    motion = store.positions().astype(np.float64)
    pairs = cKDTree(x0).query_pairs(NEIGHBOUR_DP * dp, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    d_ref = x0[j] - x0[i]
    # least-squares F per particle over its reference neighbour pairs: F = B A^{-1}
    a = np.zeros((len(x0), 3, 3))
    for p, sign in ((i, 1.0), (j, 1.0)):
        np.add.at(a, p, np.einsum("ni,nj->nij", d_ref, d_ref) * sign)
    a_inv = np.linalg.pinv(a)
    # F is fitted only where the neighbours span 3-D (an edge particle's may lie in a plane)
    eig = np.linalg.eigvalsh(a)
    fitted = eig[:, 0] > 0.1 * eig[:, 2]
    min_det, closest = np.inf, np.inf
    for x in motion[:: max(len(motion) // 60, 1)]:
        d_cur = x[j] - x[i]
        b = np.zeros((len(x0), 3, 3))
        outer = np.einsum("ni,nj->nij", d_cur, d_ref)
        np.add.at(b, i, outer)
        np.add.at(b, j, outer)
        det = np.linalg.det(b @ a_inv)[fitted]
        min_det = min(min_det, float(det.min()))
        near = cKDTree(x).query_pairs(0.5 * dp, output_type="ndarray")
        if len(near):
            far_in_ref = np.linalg.norm(x0[near[:, 0]] - x0[near[:, 1]], axis=1) > APART_DP * dp
            if far_in_ref.any():
                gap = np.linalg.norm(x[near[far_in_ref, 0]] - x[near[far_in_ref, 1]], axis=1)
                closest = min(closest, float(gap.min()))
    held = store.attrs.get("held_particles")
    return {
        "dp_mm": dp,
        "held_particles": held,
        "det_F_particles": int(fitted.sum()),
        "min_det_F": min_det,
        "non_neighbours_within_half_dp": bool(np.isfinite(closest)),
        "closest_non_neighbour_mm": None if not np.isfinite(closest) else closest,
    }


def shapes_table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| case | particles | MAE | mean predictor | best constant | MAE / best constant "
        "| MAE, align none | activation r | origin mm | peak displacement mm | min det F "
        "| closest, > 2 dp apart at rest, mm |",
        "|" + "---|" * 12,
    ]
    for r in rows:
        lines.append(
            f"| {r['label']} | {r['nodes']} | {_f(r['mae'])} | {_f(r['mae_mean'])} "
            f"| {_f(r['best_constant_mae'])} | {_f(r['ratio_best_constant'], 2)} "
            f"| {_f(r['mae_align_none'])} | {_f(r['activation_r_beat'], 2)} "
            f"| {_f(r['origin_mm'], 1)} | {r['peak_displacement_mm']:.1f} "
            f"| {_f(r['motion']['min_det_F'], 2)} "
            f"| {_f(r['motion']['closest_non_neighbour_mm'], 1)} |"
        )
    return "\n".join(lines)


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for group in ("shape", "heart"):
        chosen = [r for r in rows if (r["group"] == "heart") == (group == "heart")]
        if not chosen:
            continue
        keys = ("mae", "mae_mean", "best_constant_mae", "ratio_best_constant",
                "mae_align_none", "activation_r_beat")  # fmt: skip
        out[group] = {
            "n": len(chosen),
            **{
                k: float(np.nanmean([np.nan if r[k] is None else r[k] for r in chosen]))
                for k in keys
            },
            "goal_met": sum(bool(r["ratio_best_constant"] <= 0.5) for r in chosen),
        }
    return out


def experiment_shapes(args: Any) -> None:
    from mech2ep.nn.checkpoint import read_checkpoint

    root = Path(args.root)
    shapes = tuple(args.shapes.split(","))
    unknown = [s for s in shapes if s not in SHAPES]
    if unknown:
        raise SystemExit(f"--shapes: unknown {', '.join(unknown)}; choose from {', '.join(SHAPES)}")
    protocols = tuple(args.protocols.split(","))
    cases = shape_cases(root, shapes, protocols, args.hearts, args.duration)
    if args.simulate:
        make_shapes(root, shapes)
        walls = {c.name: simulate(c, root / "logs") for c in cases}
    else:
        walls = {}
    ready = [c for c in cases if store_path(c).exists()]
    mean_value = float(read_checkpoint(MODEL)["data"]["target_mean"])
    rows = []
    for case in ready:
        row = score_shape(MODEL, case, root / "pred", mean_value, args.common_ms)
        row["motion"] = motion_check(case)
        if walls.get(case.name) is not None:
            row["simulate_wall_s"] = walls[case.name]
        rows.append(row)
    print(shapes_table(rows))
    result = {
        "experiment": "shapes",
        "issue": 33,
        "model": "pretrained",
        "mean_predictor": mean_value,
        "rules": "shapes never trained on; nothing tuned; `mech2ep predict` defaults "
        "(align auto) and --align none",
        "goal": "MAE <= 0.5x the best constant on non-heart shapes",
        "missing": [c.name for c in cases if c not in ready],
        "summary": summary(rows),
        "cases": rows,
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
        "date": time.strftime("%Y-%m-%d"),
    }
    if args.figure_dir:
        result["figures"] = figures(rows, Path(args.figure_dir))
    write_result(result, args.json)


def figures(rows: list[dict[str, Any]], folder: Path) -> list[str]:
    """Truth | prediction | difference for every shape's focal and reentry case, and videos of
    the teapot's."""
    from mech2ep.analysis.prediction import (
        render_activation_maps,
        render_prediction,
        write_prediction_video,
    )

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for r in rows:
        if r["group"] == "heart":
            continue
        stem = f"generalisation_shapes_{r['case']}".replace("-", "_")
        outputs = [(folder / f"{stem}.png", render_prediction)]
        if r["case"].endswith("S1"):
            outputs.append((folder / f"{stem}_activation.png", render_activation_maps))
        if r["group"] == "teapot":
            outputs.append((folder / f"{stem}.mp4", write_prediction_video))
        for path, draw in outputs:
            if not path.exists():
                draw(r["prediction"], path)
            written.append(str(path.relative_to(REPO) if path.is_relative_to(REPO) else path))
    return written


def evaluate_rows(model: str, data: list[str], folder: Path) -> dict[str, dict[str, Any]]:
    """``mech2ep evaluate`` rows of ``model`` on ``data`` by store (the report for the same
    model and data is kept and reused)."""
    import hashlib

    from generalisation import _rows

    key = hashlib.sha256("\n".join(data).encode()).hexdigest()[:8]
    report = folder / f"{model_tag(model)}-{key}"
    if not (report / "metrics.json").exists():
        command = [mech2ep(), "evaluate", "--model", model, "--out", str(report), "--viewer",
                   "0", "--figures", "0", "--no-videos", "--backend", "dense"]  # fmt: skip
        for d in data:
            command += ["--data", d]
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return _rows(json.loads((report / "metrics.json").read_text()))


def heart_test(model: str, data: list[str], folder: Path) -> dict[str, float]:
    """MAE per held-out heart store from ``mech2ep evaluate``."""
    return {store: float(r["mae"]) for store, r in evaluate_rows(model, data, folder).items()}


def hearts_over(hearts: dict[str, float], shipped: dict[str, float]) -> float:
    """Mean MAE over the held-out heart stores both models were scored on, over the shipped
    model's on the same stores (``heart_test`` rows)."""
    same = sorted(set(hearts) & set(shipped))
    return float(np.mean([hearts[s] for s in same]) / np.mean([shipped[s] for s in same]))


def experiment_shapes_training(args: Any) -> None:
    """The shipped model and the shape-diversity runs on the six shape cases and the held-out
    hearts, and the ship rule of docs/generalisation.md section 3 (models: the shipped first)."""
    from mech2ep.nn.checkpoint import read_checkpoint

    root = Path(args.root)
    models = [m for m in args.models.split(",") if m]
    cases = shape_cases(root)
    shapes = [c for c in cases if c.group != "heart"]
    hearts = [str(store_path(c)) for c in cases if c.group == "heart"]
    data = [d for d in args.heart_test.split(",") if d] + hearts
    result: dict[str, Any] = {"experiment": "shapes-training", "issue": 33, "models": {}}
    for model in models:
        mean_value = float(read_checkpoint(model)["data"]["target_mean"])
        rows = [score_shape(model, c, root / "pred", mean_value, args.common_ms) for c in shapes]
        heart = heart_test(model, data, root / "eval-hearts")
        result["models"][model] = {
            "target_mean": mean_value,
            "shapes": rows,
            "hearts": heart,
            "shapes_ratio_best_constant": float(np.mean([r["ratio_best_constant"] for r in rows])),
            "shapes_ratio_align_none": float(
                np.mean([r["ratio_best_constant_align_none"] for r in rows])
            ),
            "shapes_activation_r": float(np.nanmean([r["activation_r_beat"] for r in rows])),
            "hearts_mae": float(np.mean(list(heart.values()))),
            "hearts_n": len(heart),
        }
    shipped = result["models"][models[0]]
    for model in models[1:]:
        m = result["models"][model]
        m["hearts_over_shipped"] = hearts_over(m["hearts"], shipped["hearts"])
        m["rule"] = {
            "a_shapes_ratio_le_0.5": m["shapes_ratio_best_constant"] <= 0.5,
            "b_hearts_le_1.05x_shipped": m["hearts_over_shipped"] <= 1.05,
        }
        m["ships"] = all(m["rule"].values())
    print(training_table(result))
    write_result(result, args.json)


def training_table(result: dict[str, Any]) -> str:
    lines = [
        "| model | shapes: MAE / best constant | align none | activation r "
        "| held-out hearts: MAE (stores) | ÷ shipped | ships by the rule |",
        "|" + "---|" * 7,
    ]
    for model, m in result["models"].items():
        lines.append(
            f"| {model_tag(model)} | {m['shapes_ratio_best_constant']:.2f} "
            f"| {m['shapes_ratio_align_none']:.2f} | {m['shapes_activation_r']:.2f} "
            f"| {m['hearts_mae']:.4f} ({m['hearts_n']}) "
            f"| {_f(m.get('hearts_over_shipped'), 3)} | {m.get('ships', '—')} |"
        )
    per_case = ["", "| case | " + " | ".join(model_tag(m) for m in result["models"]) + " |"]
    per_case.append("|" + "---|" * (1 + len(result["models"])))
    first = next(iter(result["models"].values()))
    for i, row in enumerate(first["shapes"]):
        cells = [
            f"{m['shapes'][i]['mae']:.3f} ({m['shapes'][i]['ratio_best_constant']:.2f})"
            for m in result["models"].values()
        ]
        per_case.append(f"| {row['label']} | " + " | ".join(cells) + " |")
    return "\n".join(lines + per_case)

"""Issue 33 part 1, the SPH-only levers scored by the rule of docs/generalisation.md, section 1
("Training with less drag and coarser clouds"): each model on the FEM cases (the paper's
convention and the FEM on the SPH hearts' surfaces, never trained on), on the three SPH focal
references, and on the 13 held-out SPH heart stores of section 3's rule.

    python benchmarks/generalisation.py --experiment fem-training \
        [--models pretrained,runs/drag-density-1/last.pt,...]

Every FEM and SPH reference case is predicted with ``mech2ep predict`` at its defaults
(``--align auto``) and scored over frames ≤ ``--common-ms`` (500 ms); the heart stores by
``mech2ep evaluate``. Resumable: predictions and reports that exist are kept.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from generalisation import (
    Case,
    factor_cases,
    fem_cases,
    mech2ep,
    score,
    sph_cases,
    store_path,
    write_result,
)
from generalisation_shapes import (
    heart_test,
    hearts_over,
    model_tag,
    predict_with,
    shape_cases,
)

#: the models of the rule: the shipped first, the candidate second
MODELS = (
    "pretrained",
    "runs/drag-density-1/last.pt",
    "runs/density-1/last.pt",
    "runs/drag-1/last.pt",
    "runs/shapes-hearts-1/last.pt",
)


def test_cases(root: Path) -> dict[str, list[Case]]:
    """The FEM cases of the rule (those simulated) and the SPH focal references."""
    paper = [c for c in fem_cases(root, 500.0, 500.0) if store_path(c).exists()]
    surfaces = factor_cases(root, ["geometry"], 800.0)
    low = root / "geometry" / "fem-t9-s4201-LV-low.zarr"
    command = (mech2ep(), "fem", "simulate", "--surface", "t9-s4201-3mm.vtp", "--resolution",
               "low", "--site", "LV", "--duration", "800", "--dt-save", "20",
               "--out", str(low))  # fmt: skip
    surfaces.append(Case("geometry/LV-low-s0", "fem", "geometry", command,
                         "geometry: FEM LV, low, SPH heart t9-s4201"))  # fmt: skip
    return {"fem_paper": paper, "fem_surfaces": surfaces, "sph_focal": sph_cases(root)}


def windowed(row: dict[str, Any]) -> dict[str, Any]:
    """A scored row's figures over the common window, with its name."""
    c = row["common_window"]
    return {"case": row["case"], "label": row["label"], "mae": c["mae"],
            "mae_mean": c["mae_mean"], "ratio": c["ratio"],
            "activation_r": c["activation_r_beat"], "origin_mm": c["origin_mm"]}  # fmt: skip


def experiment_fem_training(args: Any) -> None:
    from mech2ep.nn.checkpoint import read_checkpoint

    root = Path(args.root)
    models = [m for m in (args.models.split(",") if args.models else MODELS) if m]
    cases = test_cases(root)
    hearts = [str(store_path(c)) for c in shape_cases(root) if c.group == "heart"]
    heart_data = [d for d in args.heart_test.split(",") if d] + hearts
    result: dict[str, Any] = {"experiment": "fem-training", "issue": 33, "models": {}}
    for model in models:
        mean_value = float(read_checkpoint(model)["data"]["target_mean"])
        entry: dict[str, Any] = {"target_mean": mean_value}
        for group, chosen in cases.items():
            rows = [
                windowed(score(c, predict_with(model, c, root / "pred", "auto"), mean_value,
                               args.common_ms))
                for c in chosen
            ]  # fmt: skip
            entry[group] = rows
            entry[f"{group}_mean"] = {
                k: float(np.nanmean([r[k] for r in rows]))
                for k in ("mae", "mae_mean", "ratio", "activation_r")
            }
            entry[f"{group}_goals_met"] = sum(
                r["ratio"] <= 0.5 and r["activation_r"] >= 0.8 for r in rows
            )
        heart = heart_test(model, heart_data, root / "eval-hearts")
        entry["hearts"] = heart
        entry["hearts_mae"] = float(np.mean(list(heart.values())))
        sph = entry["sph_focal_mean"]["mae"]
        entry["fem_paper_over_sph_focal"] = entry["fem_paper_mean"]["mae"] / sph
        entry["fem_surfaces_over_sph_focal"] = entry["fem_surfaces_mean"]["mae"] / sph
        result["models"][model] = entry
        print(f"{model_tag(model):22s} FEM paper ratio {entry['fem_paper_mean']['ratio']:.2f} "
              f"r {entry['fem_paper_mean']['activation_r']:.2f} | surfaces "
              f"{entry['fem_surfaces_mean']['ratio']:.2f} | SPH focal "
              f"{entry['sph_focal_mean']['ratio']:.2f} | hearts {entry['hearts_mae']:.4f}",
              flush=True)  # fmt: skip
    shipped = result["models"][models[0]]
    for model in models[1:]:
        m = result["models"][model]
        m["hearts_over_shipped"] = hearts_over(m["hearts"], shipped["hearts"])
        m["fem_paper_ratio_over_shipped"] = (
            m["fem_paper_mean"]["ratio"] / shipped["fem_paper_mean"]["ratio"]
        )
    candidate = result["models"][models[1]] if len(models) > 1 else None
    if candidate is not None:
        candidate["rule"] = {
            "a_hearts_le_1.05x_shipped": candidate["hearts_over_shipped"] <= 1.05,
            "b_fem_paper_ratio_le_0.9x_shipped": candidate["fem_paper_ratio_over_shipped"] <= 0.9,
        }
        candidate["ships"] = all(candidate["rule"].values())
        result["candidate"] = models[1]
    print(training_table(result))
    write_result(result, args.json)


def training_table(result: dict[str, Any]) -> str:
    lines = [
        "| model | FEM, paper's convention: ratio (r) | goals met | FEM on the SPH surfaces: "
        "ratio (r) | SPH focal: MAE, ratio (r) | FEM ÷ SPH focal MAE | held-out hearts MAE "
        "| ÷ shipped |",
        "|" + "---|" * 8,
    ]
    for model, m in result["models"].items():
        p, s, f = m["fem_paper_mean"], m["fem_surfaces_mean"], m["sph_focal_mean"]
        over = m.get("hearts_over_shipped")
        lines.append(
            f"| {model_tag(model)} | {p['ratio']:.2f} ({p['activation_r']:.2f}) "
            f"| {m['fem_paper_goals_met']}/{len(m['fem_paper'])} "
            f"| {s['ratio']:.2f} ({s['activation_r']:.2f}) "
            f"| {f['mae']:.3f}, {f['ratio']:.2f} ({f['activation_r']:.2f}) "
            f"| {m['fem_paper_over_sph_focal']:.1f} | {m['hearts_mae']:.4f} "
            f"| {'—' if over is None else f'{over:.3f}'} |"
        )
    return "\n".join(lines)

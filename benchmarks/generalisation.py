"""Issue 33, generalisation experiments. ``--experiment fem``: SPH → FEM (part 1, measurement);
``--experiment fem-factors``: one factor at a time towards the SPH model (``FACTORS`` below) on
the nine very-low FEM cases, scored over frames ≤ ``--common-ms``; ``--experiment shapes``:
non-heart shapes (part 3, ``generalisation_shapes.py``); ``--experiment lomo``: leave one ionic
model out (part 2, ``generalisation_lomo.py``).

The shipped model (``pretrained``, trained only on SPH simulations) predicts the voltage of
finite-element (FEM) focal AP beats from their motion, and of SPH focal AP beats of held-out
templates (9, 10) of similar size, scored the same way:

* FEM: the paper's six cases (stimulus LV, RV, septum × resolution ``low`` 3 mm and
  ``very-low`` 6 mm, generated heart seed 0) and six more (very-low, heart seeds 1 and 2, the
  three sites); ``mech2ep fem simulate --duration 800 --dt-save 20`` (mechanics on, the
  default base boundary ``horizontal``, the paper's FEM convention).
* SPH: ``mech2ep simulate --dp 3 --model AP --duration 800`` on template 9 seed 4201,
  template 10 seed 4202, template 9 seed 4203 (fresh seeds; templates 9–10 are the shipped
  model's test templates, never trained on).

Every store is predicted with ``mech2ep predict`` (default ``--align auto``, as a user runs
it) and scored with :func:`mech2ep.analysis.metrics.score_simulation`, the function
``mech2ep evaluate`` uses: MAE over the predicted frames, the mean predictor's MAE (the
model's training mean), both over the wave frames (≥ 5 % of the tissue above 0.5), the
per-beat activation-map correlation and focal-origin distance (median of the earliest 1 %
activated points). Added here: the activation correlation over the whole run (activation
time = first upward crossing of 0.5, over the nodes activated in both), and the distance
between the single earliest-activated node of truth (all frames, so the stimulus) and of the
prediction. ``mech2ep evaluate`` (no alignment: the motion as given) is run on the same
stores as a cross-check; its MAE is the ``MAE, align none`` column.

FEM data is never used for training or model choice; nothing is tuned. Resumable: existing
simulation, prediction and report files are kept.

    python benchmarks/generalisation.py --experiment fem-factors [--variants paper,damped]
    python benchmarks/generalisation.py --experiment fem [--root runs/generalisation]
        [--low-duration 800] [--no-simulate] [--json docs/results/generalisation_fem.json]
        [--figure docs/figures/generalisation_fem.png]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
MODEL = "pretrained"
SITES = ("LV", "RV", "septum")
SPH_CASES = ((9, 4201), (10, 4202), (9, 4203))
DURATION_MS = 800.0
DT_SAVE_MS = 20.0
#: Every case is also scored over its frames up to this time (ms), so that runs of different
#: lengths (the FEM low cases may be shorter) compare on the same window.
COMMON_MS = 500.0


@dataclass(frozen=True)
class Case:
    """One simulation of the experiment and the command that makes it."""

    name: str
    simulator: str  # "fem" | "sph"
    group: str  # "paper" (the paper's six FEM cases) | "more" | "sph"
    command: tuple[str, ...]
    label: str


def mech2ep() -> str:
    """The ``mech2ep`` next to this Python (the venv's), else the one on PATH."""
    here = Path(sys.executable).with_name("mech2ep")
    return str(here) if here.exists() else "mech2ep"


def fem_cases(root: Path, low_duration: float, more_duration: float) -> list[Case]:
    cases = []
    plan = [(site, "low", 0, "paper") for site in SITES]
    plan += [(site, "very-low", 0, "paper") for site in SITES]
    plan += [(site, "very-low", seed, "more") for seed in (1, 2) for site in SITES]
    for site, res, seed, group in plan:
        name = f"{site}-{res}-s{seed}"
        duration = (
            low_duration if res == "low" else DURATION_MS if group == "paper" else more_duration
        )
        out = root / "fem" / f"{name}.zarr"
        command = (
            mech2ep(), "fem", "simulate", "--site", site, "--resolution", res,
            "--seed", str(seed), "--duration", f"{duration:g}", "--dt-save", f"{DT_SAVE_MS:g}",
            "--out", str(out),
        )  # fmt: skip
        size = "3 mm" if res == "low" else "6 mm"
        cases.append(Case(name, "fem", group, command, f"FEM {site}, {res} ({size}), heart {seed}"))
    return cases


#: The factor study (issue 33.1, second half): each variant changes one thing of the FEM's
#: very-low cases (3 hearts × 3 sites) towards the SPH simulator, nothing else. "damped": the
#: SPH solid's drag of the surroundings (0.3 kPa·ms/mm²) and viscosity (10 kPa·ms) as
#: backward-Euler damping of the FEM's quasi-static solves (the SPH solid is overdamped,
#: ζ ≈ 50, so its inertia is left out); "bulk833": the SPH's bulk modulus cap (ν 0.498 gives
#: κ = 833 kPa instead of 3,333); "elastic": the SPH's base held by an elastic medium;
#: "geometry": the FEM on the SPH reference hearts' own labelled surfaces (SPH_CASES, the
#: three hearts in place of generated hearts 0, 1, 2), re-meshed to the very-low 6 mm and
#: meshed as given (their labels kept), instead of its truncated ellipsoids; "slow-wave": the
#: FEM wave slowed to the SPH's speed at dp 3 (the diffusivities × 1/1.5²).
FACTORS: dict[str, dict[str, Any]] = {
    "paper": {},
    "damped": {"flags": ("--drag", "0.3", "--viscosity", "10")},
    "bulk833": {"config": {"mechanics": {"poisson": 0.498}}},
    "damped+bulk833": {
        "flags": ("--drag", "0.3", "--viscosity", "10"),
        "config": {"mechanics": {"poisson": 0.498}},
    },
    "elastic": {"flags": ("--boundary", "elastic")},
    "geometry": {"surfaces": True},
    # the FEM's S1 diffusivity 0.3 × 1/1.5² (speed ∝ √D): its wave then crosses template 9 in
    # about the SPH's 518 ms instead of 310-352 ms (second round)
    "slow-wave": {"flags": ("--d-iso", "0.133")},
}
#: Spacing of the SPH hearts' surfaces for the "geometry" variant, mm (very-low's elements).
GEOMETRY_SPACING_MM = 6.0


def sph_surface(root: Path, heart: int, spacing: float = GEOMETRY_SPACING_MM) -> Path:
    """The labelled surface of SPH reference heart ``heart`` (0-2, SPH_CASES) re-meshed to
    ``spacing`` mm, made once: ``mech2ep geometry`` at dp 3, then remesh and repair."""
    template, seed = SPH_CASES[heart]
    folder = root / "fem-factors" / "geometry" / "surfaces"
    out = folder / f"t{template}-s{seed}-{spacing:g}mm.vtp"
    if out.exists():
        return out
    folder.mkdir(parents=True, exist_ok=True)
    vtu = folder / f"t{template}-s{seed}.vtu"
    command = [mech2ep(), "geometry", "--template", str(template), "--seed", str(seed),
               "--dp", "3", "--out", str(vtu)]  # fmt: skip
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    from mech2ep.geometry.surface import read_surface, remesh, repair

    coarse = repair(remesh(read_surface(vtu.with_suffix(".vtp")), spacing))
    coarse.to_pyvista().save(out)
    return out


def factor_cases(root: Path, variants: list[str], duration: float) -> list[Case]:
    """The very-low FEM cases under each variant; "paper" reuses experiment fem's stores."""
    cases = []
    for variant in variants:
        spec = FACTORS[variant]
        extra: tuple[str, ...] = tuple(spec.get("flags", ()))
        if "config" in spec:
            path = root / "fem-factors" / f"{variant}.yaml"
            path.parent.mkdir(parents=True, exist_ok=True)
            import yaml

            path.write_text(yaml.safe_dump(spec["config"]))
            extra += ("--config", str(path))
        folder = root / "fem" if variant == "paper" else root / "fem-factors" / variant
        for seed in (0, 1, 2):
            heart = (
                ("--surface", str(sph_surface(root, seed)))
                if spec.get("surfaces")
                else ("--seed", str(seed))
            )
            for site in SITES:
                name = f"{site}-very-low-s{seed}"
                out = folder / f"{name}.zarr"
                command = (
                    mech2ep(), "fem", "simulate", "--site", site, "--resolution", "very-low",
                    *heart, "--duration", f"{duration:g}",
                    "--dt-save", f"{DT_SAVE_MS:g}", *extra, "--out", str(out),
                )  # fmt: skip
                which = (
                    "SPH heart t{}-s{}".format(*SPH_CASES[seed])
                    if spec.get("surfaces")
                    else f"heart {seed}"
                )
                label = f"{variant}: FEM {site}, very-low, {which}"
                key = name if variant == "paper" else f"{variant}/{name}"
                cases.append(Case(key, "fem", variant, command, label))
    return cases


def sph_cases(root: Path) -> list[Case]:
    cases = []
    for template, seed in SPH_CASES:
        name = f"t{template}-s{seed}"
        out = root / "sph" / f"{name}.zarr"
        command = (
            mech2ep(), "simulate", "--template", str(template), "--seed", str(seed),
            "--dp", "3", "--model", "AP", "--duration", f"{DURATION_MS:g}",
            "--dt-save", f"{DT_SAVE_MS:g}", "--out", str(out),
        )  # fmt: skip
        cases.append(
            Case(name, "sph", "sph", command, f"SPH AP focal, template {template}, seed {seed}")
        )
    return cases


def store_path(case: Case) -> Path:
    return Path(case.command[case.command.index("--out") + 1])


def simulate(case: Case, log_dir: Path) -> float | None:
    """Run the case's command unless its store exists; wall seconds (None if skipped)."""
    out = store_path(case)
    if out.exists():
        return None
    out.parent.mkdir(parents=True, exist_ok=True)
    (log_dir / case.name).parent.mkdir(parents=True, exist_ok=True)
    print(f"simulating {case.name}: {' '.join(case.command[1:])}", flush=True)
    started = time.perf_counter()
    with open(log_dir / f"{case.name}.log", "w") as log:
        subprocess.run(case.command, check=True, stdout=log, stderr=subprocess.STDOUT)
    return time.perf_counter() - started


def predict(case: Case, pred_dir: Path) -> Path:
    """``mech2ep predict`` (default alignment) of the case's store, unless done."""
    out = pred_dir / f"{case.name}.zarr"
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        command = [
            mech2ep(),
            "predict",
            "--model",
            MODEL,
            "--backend",
            "dense",
            "--input",
            str(store_path(case)),
        ]
        subprocess.run([*command, "--out", str(out)], check=True)
    return out


def evaluate(cases: list[Case], folder: Path) -> dict[str, dict[str, Any]]:
    """``mech2ep evaluate`` (no alignment: the motion as given) of each store, one report
    folder per case (``folder/NAME/metrics.json``), skipped where it exists; rows by store."""
    rows: dict[str, dict[str, Any]] = {}
    for case in cases:
        report = folder / case.name
        if not (report / "metrics.json").exists():
            command = [mech2ep(), "evaluate", "--model", MODEL, "--out", str(report),
                       "--data", str(store_path(case).resolve()), "--viewer", "0",
                       "--figures", "0", "--no-videos", "--backend", "dense"]  # fmt: skip
            subprocess.run(command, check=True)
        rows.update(_rows(json.loads((report / "metrics.json").read_text())))
    return rows


def _rows(report: Any) -> dict[str, dict[str, Any]]:
    rows = report["rows"] if isinstance(report, dict) and "rows" in report else report
    if isinstance(report, dict) and "simulations" in report:
        rows = report["simulations"]
    return {str(Path(r["store"]).resolve()): r for r in rows}


def score(case: Case, pred_path: Path, mean_value: float, common_ms: float) -> dict[str, Any]:
    """The figures of one case from its store and its prediction store."""
    from mech2ep.analysis.activation import activation_times
    from mech2ep.analysis.metrics import score_simulation
    from mech2ep.data.store import open_store

    store = open_store(store_path(case))
    pred = open_store(pred_path)
    truth = store.voltage().astype(np.float64)
    guess = pred.frames_array("voltage_pred").astype(np.float64)
    t = np.asarray(store.time, dtype=np.float64)
    x = np.asarray(store.reference("positions"), dtype=np.float64)
    s = score_simulation(truth, guess, t, x, mean_value)
    predicted = np.isfinite(guess).all(axis=1)
    act_true = activation_times(truth[predicted], t[predicted])
    act_pred = activation_times(guess[predicted], t[predicted])
    both = np.isfinite(act_true) & np.isfinite(act_pred)
    r_all = (
        float(np.corrcoef(act_true[both], act_pred[both])[0, 1])
        if both.sum() >= 10 and act_true[both].std() > 0 and act_pred[both].std() > 0
        else float("nan")
    )
    # the single earliest node: truth over every frame (the stimulus), prediction over its own
    act_true_full = activation_times(truth, t)
    start_true = _earliest(truth, act_true_full)
    start_pred = int(np.nanargmin(act_pred)) if np.isfinite(act_pred).any() else None
    origin_node = (
        float(np.linalg.norm(x[start_true] - x[start_pred]))
        if start_true is not None and start_pred is not None
        else float("nan")
    )
    early = t <= common_ms + 1e-6
    c = score_simulation(truth[early], guess[early], t[early], x, mean_value)
    common = {
        "until_ms": common_ms,
        "mae": c.mae,
        "mae_mean": c.mae_mean,
        "ratio": c.mae / c.mae_mean,
        "mae_wave": c.mae_wave,
        "mae_mean_wave": c.mae_mean_wave,
        "activation_r_beat": c.activation_correlation,
        "origin_mm": c.origin_distance_mm,
    }
    alignment = pred.attrs.get("alignment") or {}
    motion = store.positions().astype(np.float64)
    displacement = np.linalg.norm(motion - x[None], axis=2)
    step = np.linalg.norm(np.diff(motion, axis=0), axis=2).mean(axis=1)  # mean per frame step
    drift = np.linalg.norm(motion.mean(axis=1) - x.mean(axis=0), axis=1)
    return {
        "case": case.name,
        "label": case.label,
        "simulator": case.simulator,
        "group": case.group,
        "store": str(store_path(case)),
        "prediction": str(pred_path),
        "command": " ".join(["mech2ep", *case.command[1:]]),
        "nodes": int(truth.shape[1]),
        "frames": int(truth.shape[0]),
        "duration_ms": float(t[-1]),
        "peak_displacement_mm": float(displacement.max()),
        "mean_displacement_max_mm": float(displacement.mean(axis=1).max()),
        "frame_step_max_mm": float(step.max()),
        "centroid_drift_max_mm": float(drift.max()),
        "mae": s.mae,
        "mae_mean": s.mae_mean,
        "ratio": s.mae / s.mae_mean,
        "mae_wave": s.mae_wave,
        "mae_mean_wave": s.mae_mean_wave,
        "wave_frames": s.wave_frames,
        "predicted_frames": s.frames,
        "activation_r_beat": s.activation_correlation,
        "activation_r_all": r_all,
        "activation_rms_ms": s.activation_rms_ms,
        "origin_mm": s.origin_distance_mm,
        "origin_node_mm": origin_node,
        "activated_truth": s.activated_truth,
        "activated_both": s.activated_both,
        "mean_pred_voltage": float(np.nanmean(guess[predicted])),
        "mean_true_voltage": float(truth[predicted].mean()),
        "alignment_warnings": list(alignment.get("warnings", [])),
        "common_window": common,
        "store_attrs": {
            k: store.attrs.get(k)
            for k in (
                "simulator",
                "version",
                "seed",
                "fem",
                "particles",
                "dp_mm",
                "simulation_wall_s",
                "wall_s",
            )
            if k in store.attrs
        },
        "goal_ratio_met": bool(s.mae <= 0.5 * s.mae_mean),
        "goal_r_met": bool(
            np.isfinite(s.activation_correlation) and s.activation_correlation >= 0.8
        ),
    }


def _earliest(voltage: np.ndarray, act: np.ndarray) -> int | None:
    """The earliest-activated node (a node above threshold in frame 0: the stimulus, first)."""
    stimulated = np.flatnonzero(voltage[0] >= 0.5)
    if len(stimulated):
        return int(stimulated[np.argmax(voltage[0, stimulated])])
    return int(np.nanargmin(act)) if np.isfinite(act).any() else None


def _f(v: Any, digits: int = 3) -> str:
    return "—" if v is None or not np.isfinite(v) else f"{v:.{digits}f}"


def _finite_mean(values: list[Any]) -> float | None:
    """The mean of the finite values (None where there are none)."""
    finite = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(finite)) if finite else None


def table(rows: list[dict[str, Any]]) -> str:
    head = (
        "| case | nodes | MAE | mean predictor | ratio | MAE, wave frames | mean pred., wave "
        "| activation r (beat) | activation r (run) | origin mm | origin node mm "
        "| MAE, align none |"
    )
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        lines.append(
            f"| {r['label']} | {r['nodes']} | {_f(r['mae'])} | {_f(r['mae_mean'])} | "
            f"{_f(r['ratio'], 2)} | {_f(r['mae_wave'])} | {_f(r['mae_mean_wave'])} | "
            f"{_f(r['activation_r_beat'], 2)} | {_f(r['activation_r_all'], 2)} | "
            f"{_f(r['origin_mm'], 1)} | {_f(r['origin_node_mm'], 1)} | "
            f"{_f(r.get('mae_align_none'))} |"
        )
    return "\n".join(lines)


def common_table(rows: list[dict[str, Any]]) -> str:
    until = rows[0]["common_window"]["until_ms"] if rows else COMMON_MS
    lines = [
        f"| case (frames ≤ {until:g} ms) | duration ms | MAE | mean predictor | ratio | MAE, wave "
        "frames | activation r (beat) | origin mm |",
        "|" + "---|" * 8,
    ]
    for r in rows:
        c = r["common_window"]
        lines.append(
            f"| {r['label']} | {r['duration_ms']:g} | {_f(c['mae'])} | {_f(c['mae_mean'])} | "
            f"{_f(c['ratio'], 2)} | {_f(c['mae_wave'])} | {_f(c['activation_r_beat'], 2)} | "
            f"{_f(c['origin_mm'], 1)} |"
        )
    return "\n".join(lines)


def motion_table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| case | peak displacement mm | largest mean displacement mm | largest mean frame step mm "
        "| centroid drift mm | mean true voltage | mean predicted voltage |",
        "|" + "---|" * 7,
    ]
    for r in rows:
        lines.append(
            f"| {r['label']} | {r['peak_displacement_mm']:.1f} "
            f"| {r['mean_displacement_max_mm']:.1f} "
            f"| {r['frame_step_max_mm']:.2f} | {r['centroid_drift_max_mm']:.1f} "
            f"| {r['mean_true_voltage']:.3f} | {r['mean_pred_voltage']:.3f} |"
        )
    return "\n".join(lines)


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for group in ("paper", "more", "fem", "sph"):
        chosen = [
            r for r in rows if (r["simulator"] == "fem" if group == "fem" else r["group"] == group)
        ]
        if not chosen:
            continue

        def mean(k: str, chosen: list[dict[str, Any]] = chosen) -> float:
            return float(np.nanmean([np.nan if r[k] is None else r[k] for r in chosen]))

        out[group] = {
            "n": len(chosen),
            **{
                k: mean(k)
                for k in (
                    "mae",
                    "mae_mean",
                    "ratio",
                    "mae_wave",
                    "activation_r_beat",
                    "activation_r_all",
                    "origin_mm",
                    "origin_node_mm",
                    "peak_displacement_mm",
                    "frame_step_max_mm",
                    "centroid_drift_max_mm",
                )
            },
            "common_window": {
                k: float(
                    np.nanmean(
                        [
                            np.nan if r["common_window"][k] is None else r["common_window"][k]
                            for r in chosen
                        ]
                    )
                )
                for k in ("mae", "mae_mean", "ratio", "mae_wave", "activation_r_beat", "origin_mm")
            },
            "goal_ratio_met": sum(r["goal_ratio_met"] for r in chosen),
            "goal_r_met": sum(r["goal_r_met"] for r in chosen),
        }
    if "fem" in out and "sph" in out:
        out["fem_over_sph_mae"] = out["fem"]["mae"] / out["sph"]["mae"]
        out["fem_over_sph_mae_common_window"] = (
            out["fem"]["common_window"]["mae"] / out["sph"]["common_window"]["mae"]
        )
    return out


def figures(rows: list[dict[str, Any]], figure: Path) -> list[str]:
    """Truth | prediction | difference at a few frames: one FEM case (LV, very-low, heart 0)
    and one SPH case beside it. (The lit-surface renderer draws only fragments of the low,
    3 mm FEM heart, so the very-low one is drawn.)"""
    from mech2ep.analysis.prediction import render_activation_maps, render_prediction

    written = []
    by_name = {r["case"]: r for r in rows}
    fem = next((by_name[n] for n in ("LV-very-low-s0", "LV-low-s0") if n in by_name), None)
    sph = next((r for r in rows if r["simulator"] == "sph"), None)
    figure.parent.mkdir(parents=True, exist_ok=True)
    for row, suffix in ((fem, ""), (sph, "_sph")):
        if row is None:
            continue
        png = figure.with_name(f"{figure.stem}{suffix}{figure.suffix}")
        act = figure.with_name(f"{figure.stem}{suffix}_activation{figure.suffix}")
        if not png.exists():
            render_prediction(row["prediction"], png)
        if not act.exists():
            render_activation_maps(row["prediction"], act)
        written += [
            str(png.relative_to(REPO) if png.is_relative_to(REPO) else png),
            str(act.relative_to(REPO) if act.is_relative_to(REPO) else act),
        ]
    return written


def simulate_and_score(
    cases: list[Case], args: argparse.Namespace
) -> tuple[list[dict[str, Any]], list[Case], list[str], float]:
    """Simulate the missing stores (unless ``--no-simulate``), predict and score those that
    exist: (rows with their simulation wall time where simulated now, the cases scored, the
    names not simulated, the model's training mean)."""
    from mech2ep.nn.checkpoint import read_checkpoint

    root = Path(args.root)
    walls: dict[str, float] = {}
    if args.simulate:
        for case in cases:
            wall = simulate(case, root / "logs")
            if wall is not None:
                walls[case.name] = wall
    ready = [c for c in cases if store_path(c).exists()]
    missing = [c.name for c in cases if c not in ready]
    if missing:
        print(f"not simulated (skipped): {', '.join(missing)}", flush=True)
    mean_value = float(read_checkpoint(MODEL)["data"]["target_mean"])
    rows = [score(c, predict(c, root / "pred"), mean_value, args.common_ms) for c in ready]
    for r in rows:
        if r["case"] in walls:
            r["simulate_wall_s"] = walls[r["case"]]
    return rows, ready, missing, mean_value


def experiment_fem(args: argparse.Namespace) -> None:
    root = Path(args.root)
    cases = fem_cases(root, args.low_duration, args.more_duration) + sph_cases(root)
    rows, ready, missing, mean_value = simulate_and_score(cases, args)
    if args.evaluate:
        report = evaluate(ready, root / "eval")
        for r in rows:
            e = report.get(str(Path(r["store"]).resolve()))
            r["mae_align_none"] = None if e is None else e.get("mae")
            r["activation_r_align_none"] = None if e is None else e.get("activation_correlation")
    print(table(rows))
    print()
    print(common_table(rows))
    print()
    print(motion_table(rows))
    result = {
        "experiment": "fem",
        "issue": 33,
        "model": MODEL,
        "mean_predictor": mean_value,
        "rules": "FEM data never used for training or model choice; nothing tuned; "
        "prediction with `mech2ep predict` defaults (align auto)",
        "goal": "every FEM case MAE <= 0.5x its mean predictor and activation r >= 0.8",
        "missing": missing,
        "summary": summary(rows),
        "cases": rows,
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
        "date": time.strftime("%Y-%m-%d"),
    }
    if args.figure:
        result["figures"] = figures(rows, Path(args.figure))
    if args.json:
        write_result(result, args.json)


#: Scored over the common window (frames ≤ --common-ms), since the paper variant's heart-1 and
#: heart-2 stores are 500 ms long; the motion figures are over each whole run.
WINDOW_KEYS = ("mae", "mae_mean", "ratio", "mae_wave", "activation_r_beat", "origin_mm")
MOTION_KEYS = (
    "peak_displacement_mm", "mean_displacement_max_mm", "frame_step_max_mm",
    "centroid_drift_max_mm",
)  # fmt: skip


def factor_summary(rows: list[dict[str, Any]], variants: list[str]) -> dict[str, Any]:
    """Per variant (and the SPH reference): the case means over the common window, the motion,
    and the goals met there (ratio ≤ 0.5, activation r ≥ 0.8)."""
    out: dict[str, Any] = {}
    for group in [*variants, "sph"]:
        chosen = [r for r in rows if r["group"] == group]
        if not chosen:
            continue
        windows = [r["common_window"] for r in chosen]

        def mean(values: list[Any]) -> float:
            return float(np.nanmean([np.nan if v is None else v for v in values]))

        out[group] = {
            "n": len(chosen),
            **{k: mean([w[k] for w in windows]) for k in WINDOW_KEYS},
            **{k: mean([r[k] for r in chosen]) for k in MOTION_KEYS},
            "goal_ratio_met": sum(w["ratio"] is not None and w["ratio"] <= 0.5 for w in windows),
            "goal_r_met": sum(
                w["activation_r_beat"] is not None and w["activation_r_beat"] >= 0.8
                for w in windows
            ),
        }
    return out


def factor_table(summary: dict[str, Any]) -> str:
    lines = [
        "| variant (frames ≤ 500 ms) | cases | MAE | mean predictor | ratio | MAE, wave frames "
        "| activation r (beat) | origin mm | peak displacement mm | largest frame step mm "
        "| drift mm | ratio ≤ 0.5 | r ≥ 0.8 |",
        "|" + "---|" * 13,
    ]
    for name, v in summary.items():
        lines.append(
            f"| {name} | {v['n']} | {_f(v['mae'])} | {_f(v['mae_mean'])} | {_f(v['ratio'], 2)} "
            f"| {_f(v['mae_wave'])} | {_f(v['activation_r_beat'], 2)} | {_f(v['origin_mm'], 1)} "
            f"| {v['peak_displacement_mm']:.1f} | {v['frame_step_max_mm']:.2f} "
            f"| {v['centroid_drift_max_mm']:.1f} | {v['goal_ratio_met']}/{v['n']} "
            f"| {v['goal_r_met']}/{v['n']} |"
        )
    return "\n".join(lines)


def experiment_fem_factors(args: argparse.Namespace) -> None:
    """One factor at a time towards the SPH model, on the nine very-low FEM cases."""
    root = Path(args.root)
    variants = [v for v in args.variants.split(",") if v]
    unknown = [v for v in variants if v not in FACTORS]
    if unknown:
        sys.exit(f"--variants: unknown {', '.join(unknown)}; choose from {', '.join(FACTORS)}")
    cases = factor_cases(root, variants, args.more_duration) + sph_cases(root)
    rows, _, missing, mean_value = simulate_and_score(cases, args)
    summary_ = factor_summary(rows, variants)
    print(factor_table(summary_))
    result = {
        "experiment": "fem-factors",
        "issue": 33,
        "model": MODEL,
        "mean_predictor": mean_value,
        "variants": {v: FACTORS[v] for v in variants},
        "rules": "FEM data never used for training or model choice; nothing tuned; each variant "
        "changes one thing of the paper variant (or two, named); prediction with `mech2ep "
        "predict` defaults (align auto)",
        "missing": missing,
        "summary": summary_,
        "cases": rows,
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
        "date": time.strftime("%Y-%m-%d"),
    }
    if args.json:
        write_result(result, args.json)


def write_result(result: dict[str, Any], path: str | Path) -> None:
    """An experiment's result as JSON at ``path`` (numpy scalars as numbers), said once."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(result, indent=1, default=_nan_none) + "\n")
    print(f"wrote {path}")


def _nan_none(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(type(v))


EXPERIMENTS = ("fem", "fem-factors", "fem-gap", "fem-training", "shapes", "shapes-training", "lomo")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--experiment",
        choices=EXPERIMENTS,
        required=True,
        help="fem: SPH → FEM (issue 33 part 1); fem-factors: one factor at a time towards "
        "the SPH model on the very-low FEM cases; fem-gap: what the gap is made of "
        "(generalisation_fem_gap.py); fem-training: the SPH-only levers by their rule "
        "(generalisation_fem_training.py); shapes: non-heart shapes (part 3, "
        "generalisation_shapes.py); lomo: leave one ionic model out (part 2, "
        "generalisation_lomo.py)",
    )
    parser.add_argument(
        "--variants",
        default=",".join(FACTORS),
        help=f"fem-factors: which ({', '.join(FACTORS)})",
    )
    parser.add_argument(
        "--root",
        default=str(REPO / "runs" / "generalisation"),
        help="stores, predictions, logs and the evaluate report",
    )
    parser.add_argument(
        "--low-duration",
        type=float,
        default=DURATION_MS,
        help="duration of the low (3 mm) FEM cases, ms [800]",
    )
    parser.add_argument(
        "--more-duration",
        type=float,
        default=DURATION_MS,
        help="duration of the six further FEM cases (heart seeds 1, 2), ms [800]",
    )
    parser.add_argument(
        "--common-ms",
        type=float,
        default=COMMON_MS,
        help="also score every case over frames up to this time, ms [500]",
    )
    parser.add_argument(
        "--no-simulate",
        dest="simulate",
        action="store_false",
        help="score only the stores already there",
    )
    parser.add_argument(
        "--no-evaluate",
        dest="evaluate",
        action="store_false",
        help="skip the `mech2ep evaluate` cross-check (no alignment)",
    )
    parser.add_argument(
        "--json", default=None, help="default: docs/results/generalisation_<experiment>.json"
    )
    parser.add_argument(
        "--figure", default=str(REPO / "docs" / "figures" / "generalisation_fem.png")
    )
    parser.add_argument(
        "--shapes", default="teapot,ring,bent-tube", help="shapes: which shapes [all three]"
    )
    parser.add_argument("--protocols", default="S1,S1S2", help="shapes: which protocols")
    parser.add_argument(
        "--models",
        default=None,
        help="shapes-training, fem-training: the shipped model first, then the candidate, "
        "then the others [shapes-training: pretrained,runs/shapes-blob-1/best.pt,"
        "runs/shapes-hearts-1/best.pt; fem-training: generalisation_fem_training.MODELS]",
    )
    parser.add_argument(
        "--heart-test",
        default="data/cpu-test-v2,data/cpu-test-reentry-c",
        help="shapes-training, fem-training: held-out heart datasets (the four AP hearts "
        "are added)",
    )
    parser.add_argument(
        "--lomo-test",
        default=None,
        help="lomo: test datasets or stores, comma-separated [data/lomo-test, data/cpu-test-v2, "
        "data/cpu-test-reentry-c]",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="shapes: simulated ms of every run [each protocol's default: 2600 S1, 3900 S1S2]",
    )
    parser.add_argument(
        "--no-hearts",
        dest="hearts",
        action="store_false",
        help="shapes: leave out the held-out heart references",
    )
    parser.add_argument(
        "--figure-dir",
        default=str(REPO / "docs" / "figures"),
        help="shapes: where the figures and the teapot's videos go ('' for none)",
    )
    args = parser.parse_args(argv)
    if args.json is None:
        name = args.experiment.replace("-", "_")
        args.json = str(REPO / "docs" / "results" / f"generalisation_{name}.json")
    if args.experiment == "fem-factors":
        experiment_fem_factors(args)
    elif args.experiment == "fem-training":
        from generalisation_fem_training import experiment_fem_training

        experiment_fem_training(args)
    elif args.experiment == "fem-gap":
        from generalisation_fem_gap import experiment_fem_gap

        experiment_fem_gap(args)
    elif args.experiment == "shapes":
        from generalisation_shapes import experiment_shapes

        experiment_shapes(args)
    elif args.experiment == "shapes-training":
        from generalisation_shapes import experiment_shapes_training

        if args.models is None:
            args.models = "pretrained,runs/shapes-blob-1/best.pt,runs/shapes-hearts-1/best.pt"

        experiment_shapes_training(args)
    elif args.experiment == "lomo":
        from generalisation_lomo import experiment_lomo

        experiment_lomo(args)
    else:
        experiment_fem(args)


if __name__ == "__main__":
    main()

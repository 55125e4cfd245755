"""Issue 33 part 2: leave one ionic model out (run through ``benchmarks/generalisation.py
--experiment lomo``).

Three ``tiny`` networks trained from scratch with one budget (specs/train/lomo-*.yaml: 18
stores, 8 epochs x 2,000 samples, seed 3): without MS, without BOCF, and the reference on all
four models. Each is scored (``last.pt``, the rule of docs/generalisation.md section 2) by
``mech2ep evaluate --backend dense`` on the held-out test stores (templates 9-10): the
left-out run against the reference on the left-out model's stores, and every run on the AP
and FK stores (the control: models all three saw). Ratio = mean MAE ÷ the reference's on the
same stores, by protocol and overall; the mean predictor's MAE beside every MAE.

What carries over is read from the true voltage of every store, test and training: the
action-potential duration (APD50: the median over points of the first beat's time at or above
0.5), the mean voltage while excited (the plateau's height: the shape of the action
potential), the excited fraction of the tissue (wavelength against heart size) and the focal
conduction speed (mm/ms, from the activation map), by ionic model.

Nothing is tuned; test stores are never trained on. Resumable: evaluate reports are kept.
"""

from __future__ import annotations

import platform
from pathlib import Path
from typing import Any

import numpy as np

from generalisation import REPO, _f, _finite_mean, write_result
from generalisation_shapes import evaluate_rows, model_tag

#: The left-out ionic model → its run's scored weights.
LEFT_OUT = {"MS": "runs/lomo-no-ms/last.pt", "BOCF": "runs/lomo-no-bocf/last.pt"}
REFERENCE = "runs/lomo-all/last.pt"
#: The reference trained with another seed: the run-to-run spread of the same ratios.
REFERENCE_SEED4 = "runs/lomo-all-seed4/last.pt"
#: The reference's config: its training stores are described beside the test stores.
REFERENCE_CONFIG = REPO / "specs" / "train" / "lomo-all.yaml"
TEST = ("data/lomo-test", "data/cpu-test-v2", "data/cpu-test-reentry-c")
CONTROL_MODELS = ("AP", "FK")
PROTOCOLS = ("S1", "S1S2")
THRESHOLD = 0.5
#: The evaluate figures kept per test store.
ROW_KEYS = ("model", "protocol", "template", "mae", "mae_mean", "activation_correlation",
            "d_iso", "d_ratio", "xi_h")  # fmt: skip


def wave_descriptors(store: str, focal: bool) -> dict[str, float]:
    """APD50 (ms), plateau height, excited fraction and, for a focal run, the conduction
    speed (mm/ms) of a store's true voltage (see the module docstring)."""
    from mech2ep.data.store import open_store

    s = open_store(store)
    v = s.voltage().astype(np.float32)
    t = s.time.astype(np.float64)
    above = v >= THRESHOLD
    ever = above.any(axis=0)
    first_up = np.argmax(above, axis=0)
    # the first frame after the upstroke that is below threshold again
    down = (np.arange(v.shape[0])[:, None] >= first_up[None, :]) & ~above
    repolarised = down.any(axis=0) & ever
    apd = t[np.argmax(down, axis=0)[repolarised]] - t[first_up[repolarised]]
    cv = float("nan")
    if focal and ever.sum() > 10:
        # distance from the earliest point over the activation time, median over the points
        # activated after the first 10 % of the activation spread
        act = t[first_up[ever]]
        pos = s.reference("positions").astype(np.float64)[ever]
        dt = act - act.min()
        late = dt > np.quantile(dt, 0.1)
        cv = float(np.median(np.linalg.norm(pos[late] - pos[np.argmin(act)], axis=1) / dt[late]))
    return {
        "apd50_ms": float(np.median(apd)) if apd.size else float("nan"),
        "plateau": float(v[above].mean()) if above.any() else float("nan"),
        "excited_fraction": float(above.mean()),
        "cv_mm_per_ms": cv,
    }


def training_stores(config: Path) -> list[str]:
    """The training stores a run's config names."""
    import yaml

    return [str(d) for d in yaml.safe_load(config.read_text())["data"]]


def _ratio(rows: dict[str, dict[str, Any]], ref: dict[str, dict[str, Any]], keep: Any) -> Any:
    same = [s for s in rows if s in ref and keep(rows[s])]
    if not same:
        return None
    mae = float(np.mean([rows[s]["mae"] for s in same]))
    ref_mae = float(np.mean([ref[s]["mae"] for s in same]))
    return {
        "n": len(same),
        "mae": mae,
        "mae_mean_predictor": float(np.mean([rows[s]["mae_mean"] for s in same])),
        "reference_mae": ref_mae,
        "reference_mae_mean_predictor": float(np.mean([ref[s]["mae_mean"] for s in same])),
        "ratio": mae / ref_mae,
        "activation_r": float(np.nanmean([rows[s]["activation_correlation"] for s in same])),
        "reference_activation_r": float(
            np.nanmean([ref[s]["activation_correlation"] for s in same])
        ),
    }


def _by_protocol(rows: Any, ref: Any, models: tuple[str, ...]) -> dict[str, Any]:
    out = {
        p: _ratio(rows, ref, lambda r, p=p: r["model"] in models and r["protocol"] == p)
        for p in PROTOCOLS
    }
    out["all"] = _ratio(rows, ref, lambda r: r["model"] in models)
    return out


def weights(run_checkpoint: str) -> str:
    """``RUN/last.pt`` where the run is here, else its shipped copy in models/experiments/
    (``mech2ep model ship``: the same weights) as a fresh checkout has it."""
    if Path(run_checkpoint).exists():
        return run_checkpoint
    return str(REPO / "models" / "experiments" / f"{Path(run_checkpoint).parent.name}.pt")


def finished(checkpoint: str) -> bool:
    """Whether ``checkpoint`` exists and, for a run's ``last.pt``, the run has done every epoch
    of its config (a run still training has a ``last.pt`` of an earlier epoch)."""
    import yaml

    path = Path(checkpoint)
    if not path.exists():
        return False
    config, metrics = path.parent / "config.yaml", path.parent / "metrics.csv"
    if path.name != "last.pt" or not config.exists():
        return True
    epochs = int(yaml.safe_load(config.read_text())["epochs"])
    done = len(metrics.read_text().splitlines()) - 1 if metrics.exists() else 0
    return done >= epochs


def experiment_lomo(args: Any) -> None:
    """Score the three runs by the rule and describe the waves of every ionic model."""
    root = Path(args.root) / "eval-lomo"
    data = [d for d in (args.lomo_test or ",".join(TEST)).split(",") if d]
    reference = evaluate_rows(weights(REFERENCE), data, root)
    result: dict[str, Any] = {
        "experiment": "lomo",
        "issue": 33,
        "reference": REFERENCE,
        "test_data": data,
        "machine": platform.processor() or platform.machine(),
        "runs": {},
    }
    for left_out, model in LEFT_OUT.items():
        rows = evaluate_rows(weights(model), data, root)
        result["runs"][left_out] = {
            "model": model,
            "left_out": _by_protocol(rows, reference, (left_out,)),
            "control": _by_protocol(rows, reference, CONTROL_MODELS),
            "per_store": {
                s: {k: r.get(k) for k in ROW_KEYS} | {"reference_mae": reference[s]["mae"]}
                for s, r in rows.items()
                if s in reference
            },
        }
    for run in result["runs"].values():
        run["by_parameter"] = by_parameter(run["per_store"], run["model"])
    if finished(weights(REFERENCE_SEED4)):
        rows = evaluate_rows(weights(REFERENCE_SEED4), data, root)
        result["reference_seed4"] = {
            "model": REFERENCE_SEED4,
            **{m: _by_protocol(rows, reference, (m,)) for m in (*LEFT_OUT, *CONTROL_MODELS)},
        }
    result["waves"] = describe_waves(reference, args)
    print(lomo_table(result))
    write_result(result, args.json)


def by_parameter(per_store: dict[str, Any], model: str) -> dict[str, Any]:
    """Spearman's rank correlation, over the left-out model's test stores of each protocol,
    between each drawn Table 3 parameter and the store's MAE ratio (left-out run ÷ reference):
    which draws carry over. (S1-S2 draws fix D_iso; a correlation needs 4 stores.)"""
    from scipy.stats import spearmanr

    left_out = next(m for m, path in LEFT_OUT.items() if path == model)
    out: dict[str, Any] = {}
    for protocol in PROTOCOLS:
        pair = (left_out, protocol)
        rows = [r for r in per_store.values() if (r["model"], r["protocol"]) == pair]
        ratios = [r["mae"] / r["reference_mae"] for r in rows]
        out[protocol] = {"n": len(rows)}
        for name in ("d_iso", "d_ratio", "xi_h"):
            values = [r[name] for r in rows]
            if len(rows) >= 4 and len(set(values)) > 1:
                rho, p = spearmanr(values, ratios)
                out[protocol][name] = {"spearman": float(rho), "p": float(p)}
    return out


def describe_waves(test_rows: dict[str, dict[str, Any]], args: Any) -> dict[str, Any]:
    """The wave descriptors by ionic model and protocol over the test stores and the
    reference's training stores."""
    from mech2ep.analysis.evaluate import store_parameters
    from mech2ep.data.store import open_store

    stores: list[tuple[str, str, str, str]] = [
        ("test", r["model"], r["protocol"], s) for s, r in test_rows.items()
    ]
    for s in training_stores(REFERENCE_CONFIG):
        path = str((REPO / s).resolve())
        if Path(path).exists():
            info = store_parameters(open_store(path).attrs, path)
            stores.append(("train", info["model"], info["protocol"], path))
    table: dict[str, Any] = {}
    for split, model, protocol, path in stores:
        key = f"{model} {protocol}"
        table.setdefault(key, {"test": [], "train": []})[split].append(
            wave_descriptors(path, protocol == "S1")
        )
    return {
        key: {
            split: {
                name: _finite_mean([d[name] for d in ds])
                for name in ("apd50_ms", "plateau", "excited_fraction", "cv_mm_per_ms")
            }
            | {"n": len(ds)}
            for split, ds in groups.items()
        }
        for key, groups in sorted(table.items())
    }


def lomo_table(result: dict[str, Any]) -> str:
    lines = [
        "| left out | stores | protocol | n | MAE (mean predictor) | reference MAE (mean "
        "predictor) | ratio | activation r (reference) |",
        "|" + "---|" * 8,
    ]
    for left_out, run in result["runs"].items():
        for group in ("left_out", "control"):
            label = left_out if group == "left_out" else "+".join(CONTROL_MODELS)
            for p, r in run[group].items():
                if r is None:
                    continue
                lines.append(
                    f"| {left_out} | {label} | {p} | {r['n']} | {r['mae']:.3f} "
                    f"({r['mae_mean_predictor']:.3f}) | {r['reference_mae']:.3f} "
                    f"({r['reference_mae_mean_predictor']:.3f}) | {r['ratio']:.2f} "
                    f"| {_f(r['activation_r'], 2)} ({_f(r['reference_activation_r'], 2)}) |"
                )
    spread = result.get("reference_seed4")
    if spread:
        lines += ["", "| reference seed 4 ÷ seed 3 | " + " | ".join(PROTOCOLS) + " | all |"]
        lines.append("|" + "---|" * (2 + len(PROTOCOLS)))
        for m in (*LEFT_OUT, *CONTROL_MODELS):
            cells = [_f(spread[m][p]["ratio"] if spread[m][p] else None, 2)
                     for p in (*PROTOCOLS, "all")]  # fmt: skip
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| ionic model, protocol | split (n) | APD50 ms | plateau | excited fraction "
        "| speed mm/ms |",
        "|" + "---|" * 6,
    ]
    for key, groups in result["waves"].items():
        for split, d in groups.items():
            if d["n"]:
                lines.append(
                    f"| {key} | {split} ({d['n']}) | {_f(d['apd50_ms'], 0)} "
                    f"| {_f(d['plateau'], 2)} | {_f(d['excited_fraction'], 2)} "
                    f"| {_f(d['cv_mm_per_ms'], 2)} |"
                )
    return "\n".join(lines)


__all__ = ["experiment_lomo", "model_tag", "wave_descriptors"]

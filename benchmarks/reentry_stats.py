"""Reentry statistics in hearts (issue 14.3): for each ionic model, ``n`` draws of Table 3's
S1–S2 space at one spacing, electrophysiology only, built as a dataset (the same path as
``mech2ep dataset build``, so failures and restarts are what a user's build would see).

Per model and variant (``raw``: the paper's diffusivities; ``calibrated``: scaled so that plane
waves at this dp match the continuum speed, ``electrophysiology.calibrate_cv``; ``default``: as
the dataset spec's defaults choose per model, with its 40 mm S2 sites) it reports the
fraction of draws alive at the end, restarts per success, wall time per simulation, and the
dynamics' complexity from the scroll-wave filaments of every saved frame after the S2
(:func:`mech2ep.analysis.filaments.filaments`): a simulation is *macro-reentry* when its median
filament count over the last half of the run is 1–3, *breakup* when it is 4 or more.

    python benchmarks/reentry_stats.py --out data/reentry-stats [--models AP FK MS BOCF]
        [--variants raw calibrated] [--n 20] [--seed 40] [--dp 3] [--workers 2]
        [--json docs/results/reentry_stats.json]

Datasets are resumable: a rerun with the same arguments only simulates what is missing.
"""

from __future__ import annotations

import argparse
import json
import re
import time
from pathlib import Path
from typing import Any

import numpy as np

from mech2ep.analysis.filaments import filaments
from mech2ep.data.build import build_dataset, read_manifest
from mech2ep.data.spec import LEGACY_S2_RADIUS, parse_spec
from mech2ep.data.store import open_store

BREAKUP_FILAMENTS = 4  #: median filaments over the run's second half at which it counts as breakup


def spec_for(model: str, variant: str, n: int, dp: float, s2_radius: float | None = None) -> Any:
    """The S1–S2, EP-only dataset spec of one model and variant (``s2_radius`` mm: the S2
    sites' radius; None: the legacy 20 mm for ``raw`` and ``calibrated``, the registry's 40 mm
    for ``default``).

    ``raw`` and ``calibrated`` fix ``calibrate_cv`` and keep the spec's legacy settings, so
    their datasets (built before the spec named calibrated models) rerun and extend as built;
    ``default`` takes the spec's defaults (``mech2ep.registry.calibration_table(dp)``,
    ``S2_RADIUS_MM``) unless ``s2_radius`` is given.
    """
    fixed: dict[str, Any] = {"electrophysiology.max_restarts": 3}
    ep: dict[str, Any] = {"models": [model], "protocols": ["S1S2"]}
    if variant == "default":
        if s2_radius is not None:
            ep["s2_radius"] = s2_radius
    else:
        ep.update(calibrate_cv={}, s2_radius=LEGACY_S2_RADIUS)
        fixed["electrophysiology.calibrate_cv"] = variant == "calibrated"
        if s2_radius is not None:
            fixed["electrophysiology.s2_radius"] = s2_radius
    return parse_spec(
        {
            "n": n,
            "scar": False,
            "dp": dp,
            "dt_save": [13.0, 32.0],
            "duration": {"S1": 2600.0, "S1S2": 3900.0},
            "geometry": {"templates": list(range(1, 11))},
            "electrophysiology": ep,
            "mechanics": {"enabled": False},
            "fixed": fixed,
        },
        source=f"{model}-{variant}",
    )


def complexity(store_path: Path) -> dict[str, Any]:
    """Filament counts over a complete store's frames: median and max over the second half."""
    store = open_store(store_path)
    voltage = store.voltage().astype(np.float64)
    time_ms = store.time
    dt_save = float(time_ms[1] - time_ms[0])
    frames, count, _ = filaments(store.reference("positions"), voltage, dt_save)
    late = frames >= len(time_ms) // 2
    excited = (voltage[len(time_ms) // 2 :] > 0.5).mean(axis=1)
    median = float(np.median(count[late])) if late.any() else float("nan")
    return {
        "filaments_median_late": median,
        "filaments_max": int(count.max()) if len(count) else 0,
        "excited_fraction_late": round(float(excited.mean()), 3),
        "kind": "breakup" if median >= BREAKUP_FILAMENTS else "macro" if median >= 1 else "none",
    }


def attempts(row: dict[str, Any]) -> int:
    """Attempts a row took: restarts + 1 when complete, the count in the error when failed."""
    if row.get("status") == "complete":
        return int(row.get("restarts") or 0) + 1
    found = re.search(r"in (\d+) attempts", row.get("error") or "")
    return int(found.group(1)) if found else 1


def summarise(model: str, variant: str, folder: Path) -> dict[str, Any]:
    """One table row from a built dataset's manifest and stores."""
    sims = []
    for row in read_manifest(folder):
        p = row.get("parameters", {})
        sim = {
            "index": row["index"],
            "status": row["status"],
            "attempts": attempts(row),
            "wall_s": row.get("wall_s"),
            "template": p.get("geometry.template"),
            "d_iso": p.get("electrophysiology.d_iso"),
            "d_ratio": p.get("electrophysiology.d_ratio"),
            "error": row.get("error"),
        }
        if row["status"] == "complete":
            sim.update(complexity(folder / row["store"]))
        sims.append(sim)
    alive = [s for s in sims if s["status"] == "complete"]
    walls = [s["wall_s"] for s in sims if s["wall_s"] is not None]
    return {
        "model": model,
        "variant": variant,
        "n": len(sims),
        "alive": len(alive),
        "alive_fraction": len(alive) / len(sims) if sims else float("nan"),
        "restarts_per_success": float(np.mean([s["attempts"] - 1 for s in alive]))
        if alive
        else None,
        "wall_s_median": float(np.median(walls)) if walls else None,
        "macro": sum(s.get("kind") == "macro" for s in alive),
        "breakup": sum(s.get("kind") == "breakup" for s in alive),
        "filaments_median": float(np.median([s["filaments_median_late"] for s in alive]))
        if alive
        else None,
        "simulations": sims,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="folder of the datasets")
    parser.add_argument("--models", nargs="+", default=["AP", "FK", "MS", "BOCF"])
    parser.add_argument(
        "--variants",
        nargs="+",
        default=["raw", "calibrated"],
        choices=["raw", "calibrated", "default"],
    )
    parser.add_argument("--n", type=int, default=20)
    parser.add_argument("--seed", type=int, default=40)
    parser.add_argument("--dp", type=float, default=3.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--s2-radius", type=float, default=None, help="S2 site radius, mm")
    parser.add_argument("--json", type=Path, default=Path("docs/results/reentry_stats.json"))
    args = parser.parse_args()

    # rows of earlier runs (other models, variants or S2 radii) are kept in the JSON
    old = json.loads(args.json.read_text())["rows"] if args.json.exists() else []
    rows: list[dict[str, Any]] = []
    header = f"{'model':5} {'variant':10} {'alive':>7} {'restarts':>8} {'wall s':>7} "
    print(header + f"{'macro':>5} {'breakup':>7} {'fil.':>5} {'build s':>7}", flush=True)
    for model in args.models:
        for variant in args.variants:
            radius = "" if args.s2_radius is None else f"-s2r{args.s2_radius:g}"
            folder = args.out / f"{model}-{variant}{radius}"
            started = time.perf_counter()
            build_dataset(
                spec_for(model, variant, args.n, args.dp, args.s2_radius),
                folder,
                seed=args.seed,
                workers=args.workers,
            )
            row = summarise(model, variant, folder)
            row["build_wall_s"] = round(time.perf_counter() - started, 1)
            row["s2_radius"] = args.s2_radius
            rows.append(row)
            rps = row["restarts_per_success"]
            print(
                f"{model:5} {variant:10} {row['alive']:>3}/{row['n']:<3} "
                f"{'—' if rps is None else f'{rps:.2f}':>8} {row['wall_s_median'] or 0:7.1f} "
                f"{row['macro']:5} {row['breakup']:7} "
                f"{row['filaments_median'] if row['filaments_median'] is not None else '—':>5} "
                f"{row['build_wall_s']:7.0f}",
                flush=True,
            )
            args.json.parent.mkdir(parents=True, exist_ok=True)
            done = {(r["model"], r["variant"], r.get("s2_radius")) for r in rows}
            kept = [r for r in old if (r["model"], r["variant"], r.get("s2_radius")) not in done]
            text = json.dumps({"args": _args(args), "rows": kept + rows}, indent=1)
            args.json.write_text(text + "\n")


def _args(args: argparse.Namespace) -> dict[str, Any]:
    return {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()}


if __name__ == "__main__":
    main()

"""Build the shipped table of speed-calibration factors (issue 14.3) and check it between nodes.

For each model and spacing, the factor s(D) (mech2ep.sim.calibration) is searched at ``--nodes``
log-spaced diffusivities over [--d-min, --d-max] mm²/ms (Table 3: D_iso 0.1–0.4 and
D_iso × D_ratio up to 1.6). Then, at the geometric midpoint of each pair of neighbouring nodes,
a slab runs with the *interpolated* factor and its plane-wave speed is compared with the 1-D
cable's: the check that interpolation in (log D, log s) keeps the calibration's accuracy.

Rows are merged into the existing table, so spacings can be added one run at a time:

    python benchmarks/calibration_table.py --dps 3 --workers 2
    python benchmarks/calibration_table.py --dps 2 --models AP MS --workers 2

Writes src/mech2ep/sim/calibration_table.json (package data) and prints a table and JSON of the
midpoint checks (also saved to docs/results/calibration_table_check.json).
"""

from __future__ import annotations

import argparse
import copy
import itertools
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from mech2ep._atomic import atomic_path
from mech2ep.sim import calibration
from mech2ep.sim.conduction import cable_speed

ROOT = Path(__file__).resolve().parents[1]
CHECK_PATH = ROOT / "docs" / "results" / "calibration_table_check.json"


def _search(job: tuple[str, float, float]) -> tuple[str, float, float, float, float]:
    model, dp, d = job
    start = time.perf_counter()
    factor = calibration.searched_factor(model, dp, d)
    return model, dp, d, factor, time.perf_counter() - start


def _check(job: tuple[str, float, float, float]) -> dict[str, Any]:
    model, dp, d, factor = job
    start = time.perf_counter()
    speed = calibration._slab_speed(model, dp, d * factor)
    target = cable_speed(model, d)
    return {
        "model": model, "dp": dp, "D": d, "factor": factor, "speed": speed, "target": target,
        "error": speed / target - 1, "wall_s": time.perf_counter() - start,
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--models", nargs="+", default=["AP", "FK", "MS", "BOCF"])
    parser.add_argument("--dps", nargs="+", type=float, default=[3.0])
    parser.add_argument("--nodes", type=int, default=9)
    parser.add_argument("--d-min", type=float, default=0.1)
    parser.add_argument("--d-max", type=float, default=1.6)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--no-check", action="store_true", help="skip the midpoint runs")
    args = parser.parse_args()

    nodes = [float(d) for d in np.geomspace(args.d_min, args.d_max, args.nodes).round(6)]
    jobs = [(m.upper(), dp, d) for m in args.models for dp in args.dps for d in nodes]
    started = time.perf_counter()
    found: dict[tuple[str, float], dict[float, float]] = {}
    with ProcessPoolExecutor(args.workers) as pool:
        for model, dp, d, factor, wall in pool.map(_search, jobs):
            found.setdefault((model, dp), {})[d] = factor
            print(f"{model:5s} dp {dp:g}  D {d:.4f}  s {factor:.4f}  ({wall:.0f} s)", flush=True)

    rows = {key: (sorted(row), [row[d] for d in sorted(row)]) for key, row in found.items()}
    table = copy.deepcopy(calibration._table()) or {"factors": {}}  # _table() is cached
    table["version"] = calibration.CACHE_VERSION
    table["built_by"] = "python benchmarks/calibration_table.py"
    table["tolerance"] = calibration.SPEED_TOLERANCE
    for (model, dp), (ds, ss) in rows.items():
        table["factors"].setdefault(model, {})[f"{dp:g}"] = {"D": ds, "s": ss}
    with atomic_path(calibration.TABLE_PATH) as temp:
        temp.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    print(f"wrote {calibration.TABLE_PATH} ({time.perf_counter() - started:.0f} s)")
    if args.no_check:
        return

    checks = [
        (model, dp, mid, calibration.interpolated_factor(ds, ss, mid))
        for (model, dp), (ds, ss) in rows.items()
        for mid in (math.sqrt(lo * hi) for lo, hi in itertools.pairwise(ds))
    ]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(_check, checks))
    print("\n| model | dp mm | D mm²/ms | interpolated s | speed mm/ms | cable mm/ms | error |")
    print("|---|---|---|---|---|---|---|")
    for r in results:
        print(f"| {r['model']} | {r['dp']:g} | {r['D']:.4f} | {r['factor']:.4f} | "
              f"{r['speed']:.4f} | {r['target']:.4f} | {r['error']:+.2%} |")  # fmt: skip
    previous = json.loads(CHECK_PATH.read_text()) if CHECK_PATH.exists() else []
    keep = [r for r in previous if (r["model"], r["dp"]) not in found]
    with atomic_path(CHECK_PATH) as temp:
        temp.write_text(json.dumps(keep + results, indent=1) + "\n")
    worst = max(abs(r["error"]) for r in results)
    print(json.dumps({"midpoints": len(results), "max_abs_error": worst}))


if __name__ == "__main__":
    main()

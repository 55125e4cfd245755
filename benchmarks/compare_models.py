"""Two or more models scored on the same test stores, side by side, as a Markdown table.

    mech2ep evaluate --model cpu-tiny-2 --data data/cpu-test-v2 ... --out runs/eval-tiny-2
    mech2ep evaluate --model runs/cpu-tiny-3/best.pt --data ... --out runs/eval-tiny-3
    python benchmarks/compare_models.py cpu-tiny-2=runs/eval-tiny-2 cpu-tiny-3=runs/eval-tiny-3 \
        [--json comparison.json]

Reads each report's ``metrics.json`` (``mech2ep evaluate``), matches simulations by store
path, and prints one row per simulation (ionic model, protocol, scar): every model's MAE with
its mean predictor's MAE and their ratio, the last model's MAE over wave frames, and each
model's activation-map correlation and focal-origin distance; then the means over focal,
reentrant and all simulations. A simulation missing from one report is refused.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any


def read_rows(report: Path) -> dict[str, dict[str, Any]]:
    """Rows of a report's metrics.json by store path."""
    data = json.loads((report / "metrics.json").read_text())
    return {str(row["store"]): row for row in data["simulations"]}


def _f(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.{digits}f}"


def _label(row: dict[str, Any]) -> tuple[str, str, str]:
    protocol = "S1–S2" if row["protocol"] == "S1S2" else "S1"
    return str(row["model"]), protocol, "yes" if row["scar"] else "no"


def _mean(values: list[float]) -> float:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return sum(finite) / len(finite) if finite else float("nan")


def compare(reports: dict[str, Path]) -> dict[str, Any]:
    """Matched rows and group means of every named report."""
    by_name = {name: read_rows(path) for name, path in reports.items()}
    stores = sorted(next(iter(by_name.values())))
    for name, rows in by_name.items():
        if sorted(rows) != stores:
            raise SystemExit(f"{reports[name]}: scores other simulations than the first report")
    simulations = []
    for store in stores:
        first = next(iter(by_name.values()))[store]
        entry = {"store": store, "label": _label(first), "template": first.get("template")}
        for name, rows in by_name.items():
            row = rows[store]
            entry[name] = {
                k: row.get(k)
                for k in (
                    "mae",
                    "mae_mean",
                    "mae_wave",
                    "mae_mean_wave",
                    "activation_correlation",
                    "origin_distance_mm",
                )
            }
        simulations.append(entry)
    simulations.sort(key=lambda e: (e["label"][1], e["label"][0], e["label"][2], e["store"]))
    groups: dict[str, dict[str, dict[str, float]]] = {}
    for group, keep in (
        ("focal", lambda e: e["label"][1] == "S1"),
        ("reentrant", lambda e: e["label"][1] != "S1"),
        ("all", lambda e: True),
    ):
        chosen = [e for e in simulations if keep(e)]
        groups[group] = {
            name: {
                "n": len(chosen),
                "mae": _mean([e[name]["mae"] for e in chosen]),
                "mae_mean": _mean([e[name]["mae_mean"] for e in chosen]),
            }
            for name in reports
        }
    return {"reports": {k: str(v) for k, v in reports.items()}, "simulations": simulations,
            "groups": groups}  # fmt: skip


def markdown(result: dict[str, Any]) -> str:
    names = list(result["reports"])
    last = names[-1]
    head = ["model", "protocol", "scar", "template"]
    head += [f"{n} MAE (mean pred., ratio)" for n in names]
    head += [f"{last}, wave frames (mean pred.)"]
    head += ["activation r: " + " / ".join(names), "origin mm: " + " / ".join(names)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in result["simulations"]:
        cells = [*e["label"], str(e["template"])]
        for n in names:
            s = e[n]
            ratio = s["mae"] / s["mae_mean"] if s["mae_mean"] else float("nan")
            cells.append(f"{_f(s['mae'])} ({_f(s['mae_mean'])}, {_f(ratio, 2)})")
        s = e[last]
        cells.append(f"{_f(s['mae_wave'])} ({_f(s['mae_mean_wave'])})")
        cells.append(" / ".join(_f(e[n]["activation_correlation"], 2) for n in names))
        cells.append(" / ".join(_f(e[n]["origin_distance_mm"], 1) for n in names))
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    for group, per in result["groups"].items():
        parts = []
        for n in names:
            g = per[n]
            ratio = g["mae"] / g["mae_mean"] if g["mae_mean"] else float("nan")
            parts.append(f"{n} {_f(g['mae'])} against {_f(g['mae_mean'])} ({_f(ratio, 2)})")
        lines.append(f"- {group} ({per[names[0]]['n']} simulations): " + "; ".join(parts))
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("reports", nargs="+", help="NAME=REPORT_DIR (mech2ep evaluate --out)")
    parser.add_argument("--json", type=Path, help="also write the comparison here")
    args = parser.parse_args()
    reports = {}
    for item in args.reports:
        name, sep, path = item.partition("=")
        if not sep:
            raise SystemExit(f"{item}: give NAME=REPORT_DIR")
        reports[name] = Path(path)
    result = compare(reports)
    print(markdown(result))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()

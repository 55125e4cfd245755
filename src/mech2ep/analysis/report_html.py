"""``REPORT/index.html``: the evaluation as one static page, opened without a server or the
internet (no external resources; figures and the viewer's data are files beside it, the 3-D
viewer and the three.js it draws with are inline: :mod:`mech2ep.analysis.viewer`).

Every MAE stands beside the mean predictor's and their ratio, with the paper's "accuracy"
(1 − MAE); activation agreement per beat (:mod:`mech2ep.analysis.metrics`).
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mech2ep import __version__
from mech2ep._atomic import atomic_path
from mech2ep.analysis.viewer import viewer_section

STYLE = """
body { font-family: sans-serif; margin: 2em; max-width: 80em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f2f2f2; } td.text, th.text { text-align: left; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.5em 0; }
video { max-width: 100%; display: block; margin: 0.5em 0 1.5em; }
p.note { color: #555; font-size: 0.9em; }
"""

#: Columns of the summary tables: (key, heading, digits).
SUMMARY = (
    ("n", "n", 0),
    ("mae", "MAE", 3),
    ("mae_mean", "mean predictor", 3),
    ("ratio_to_mean", "ratio", 2),
    ("accuracy", "accuracy (1 − MAE)", 3),
    ("mae_wave", "MAE, wave frames", 3),
    ("mae_mean_wave", "mean pred., wave frames", 3),
    ("activation_correlation", "activation r", 2),
    ("activation_rms_ms", "activation RMS ms", 0),
    ("origin_distance_mm", "origin mm", 1),
)
#: Columns added for a model that predicts an uncertainty (mech2ep.analysis.calibration).
UNCERTAINTY = (
    ("std_coverage_90", "90 % interval coverage", 3),
    ("std_frame_spearman", "ρ(σ, frame MAE)", 2),
    ("std_mean_std", "mean σ", 3),
)
#: Extra columns of the per-simulation table.
PER_SIMULATION = (
    ("template", "template", 0),
    ("dt_save", "Δt_save ms", 1),
    ("frames", "frames", 0),
    ("wave_frames", "wave frames", 0),
    ("beats", "beats", 0),
    ("regions_truth", "excited regions, truth", 1),
    ("regions_pred", "excited regions, predicted", 1),
    ("temporal_ratio", "frame-to-frame change / truth's", 2),
    ("filaments_truth", "filaments, truth", 1),
    ("filaments_pred", "filaments, predicted", 1),
)


def _cell(value: Any, digits: int) -> str:
    if value is None or (isinstance(value, float) and value != value):
        return "<td>—</td>"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return f'<td class="text">{html.escape(str(value))}</td>'
    return f"<td>{value:.{digits}f}</td>"


def _table(rows: Sequence[dict[str, Any]], text: Sequence[str], numeric: Sequence[Any]) -> str:
    head = "".join(f'<th class="text">{html.escape(t)}</th>' for t in text)
    head += "".join(f"<th>{html.escape(h)}</th>" for _, h, _ in numeric)
    body = []
    for row in rows:
        cells = "".join(_cell(row.get(t, ""), 0) for t in text)
        cells += "".join(_cell(row.get(k), d) for k, _, d in numeric)
        body.append(f"<tr>{cells}</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def _with_accuracy(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for row in rows:
        mae, base = row.get("mae"), row.get("mae_mean")
        extra: dict[str, Any] = {"accuracy": None if mae is None else 1.0 - mae}
        if "ratio_to_mean" not in row:
            extra["ratio_to_mean"] = mae / base if mae is not None and base else None
        out.append({**row, **extra})
    return out


def _simulation_figures(simulations: Sequence[dict[str, Any]]) -> str:
    """Each drawn simulation's pictures: truth | prediction | |difference| on the lit heart,
    the first beat's activation maps and the video of truth beside prediction."""
    shown = [r for r in simulations if r.get("figure")]
    if not shown:
        return ""
    parts = [
        "<h2>Truth, prediction and error on the heart</h2>",
        "<p class='note'>Per simulation, at a few predicted frames: the deformed heart as a lit "
        "surface from −y and +y and cut along its long axis (the half y ≥ y₀ seen from −y), "
        "coloured by the true and predicted voltage and their absolute difference; below, the "
        "MAE of every frame. Then the activation maps of the first scored beat (each particle's "
        "upstroke through 0.5, ms, over the predicted frames; grey: never activated; ring: "
        "the focal origin) on the reference heart, and a video of truth beside prediction at up "
        "to 60 predicted frames.</p>",
    ]
    for row in shown:
        label = html.escape(str(row["simulation"]))
        number = str(row["figure"]).removesuffix("_voltage.png")  # simNNN
        parts.append(f"<h3>{html.escape(number)}: {label}</h3>")
        for key, what in (("figure", "voltage"), ("activation_figure", "activation maps")):
            if row.get(key):
                name = html.escape(str(row[key]))
                parts.append(f"<img src='{name}' alt='{label}: {what}'>")
        if row.get("video"):
            name = html.escape(str(row["video"]))
            parts.append(f"<video controls loop preload='metadata' src='{name}'></video>")
    return "\n".join(parts)


def write_index(
    summary: dict[str, Any],
    folder: str | Path,
    figures: Sequence[Path],
    context: dict[str, Any] | None = None,
) -> Path:
    """Write ``folder/index.html`` from a report's summary (``metrics.json``'s content)."""
    folder = Path(folder)
    context = context or {}
    simulations = _with_accuracy(summary["simulations"])
    for row in simulations:
        row["simulation"] = Path(str(row.get("store", ""))).name
    by = summary["by"]
    columns: tuple[tuple[str, str, int], ...] = SUMMARY
    if any(r.get("std_coverage_90") is not None for r in simulations):
        columns = SUMMARY + UNCERTAINTY
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        "<title>mech2ep evaluation</title>",
        f"<style>{STYLE}</style></head><body>",
        "<h1>Electrical waves predicted from motion: evaluation</h1>",
        "<p>",
        "<br>".join(
            f"<b>{html.escape(str(k))}</b>: {html.escape(str(v))}" for k, v in context.items()
        ),
        f"<br><b>simulations</b>: {len(simulations)}; mech2ep {html.escape(__version__)}</p>",
        "<p class='note'>MAE of the normalised voltage over every predicted frame and point "
        "(the paper's figure), beside the MAE of predicting the training data's mean voltage "
        "everywhere (the mean predictor). Wave frames: frames with at least 5 % of the tissue "
        "above 0.5. Activation maps are compared per beat (first upstroke through 0.5 in "
        "each beat of the truth); origin: distance between the focal origins.</p>",
        "<h2>By ionic model, protocol and scar</h2>",
        _table(_with_accuracy(by["model+protocol+scar"]), ("model", "protocol", "scar"), columns),
        "<h2>All simulations together</h2>",
        _table(_with_accuracy(by["all"]), (), columns),
        viewer_section(
            [
                (
                    str(r["viewer"]),
                    f"{r['simulation']}: {r.get('model', '?')} {r.get('protocol', '?')}",
                )
                for r in simulations
                if r.get("viewer")
            ]
        ),
        "<h2>Figures</h2>",
        *(f"<img src='{html.escape(p.name)}' alt='{html.escape(p.stem)}'>" for p in figures),
        _simulation_figures(simulations),
        "<h2>Every simulation</h2>",
        _table(
            simulations,
            ("simulation", "model", "protocol", "scar"),
            PER_SIMULATION + columns[1:],
        ),
        "</body></html>",
    ]
    path = folder / "index.html"
    with atomic_path(path) as temp:
        temp.write_text("\n".join(parts), encoding="utf-8")
    return path

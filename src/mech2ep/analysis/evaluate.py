"""Evaluate a model on simulation stores: scores per simulation and by category.

``evaluate(model, stores)`` predicts each store's voltage from its motion alone, scores it
(:func:`~mech2ep.analysis.metrics.score_simulation`, beside the mean predictor) and returns
one row per simulation with its Table 3 parameters; :func:`write_report` writes them as
``metrics.json`` (rows and the aggregates by model × protocol × scar), ``metrics.csv``, the
figures of :mod:`~mech2ep.analysis.report_figures` and ``index.html``
(:mod:`~mech2ep.analysis.report_html`).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.analysis.metrics import aggregate, score_simulation
from mech2ep.errors import Mech2epError

#: Table 3 parameters copied into each row: (row key, dotted key of the recorded config).
PARAMETERS = (
    ("model", "electrophysiology.model"),
    ("protocol", "electrophysiology.protocol"),
    ("d_iso", "electrophysiology.d_iso"),
    ("d_ratio", "electrophysiology.d_ratio"),
    ("xi_h", "electrophysiology.xi_h"),
    ("p_scar", "electrophysiology.p_scar"),
    ("material", "mechanics.material"),
    ("k_a", "mechanics.k_a"),
    ("k_t", "mechanics.k_t"),
    ("young", "mechanics.young"),
    ("dt_save", "dt_save"),
    ("template", "geometry.template"),
    ("dp", "geometry.dp"),
)


def store_parameters(attrs: dict[str, Any]) -> dict[str, Any]:
    """The Table 3 parameters of a store, from its recorded configuration."""
    from mech2ep.data.build import flatten

    config = flatten(attrs.get("config", {}))
    row: dict[str, Any] = {key: config.get(dotted) for key, dotted in PARAMETERS}
    row["scar"] = bool((row.get("p_scar") or 0) > 0)
    return row


def evaluate(
    model_path: str | Path,
    stores: Sequence[str | Path],
    mean_value: float,
    *,
    batch_size: int = 4,
    progress: Callable[[int, int], None] | None = None,
    viewer_folder: str | Path | None = None,
    viewer_count: int = 8,
    figure_folder: str | Path | None = None,
    figure_count: int = 4,
) -> list[dict[str, Any]]:
    """Score ``model_path`` on every store; one row per store (parameters and scores).

    ``mean_value``: the training data's mean voltage (the mean predictor's constant).
    ``progress(done, total)`` after each store. With ``viewer_folder``, the first
    ``viewer_count`` stores' truth and prediction are written for the report's 3-D viewer
    (``viewer_folder/viewer/simNNN.js``; the row's ``viewer`` names it). With
    ``figure_folder``, the first ``figure_count`` stores get a figure of truth | prediction |
    |difference| on the lit deformed heart at a few frames and the MAE per frame
    (``figure_folder/simNNN_voltage.png``; the row's ``figure`` names it).
    """
    from mech2ep.data.store import open_store
    from mech2ep.nn.checkpoint import load

    if not stores:
        raise Mech2epError("no simulation stores to evaluate")
    model = load(model_path)
    rows = []
    for done, path in enumerate(stores, start=1):
        store = open_store(path)
        truth = store.voltage().astype(np.float32)
        positions = store.positions()
        prediction = model.predict(positions, time=store.time, batch_size=batch_size)
        score = score_simulation(
            truth, prediction, store.time, store.reference("positions"), mean_value
        )
        row = {"store": str(path), **store_parameters(store.attrs), **score.as_dict()}
        if viewer_folder is not None and done <= viewer_count:
            name = f"sim{done:03d}"
            row["viewer"] = _write_viewer(
                viewer_folder, name, store, row, positions, truth, prediction
            )
        if figure_folder is not None and done <= figure_count:
            row["figure"] = _write_figure(
                figure_folder, f"sim{done:03d}", store, row, positions, truth, prediction
            )
        rows.append(row)
        if progress is not None:
            progress(done, len(stores))
    return rows


def _kind(row: dict[str, Any]) -> str:
    """ "MS S1S2, no scar": a row's ionic model, protocol and scar, for labels."""
    scar = "scar" if row.get("scar") else "no scar"
    return f"{row.get('model', '?')} {row.get('protocol', '?')}, {scar}"


def _write_viewer(
    folder: str | Path,
    name: str,
    store: Any,
    row: dict[str, Any],
    positions: NDArray[Any],
    truth: NDArray[Any],
    prediction: NDArray[Any],
) -> str:
    """The viewer's data of one evaluated store (its motion and voltages as already read)."""
    from mech2ep.analysis.frames import store_spacing
    from mech2ep.analysis.viewer import viewer_data, write_viewer_data

    label = f"{_kind(row)}: {row['store']}"
    data = viewer_data(
        positions, truth, prediction, store.time, label=label, spacing=store_spacing(store)
    )
    write_viewer_data(folder, name, data)
    return name


def _write_figure(
    folder: str | Path,
    name: str,
    store: Any,
    row: dict[str, Any],
    positions: NDArray[Any],
    truth: NDArray[Any],
    prediction: NDArray[Any],
) -> str:
    """The surface figure of one evaluated store (its motion and voltages as already read)."""
    from mech2ep.analysis.heart_render import mesh_for_store, render_comparison

    title = f"{name}: {_kind(row)} ({Path(str(row['store'])).name}), MAE {row['mae']:.3f}"
    path = Path(folder) / f"{name}_voltage.png"
    render_comparison(
        store.reference("positions"),
        positions,
        store.time,
        prediction,
        path,
        truth=truth,
        mesh=mesh_for_store(store),
        title=title,
    )
    return path.name


CATEGORIES = (("model", "protocol", "scar"), ("model",), ("protocol",), ("scar",), ())


def write_report(
    rows: list[dict[str, Any]], out: str | Path, context: dict[str, Any] | None = None
) -> Path:
    """``metrics.json`` (rows and aggregates), ``metrics.csv`` (one row per simulation), the
    figures and ``index.html``; ``context`` (e.g. model, data) heads the page."""
    from mech2ep.analysis.report_figures import write_figures
    from mech2ep.analysis.report_html import write_index

    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    summary = {
        "simulations": rows,
        "by": {"+".join(keys) or "all": aggregate(rows, keys) for keys in CATEGORIES},
    }
    (folder / "metrics.json").write_text(json.dumps(summary, indent=1) + "\n")
    columns = [k for k in rows[0] if k != "per_frame_mae"]
    with (folder / "metrics.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    figures = write_figures(rows, folder)
    write_index(summary, folder, figures, context)
    return folder

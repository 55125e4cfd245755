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
import multiprocessing
import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.analysis.activation_render import render_activation_comparison
from mech2ep.analysis.calibration import calibration_score
from mech2ep.analysis.frames import store_spacing
from mech2ep.analysis.heart_render import mesh_for_store, render_comparison, write_comparison_video
from mech2ep.analysis.metrics import aggregate, score_simulation
from mech2ep.analysis.report_figures import write_figures
from mech2ep.analysis.report_html import write_index
from mech2ep.analysis.viewer import viewer_data, write_viewer_data
from mech2ep.data.observation import Observation
from mech2ep.data.schema import read_attrs
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError

#: Table 3 parameters copied into each row, by their :class:`~mech2ep.data.scenario.Scenario`
#: names (read through the store's attribute schema, whichever simulator wrote it).
PARAMETERS = (
    "model",
    "protocol",
    "d_iso",
    "d_ratio",
    "xi_h",
    "p_scar",
    "material",
    "k_a",
    "k_t",
    "young",
    "dt_save",
    "template",
    "dp",
)


def store_parameters(attrs: dict[str, Any], where: str = "store") -> dict[str, Any]:
    """The Table 3 parameters of a store and whether it has a scar (None where it does not
    say), from its attributes (:func:`mech2ep.data.schema.read_attrs`: any schema version)."""
    info = read_attrs(attrs, where)
    row: dict[str, Any] = {key: info.parameters.get(key) for key in PARAMETERS}
    row["scar"] = info.scar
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
    videos: bool = True,
    workers: int = 1,
    backend: str = "auto",
) -> list[dict[str, Any]]:
    """Score ``model_path`` on every store; one row per store (parameters and scores).

    ``mean_value``: the training data's mean voltage (the mean predictor's constant).
    ``progress(done, total)`` after each store. With ``viewer_folder``, the first
    ``viewer_count`` stores' truth and prediction are written for the report's 3-D viewer
    (``viewer_folder/viewer/simNNN.js``; the row's ``viewer`` names it). With
    ``figure_folder``, the first ``figure_count`` stores get a figure of truth | prediction |
    |difference| on the lit deformed heart at a few frames and the MAE per frame
    (``figure_folder/simNNN_voltage.png``; the row's ``figure`` names it), one of the first
    beat's activation maps, truth | prediction, on the lit reference heart
    (``simNNN_activation.png``, ``activation_figure``) and, with ``videos``, an MP4 of truth
    beside prediction on the lit deformed heart at up to :data:`VIDEO_FRAMES` predicted
    frames (``simNNN.mp4``, ``video``). ``workers`` > 1
    predicts and scores the stores in that many processes (each loads the model once and
    takes an equal share of the cores); the rows and files are the same, in the same order.
    The workers are spawned and import the caller's main module: from a script, call this
    under ``if __name__ == "__main__":``. ``backend``: how the network runs (``"sparse"``,
    ``"dense"``, :attr:`~mech2ep.nn.model.Mech2epModel.backend`, the same scores; or ``"auto"``,
    dense: the evaluation runs on the CPU, :func:`~mech2ep.nn.model.resolve_backend`).
    """
    import torch

    from mech2ep.nn.model import resolve_backend

    backend = resolve_backend(backend, torch.device("cpu"))
    if isinstance(workers, bool) or not isinstance(workers, int | np.integer) or workers < 1:
        raise Mech2epError(f"workers = {workers!r}: must be a whole number ≥ 1")
    if not stores:
        raise Mech2epError("no simulation stores to evaluate")
    job = _Job(
        mean_value,
        batch_size,
        None if viewer_folder is None else str(viewer_folder),
        viewer_count,
        None if figure_folder is None else str(figure_folder),
        figure_count,
        bool(videos),
    )
    paths = [str(s) for s in stores]
    n_workers = min(int(workers), len(paths))
    if n_workers > 1:
        return _evaluate_in_workers(model_path, paths, job, n_workers, progress, backend)
    from mech2ep.nn.checkpoint import load

    model = load(model_path, backend=backend)
    rows = []
    for number, path in enumerate(paths, start=1):
        rows.append(_evaluate_store(model, number, path, job))
        if progress is not None:
            progress(number, len(paths))
    return rows


@dataclass(frozen=True)
class _Job:
    """What :func:`evaluate` does with each store besides scoring it (sent to the workers)."""

    mean_value: float
    batch_size: int
    viewer_folder: str | None
    viewer_count: int
    figure_folder: str | None
    figure_count: int
    videos: bool


def _evaluate_store(model: Any, number: int, path: str, job: _Job) -> dict[str, Any]:
    """Predict, score and (for the first stores) draw the ``number``-th store (from 1)."""
    store = open_store(path)
    truth = store.voltage().astype(np.float32)
    positions = store.positions()
    std = None
    if model.has_uncertainty:  # the voltage and its σ in one pass
        seen = Observation(positions, np.asarray(store.time))
        prediction, std = model.predict_uncertainty(seen, batch_size=job.batch_size)
    else:
        prediction = model.predict(positions, time=store.time, batch_size=job.batch_size)
    score = score_simulation(
        truth, prediction, store.time, store.reference("positions"), job.mean_value
    )
    row = {"store": path, **store_parameters(store.attrs, path), **score.as_dict()}
    if std is not None:  # how honest the σ is (mech2ep.analysis.calibration)
        calibration = calibration_score(truth, prediction, std).as_dict()
        row.update({f"std_{k}": v for k, v in calibration.items() if k != "mae"})
    name = f"sim{number:03d}"
    viewer = job.viewer_folder is not None and number <= job.viewer_count
    figures = job.figure_folder is not None and number <= job.figure_count
    if not (viewer or figures):
        return row

    mesh = mesh_for_store(store)  # one mesh of the reference positions for all it draws
    if job.viewer_folder is not None and viewer:
        row["viewer"] = _write_viewer(
            job.viewer_folder, name, store, row, positions, truth, prediction, mesh=mesh
        )
    if job.figure_folder is not None and figures:
        pictures = _write_pictures(
            job.figure_folder,
            name,
            store,
            row,
            positions,
            truth,
            prediction,
            mesh=mesh,
            videos=job.videos,
        )
        row.update(pictures)
    return row


#: The model of this worker process (loaded once by :func:`_start_worker`), or the error
#: loading it raised, re-raised by each task so that it reaches the caller as it is.
_WORKER: dict[str, Any] = {}


def _start_worker(model_path: str | Path, threads: int, backend: str = "sparse") -> None:
    """Initializer of an evaluation worker: its share of the cores and the model.

    Ctrl-C is left to the parent, which ends the workers (no traceback from each).
    """
    import torch

    from mech2ep.nn.checkpoint import load

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    torch.set_num_threads(threads)
    try:
        _WORKER["model"] = load(model_path, backend=backend)
    except Exception as exc:  # an initializer's error would only break the pool
        _WORKER["error"] = exc


def _evaluate_in_worker(number: int, path: str, job: _Job) -> dict[str, Any]:
    """One store in a worker process (:func:`_evaluate_store` with the worker's model)."""
    if "error" in _WORKER:
        raise _WORKER["error"]
    return _evaluate_store(_WORKER["model"], number, path, job)


def _evaluate_in_workers(
    model_path: str | Path,
    paths: list[str],
    job: _Job,
    workers: int,
    progress: Callable[[int, int], None] | None,
    backend: str = "sparse",
) -> list[dict[str, Any]]:
    """:func:`evaluate` in ``workers`` spawned processes; rows in the order of ``paths``.

    A failure raises the error of the first failing store in that order, as the serial loop
    would (the stores before it were handed out earlier, so they are waited for); the stores
    not started are dropped and those running finish, so no file is left half written.
    """
    pool = ProcessPoolExecutor(
        workers,
        mp_context=multiprocessing.get_context("spawn"),  # no fork of PyTorch's threads
        initializer=_start_worker,
        initargs=(model_path, max(1, _cores() // workers), backend),
    )
    try:
        futures = [
            pool.submit(_evaluate_in_worker, number, path, job)
            for number, path in enumerate(paths, start=1)
        ]
        for done, future in enumerate(as_completed(futures), start=1):
            if future.exception() is not None:
                _raise_first_failure(futures, workers)
            if progress is not None:
                progress(done, len(paths))
        rows = [future.result() for future in futures]
    except KeyboardInterrupt:
        _terminate(pool)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return rows


def _raise_first_failure(futures: Sequence[Any], workers: int) -> None:
    """Raise the exception of the first future in order that failed (waiting for earlier
    ones); a dead worker becomes a one-line :class:`Mech2epError`."""
    for future in futures:
        failure = future.exception()
        if failure is None:
            continue
        if isinstance(failure, BrokenProcessPool):
            raise Mech2epError(
                f"an evaluation worker process died (out of memory? try fewer workers than "
                f"{workers}; from a script, call evaluate under if __name__ == '__main__')"
            ) from None
        if isinstance(failure, Mech2epError):  # one line, as from the serial loop
            raise failure from None
        raise failure  # chained to the worker's traceback


def _terminate(pool: Any) -> None:
    """End the workers of ``pool`` now (an interrupt: do not wait for their stores)."""
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.terminate()


def _cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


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
    *,
    mesh: Any = None,
) -> str:
    """The viewer's data of one evaluated store (its motion and voltages as already read),
    on ``mesh`` (the store's reference positions meshed, as for its pictures; None: meshed
    here from them)."""
    label = f"{_kind(row)}: {row['store']}"
    data = viewer_data(
        positions,
        truth,
        prediction,
        store.time,
        label=label,
        spacing=store_spacing(store),
        reference=store.reference("positions"),
        mesh=mesh,
    )
    write_viewer_data(folder, name, data)
    return name


#: The MP4 of an evaluated simulation: at most this many predicted frames (spread evenly),
#: at this many frames per second, each of a panel's three views this size (pixels): with
#: truth and prediction abreast, 1,104 × 304 pixels, about 0.1 MB per second of video.
VIDEO_FRAMES = 60
VIDEO_FPS = 10
VIDEO_VIEW_SIZE = (160, 160)


def _write_pictures(
    folder: str | Path,
    name: str,
    store: Any,
    row: dict[str, Any],
    positions: NDArray[Any],
    truth: NDArray[Any],
    prediction: NDArray[Any],
    *,
    mesh: Any = None,
    videos: bool,
) -> dict[str, str]:
    """One evaluated store's voltage figure, activation figure and (``videos``) MP4 in
    ``folder``, from its motion and voltages as already read, on ``mesh`` (None: the
    store's, built here); their names by row key (``figure``, ``activation_figure``,
    ``video``)."""
    if mesh is None:
        mesh = mesh_for_store(store)  # one mesh for every picture of the store
    reference, time = store.reference("positions"), store.time
    kind = f"{name}: {_kind(row)} ({Path(str(row['store'])).name})"
    names = {"figure": f"{name}_voltage.png", "activation_figure": f"{name}_activation.png"}
    render_comparison(
        reference,
        positions,
        time,
        prediction,
        Path(folder) / names["figure"],
        truth=truth,
        mesh=mesh,
        title=f"{kind}, MAE {row['mae']:.3f}",
    )
    render_activation_comparison(
        reference,
        time,
        truth,
        prediction,
        Path(folder) / names["activation_figure"],
        mesh=mesh,
        title=f"{kind}, activation",
    )
    if videos:
        names["video"] = f"{name}.mp4"
        write_comparison_video(
            reference,
            positions,
            time,
            prediction,
            Path(folder) / names["video"],
            truth=truth,
            frames=VIDEO_FRAMES,
            mesh=mesh,
            fps=VIDEO_FPS,
            view_size=VIDEO_VIEW_SIZE,
            title=kind,
        )
    return names


CATEGORIES = (("model", "protocol", "scar"), ("model",), ("protocol",), ("scar",), ())


def write_report(
    rows: list[dict[str, Any]], out: str | Path, context: dict[str, Any] | None = None
) -> Path:
    """``metrics.json`` (rows and aggregates), ``metrics.csv`` (one row per simulation), the
    figures and ``index.html``; ``context`` (e.g. model, data) heads the page."""
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    summary = {
        "simulations": rows,
        "by": {"+".join(keys) or "all": aggregate(rows, keys) for keys in CATEGORIES},
    }
    (folder / "metrics.json").write_text(json.dumps(summary, indent=1) + "\n")
    columns = [k for k in rows[0] if k not in ("per_frame_mae", "std_reliability")]
    with (folder / "metrics.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    figures = write_figures(rows, folder)
    write_index(summary, folder, figures, context)
    return folder

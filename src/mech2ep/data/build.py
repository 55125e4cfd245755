"""Build a dataset of simulations in parallel on Dask: resumable, never half-done.

A dataset directory ``DIR`` (its layout: :mod:`mech2ep.data.location`) holds the spec
(written on the first run), a record of spec hash, dataset seed, ``--dp``/``--duration``
overrides, n and version, one simulation store per index (complete or absent) and one
manifest row per simulation (parameters, status, wall time, restarts, error).

Each index's :class:`~mech2ep.data.scenario.Scenario` is drawn from the spec
(:func:`~mech2ep.data.spec.draw`) and turned into a configuration by the spec's simulator
(:mod:`mech2ep.data.simulator`, ``sph`` unless the spec or ``--simulator`` names another),
which also checks the whole plan before any work; a task on a worker runs it through
:func:`~mech2ep.data.simulation.simulate_to_store`. Nothing here knows a simulator's
configuration: manifest rows hold it as dotted keys (:func:`~mech2ep.data.schema.row_parameters`),
and ``dataset info`` reads their Table 3 parameters by name
(:func:`~mech2ep.data.schema.row_scenario`).

A simulation store is written under a temporary name and renamed when complete
(:class:`~mech2ep.data.store.StoreWriter`), so after any interrupt only complete stores have
final names. Manifest rows are written by the client, one file per simulation, each replaced
atomically, so no two writers ever share a file. A rerun skips every index whose store is
complete, retries the others, and refuses a spec, seed or override that differs from the
recorded one.

``DIR`` may also be an fsspec URL (``s3://bucket/ds``, ``gcs://...``, ``file:///...``): each
worker then writes its store to a local scratch directory and uploads it with the root
``zarr.json`` last, and the small files are whole-object puts (:mod:`mech2ep.data.location`
names the layout, :mod:`mech2ep.data.remote` holds the fsspec helpers).
"""

from __future__ import annotations

import errno
import json
import logging
import math
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mech2ep import __version__
from mech2ep.data import simulation  # by module: its functions are replaceable in tests
from mech2ep.data.integrity import damage
from mech2ep.data.location import (
    RECORD,
    SPEC,
    DatasetLocation,
    LocalDir,
    dataset_dir,
    read_spec,
    row_name,
    store_name,
)
from mech2ep.data.lock import build_lock
from mech2ep.data.remote import is_url, open_url, scratch_directory, upload_store
from mech2ep.data.schema import row_parameters, row_scenario
from mech2ep.data.simulator import get_simulator
from mech2ep.data.spec import (
    DatasetSpec,
    check_count,
    configure,
    draw,
    parse_spec,
    spec_hash,
    spec_to_yaml,
)
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError, WallLimitReached
from mech2ep.registry import WINDOW

#: ``progress(done, failed, total)``: called once before the first task and after each one.
BuildProgress = Callable[[int, int, int], None]

FORMAT = 1


@dataclass(frozen=True)
class BuildSummary:
    """What a build did: counts of this run and the manifest rows of the whole dataset."""

    out: Path | str  #: the dataset directory, or its URL as given
    n: int
    skipped: int  #: already complete before this run
    ran: int  #: submitted in this run
    completed: int  #: of those, complete
    failed: int  #: of those, failed
    wall_s: float
    rows: list[dict[str, Any]] = field(default_factory=list)


def simulation_config(
    spec: DatasetSpec,
    seed: int,
    index: int,
    *,
    dp: float | None = None,
    duration: float | None = None,
    device: str = "auto",
) -> Any:
    """The configuration of ``index`` by the spec's simulator: its drawn scenario with the
    build's overrides (``dp`` mm, ``duration`` ms) applied, on ``device``."""
    scenario = draw(spec, seed, index)
    update = {k: v for k, v in (("dp", dp), ("duration", duration)) if v is not None}
    if update:
        scenario = scenario.model_copy(update=update)
    return configure(spec, scenario, device=device)


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    message = text[0] if text else ""
    if isinstance(exc, Mech2epError):
        return message or type(exc).__name__
    return f"{type(exc).__name__}: {message}" if message else type(exc).__name__


#: How a simulation failed (its manifest row's ``failure``): ``deterministic`` where the
#: simulation itself raised, so the same spec, seed and index fail the same way again;
#: ``transient`` where its surroundings failed (a worker killed or out of memory, a timeout, a
#: full disk or a lost connection), so a rerun may succeed.
DETERMINISTIC, TRANSIENT = "deterministic", "transient"
#: Exceptions of the surroundings, by type name (Dask's, which the client need not import).
_TRANSIENT_NAMES = frozenset(
    {"KilledWorker", "CommClosedError", "CancelledError", "FutureCancelledError"}
)
#: OSErrors of a file that is wrong, not of a machine that is failing.
_FILE_ERRNOS = frozenset({errno.ENOENT, errno.EACCES, errno.EPERM, errno.EISDIR, errno.ENOTDIR})


def failure_kind(exc: BaseException) -> str:
    """:data:`DETERMINISTIC` or :data:`TRANSIENT`: whether a rerun would fail the same way."""
    if isinstance(exc, MemoryError | TimeoutError | ConnectionError):
        return TRANSIENT
    if isinstance(exc, WallLimitReached):  # a simulator's wall-time limit
        return TRANSIENT
    if type(exc).__name__ in _TRANSIENT_NAMES:
        return TRANSIENT
    if isinstance(exc, OSError) and exc.errno is not None and exc.errno not in _FILE_ERRNOS:
        return TRANSIENT
    return DETERMINISTIC


def row_failure(row: dict[str, Any]) -> str | None:
    """The failure kind of a manifest row (None when complete); a row written before kinds
    were recorded counts as transient only for an error named like one."""
    if row.get("status") == "complete":
        return None
    kind = row.get("failure")
    if kind in (DETERMINISTIC, TRANSIENT):
        return str(kind)
    error = str(row.get("error") or "")
    transient = _TRANSIENT_NAMES | {"MemoryError", "TimeoutError"}
    return TRANSIENT if error.split(":", 1)[0] in transient else DETERMINISTIC


def _row(
    index: int,
    config: dict[str, Any],
    status: str,
    *,
    scenario: dict[str, Any] | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """A manifest row: ``parameters`` are the configuration's dotted keys (and any Table 3
    parameter of ``scenario`` it does not name)."""
    row: dict[str, Any] = {
        "index": index,
        "status": status,
        "store": store_name(index),
        "wall_s": None,
        "restarts": None,
        "frames": None,
        "particles": None,
        "error": None,
        "failure": None,
        "version": __version__,
        "parameters": row_parameters(config, scenario),
    }
    row.update(extra)
    return row


def _is_complete(path: str | Path) -> bool:
    try:
        open_store(path)
    except Mech2epError:
        return False
    return True


def _row_from_store(index: int, path: str | Path) -> dict[str, Any] | None:
    """The manifest row of a complete store, or None if the store is not complete."""
    try:
        store = open_store(path)
    except Mech2epError:
        return None
    attrs = store.attrs
    scenario = attrs.get("scenario")
    return _row(
        index,
        attrs.get("config", {}),
        "complete",
        scenario=scenario if isinstance(scenario, dict) else None,
        wall_s=attrs.get("wall_s"),
        restarts=attrs.get("restarts"),
        frames=int(store.group["frames/time"].shape[0]),
        particles=attrs.get("particles"),
        version=attrs.get("version"),
    )


def _simulate_and_upload(heart: Any, settings: Any, url: str) -> None:
    """Simulate into a local scratch store, then upload it to ``url``, root zarr.json last."""
    fs, root = open_url(url)
    with scratch_directory() as scratch:
        local = scratch / root.rstrip("/").rsplit("/", 1)[-1]
        simulation.simulate_to_store(heart, settings, local)
        if not _is_complete(url):  # else another build completed it meanwhile
            upload_store(local, fs, root.rstrip("/"))


def run_simulation(
    index: int, config: dict[str, Any], store: str, simulator: str | None = None
) -> dict[str, Any]:
    """One task on a worker: build the heart, simulate into ``store``, return the row.

    ``config`` is the configuration of ``simulator`` (None: the default) as JSON. ``store``
    is a local path (written in place, renamed when complete) or an fsspec URL (written to
    local scratch, then uploaded with its root zarr.json last). An exception becomes a
    failed row (its one-line message in ``error``); a store that another build completed
    meanwhile is reported complete and left alone.
    """
    path: str | Path = store if is_url(store) else Path(store)
    started = time.perf_counter()
    done = _row_from_store(index, path)
    if done is not None:
        return done
    scenario = None
    try:
        sim = get_simulator(simulator)
        settings = sim.load(config)
        scenario = sim.describe(settings).model_dump(mode="json")
        heart = simulation.build_heart(settings)
        if isinstance(path, Path):
            simulation.simulate_to_store(heart, settings, path, overwrite=path.exists())
        else:
            _simulate_and_upload(heart, settings, path)
    except Exception as exc:
        done = _row_from_store(index, path)
        if done is not None:
            return done
        wall = round(time.perf_counter() - started, 3)
        return _row(
            index,
            config,
            "failed",
            scenario=scenario,
            wall_s=wall,
            error=_one_line(exc),
            failure=failure_kind(exc),
        )
    row = _row_from_store(index, path)
    if row is None:  # pragma: no cover - only complete stores are renamed or uploaded
        return _row(
            index,
            config,
            "failed",
            scenario=scenario,
            error=f"{path}: not complete after the run",
        )
    row["wall_s"] = round(time.perf_counter() - started, 3)  # heart build included
    return row


def _dir(out: str | Path | DatasetLocation) -> DatasetLocation:
    return dataset_dir(out) if isinstance(out, str | Path) else out


def read_manifest(out: str | Path | DatasetLocation) -> list[dict[str, Any]]:
    """Every manifest row of a dataset (a directory or a URL), by index."""
    rows = []
    for name, text in _dir(out).manifest_texts():
        try:
            rows.append(json.loads(text))
        except json.JSONDecodeError as exc:
            raise Mech2epError(f"{name}: not a manifest row ({exc})") from None
    return rows


def read_record(out: str | Path | DatasetLocation) -> dict[str, Any] | None:
    """``DIR/dataset.json`` (a directory or a URL), or None for a new dataset."""
    target = _dir(out)
    path = target.display(RECORD)
    if not target.exists(RECORD):
        return None
    try:
        data: dict[str, Any] = json.loads(target.read_text(RECORD))
    except (OSError, json.JSONDecodeError) as exc:
        raise Mech2epError(f"{path}: not a dataset record ({exc})") from None
    return data


Overrides = dict[str, float | None]


def _resolved(
    out: DatasetLocation,
    spec: DatasetSpec | None,
    n: int | None,
    seed: int | None,
    dp: float | None,
    duration: float | None,
) -> tuple[DatasetSpec, int, int, Overrides, dict[str, Any] | None]:
    """(spec, n, seed, overrides, record) of a build, checked against the dataset's record
    (None for a new dataset); nothing is written."""
    record = read_record(out)
    record_path = out.display(RECORD)
    spec_path = out.display(SPEC)
    if record is None:
        spec = spec if spec is not None else DatasetSpec()
        seed = 0 if seed is None else seed
        overrides = {"dp": dp, "duration": duration}
    else:
        recorded = read_spec(out)
        if spec_hash(recorded) != record.get("spec_hash"):
            raise Mech2epError(f"{spec_path}: changed since {record_path} was written")
        if spec is not None and spec_hash(spec) != record["spec_hash"]:
            raise Mech2epError(
                f"{record_path}: this dataset was built from a different spec "
                f"(see {spec_path}); build into a new --out or pass that spec"
            )
        spec = spec if spec is not None else recorded
        if seed is not None and seed != record.get("seed"):
            raise Mech2epError(
                f"{record_path}: this dataset was built with --seed {record.get('seed')}, "
                f"not {seed}; build into a new --out"
            )
        seed = int(record["seed"])
        overrides = dict(record.get("overrides", {}))
        for name, value in (("dp", dp), ("duration", duration)):
            if value is not None and value != overrides.get(name):
                raise Mech2epError(
                    f"{record_path}: this dataset was built with --{name} "
                    f"{overrides.get(name)}, not {value:g}; build into a new --out"
                )
    n = check_count(spec.n if n is None else n, "--n")
    return spec, n, seed, overrides, record


def _resolve(
    out: DatasetLocation,
    spec: DatasetSpec | None,
    n: int | None,
    seed: int | None,
    dp: float | None,
    duration: float | None,
) -> tuple[DatasetSpec, int, int, Overrides]:
    """(spec, n, seed, overrides), checked against and written to the dataset's record."""
    spec, n, seed, overrides, record = _resolved(out, spec, n, seed, dp, duration)
    if record is None or n > int(record.get("n", 0)):
        spec = spec.model_copy(update={"n": n})
        out.write_text(SPEC, spec_to_yaml(spec))
        _put_json(
            out,
            RECORD,
            {
                "format": FORMAT,
                "spec_hash": spec_hash(spec),
                "seed": seed,
                "n": n,
                "overrides": overrides,
                "version": __version__ if record is None else record.get("version"),
                "created": record.get("created")
                if record
                else time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            },
        )
    return spec, n, seed, overrides


def _check_arguments(
    out: str | Path,
    *,
    n: int | None,
    seed: int | None,
    workers: int,
    dp: float | None,
    duration: float | None,
) -> None:
    """A one-line error naming the first bad argument of a build, before anything exists."""
    if is_url(out) and str(out).split("://", 1)[0] == "memory":
        raise Mech2epError(
            f"--out {out}: memory:// is private to each process, the workers cannot write it"
        )
    if workers < 1:
        raise Mech2epError(f"--workers {workers}: must be at least 1")
    if n is not None:
        check_count(n, "--n")
    if seed is not None and seed < 0:
        raise Mech2epError(f"--seed {seed}: must be at least 0")
    for flag, value, unit in (("--dp", dp, "mm"), ("--duration", duration, "ms")):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise Mech2epError(f"{flag} {value:g}: must be a finite number of {unit} above 0")


def _planned_configs(
    spec: DatasetSpec, n: int, seed: int, overrides: Overrides, device: str
) -> dict[int, dict[str, Any]]:
    """Every simulation's configuration (as JSON), checked before any work: each draw valid
    and the whole plan accepted by the spec's simulator (``Simulator.check``: for SPH, each
    heart file readable and each calibrated speed reachable)."""
    duration = overrides.get("duration")
    longest = spec.dt_save[1]
    if duration is not None and duration < longest and "dt_save" not in spec.fixed:
        raise Mech2epError(
            f"--duration {duration:g}: shorter than the spec's longest dt_save ({longest:g} ms), "
            f"so some simulations would save one frame; pass --duration {longest:g} or more"
        )
    simulator = get_simulator(spec.simulator)
    configs = {}
    for index in range(n):
        try:
            config = simulation_config(
                spec, seed, index, dp=overrides.get("dp"), duration=duration, device=device
            )
        except Mech2epError as exc:
            raise Mech2epError(f"simulation {index:05d} of the spec: {exc}") from None
        configs[index] = simulator.dump(config)
    simulator.check(configs, spec.fixed.keys())
    return configs


def _same_build(
    a: tuple[DatasetSpec, int, int, Overrides], b: tuple[DatasetSpec, int, int, Overrides]
) -> bool:
    """Whether two resolutions of a build draw the same configurations."""
    return (spec_hash(a[0]), *a[1:]) == (spec_hash(b[0]), *b[1:])


def _put_json(out: DatasetLocation, rel: str, data: dict[str, Any]) -> None:
    """Replace one small JSON file of the dataset at once (rename, or one whole-object put)."""
    out.write_text(rel, json.dumps(data, indent=1, sort_keys=False) + "\n")


@contextmanager
def _locked(target: DatasetLocation) -> Iterator[None]:
    """The build lock of a local dataset directory; a URL dataset has none (docs/reliability.md)."""
    if isinstance(target, LocalDir):
        with build_lock(target.path):
            yield
    else:
        yield


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt in the main thread, so the build cleans up alike."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def build_dataset(
    spec: DatasetSpec | None,
    out: str | Path,
    *,
    n: int | None = None,
    seed: int | None = None,
    scheduler: str | None = None,
    workers: int = 2,
    dp: float | None = None,
    duration: float | None = None,
    device: str = "auto",
    progress: BuildProgress | None = None,
    simulator: str | None = None,
) -> BuildSummary:
    """Simulate every index of a dataset not yet complete, one Dask task per simulation.

    Parameters
    ----------
    spec : the parameter space; None: the recorded one (a rerun) or Table 3 (a new dataset)
    out : dataset directory: a local path, or an fsspec URL (``s3://bucket/ds``,
        ``gcs://...``, ``file:///...``) that the client and every worker can write
    n : number of simulations (default ``spec.n``); raising it later extends the dataset
    seed : dataset seed (default: the recorded one, or 0)
    scheduler : address of a running Dask scheduler (``tcp://host:8786``); None starts a
        ``LocalCluster`` of ``workers`` single-threaded processes
    dp, duration : override the spec's particle spacing (mm) and durations (ms)
    device : simulation device of every task (see ``mech2ep simulate --device``)
    progress : ``progress(done, failed, total)`` after each finished task
    simulator : the simulator of every task (:func:`~mech2ep.data.simulator.get_simulator`);
        None: the spec's (``sph`` unless it names another). A new spec's is set to it; a
        dataset's recorded one must agree

    Raises
    ------
    Mech2epError
        if ``out`` is a URL that fsspec cannot open (unknown protocol, backend not installed,
        ``memory://``), the spec, seed or overrides differ from the recorded ones, an argument
        is out of range, a draw is invalid, the spec's heart file does not read, or the speed
        calibration cannot reach a calibrated model's slowest drawn speed: all before
        anything is written.
    """
    started = time.perf_counter()
    _check_arguments(out, n=n, seed=seed, workers=workers, dp=dp, duration=duration)
    target = dataset_dir(out)
    spec = _with_simulator(target, spec, simulator)
    if scheduler is None:  # local workers: an unavailable device fails before any work
        get_simulator(spec.simulator if spec is not None else None).check_device(device)
    planned = _resolved(target, spec, n, seed, dp, duration)[:4]  # nothing written yet
    every = _planned_configs(*planned, device)
    out = str(out) if is_url(out) else Path(out)
    target.prepare()
    with _locked(target):
        resolved = _resolve(target, spec, n, seed, dp, duration)
        if not _same_build(resolved, planned):  # another build recorded it meanwhile
            every = _planned_configs(*resolved, device)
        n = resolved[1]
        target.remove_leftovers()
        target.make_folders()

        todo: list[int] = []
        skipped = 0
        candidates = target.store_candidates(n)  # a URL: one listing instead of n requests
        for index in range(n):
            row = _row_from_store(index, target.store_ref(index)) if index in candidates else None
            if row is None:
                if index in candidates:
                    target.discard_store(index)  # a URL: a partial upload (no root zarr.json)
                todo.append(index)
                continue
            skipped += 1
            mrel = row_name(index)
            try:
                recorded = json.loads(target.read_text(mrel))
            except (OSError, json.JSONDecodeError):
                recorded = None
            if recorded is None or recorded.get("status") != "complete":
                _put_json(target, mrel, row)  # the client died between the store and the row

        done = failed = 0
        if progress is not None:
            progress(0, 0, len(todo))
        if todo:
            configs = {i: every[i] for i in todo}
            with _sigterm_as_interrupt():
                try:
                    with dask_client(scheduler, workers) as client:
                        done, failed = _run_tasks(
                            client, target, configs, progress, resolved[0].simulator
                        )
                except BaseException:
                    if scheduler is None:  # our workers are gone: their temporary stores too
                        target.remove_leftovers()
                        target.discard_partial(todo)
                    raise
        rows = [r for r in read_manifest(target) if r.get("index", n) < n]
        return BuildSummary(
            out=out,
            n=n,
            skipped=skipped,
            ran=len(todo),
            completed=done,
            failed=failed,
            wall_s=round(time.perf_counter() - started, 3),
            rows=rows,
        )


def _run_tasks(
    client: Any,
    out: DatasetLocation,
    configs: dict[int, dict[str, Any]],
    progress: BuildProgress | None,
    simulator: str,
) -> tuple[int, int]:
    """Submit one task per index, write each row as it arrives; (complete, failed)."""
    from distributed import as_completed

    done = failed = 0
    token = f"{os.getpid()}-{time.time_ns()}"
    futures = {
        client.submit(
            run_simulation,
            i,
            config,
            str(out.store_ref(i)),
            simulator,
            key=f"mech2ep-sim-{i:05d}-{token}",
            pure=False,
        ): i
        for i, config in configs.items()
    }
    try:
        for future in as_completed(list(futures)):
            index = futures[future]
            try:
                row = future.result()
            except Exception as exc:  # a worker crash (KilledWorker) or a task error
                row = _row(
                    index,
                    configs[index],
                    "failed",
                    scenario=_scenario_of(simulator, configs[index]),
                    error=_one_line(exc),
                    failure=failure_kind(exc),
                )
            _put_json(out, row_name(index), row)
            if row["status"] == "complete":
                done += 1
            else:
                failed += 1
            if progress is not None:
                progress(done, failed, len(configs))
    except BaseException:
        client.cancel(list(futures), force=True)
        raise
    return done, failed


def _scenario_of(simulator: str, config: dict[str, Any]) -> dict[str, Any] | None:
    """The scenario of a planned configuration, for a failed row (None if it does not read)."""
    try:
        sim = get_simulator(simulator)
        return sim.describe(sim.load(config)).model_dump(mode="json")
    except Exception:
        return None


def _with_simulator(
    target: DatasetLocation, spec: DatasetSpec | None, simulator: str | None
) -> DatasetSpec | None:
    """The build's spec with ``simulator`` set (None: as it is). Resuming with no spec given,
    the recorded spec's simulator must be ``simulator``."""
    if simulator is None:
        return spec
    if spec is None and read_record(target) is not None:
        recorded = read_spec(target)
        if recorded.simulator != simulator:
            raise Mech2epError(
                f"{target.display(RECORD)}: this dataset was built with --simulator "
                f"{recorded.simulator}, not {simulator}; build into a new --out"
            )
        return None
    base = spec if spec is not None else DatasetSpec()
    if base.simulator == simulator:
        return base
    return parse_spec({**base.model_dump(mode="json"), "simulator": simulator}, "--simulator")


@contextmanager
def dask_client(scheduler: str | None, workers: int) -> Iterator[Any]:
    """The Dask client a build submits its tasks to: connected to ``scheduler``, or to a new
    ``LocalCluster`` of ``workers`` single-threaded processes, closed on exit.

    :func:`build_dataset` opens one only when some simulation is left to run.
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=30)
        except OSError as exc:
            raise Mech2epError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        try:
            yield client
        finally:
            client.close()
        return
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        # the scheduler's HTTP server (metrics, health) runs even without a dashboard: on a
        # free port, not 8787, whose being taken warned on stderr in three lines
        scheduler_kwargs={"dashboard_address": ":0"},
        silence_logs=logging.ERROR,
    )
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


def dataset_info(out: str | Path) -> dict[str, Any]:
    """Counts by (model, protocol, scar), frames, windows, disk size and failures.

    ``out`` is a dataset directory or URL. ``samples`` counts windows of
    :data:`~mech2ep.registry.WINDOW` (6) consecutive frames with stride 1 in complete stores.
    """
    target = dataset_dir(out)
    record = read_record(target)
    if record is None:
        raise Mech2epError(f"{target.where}: not a dataset (no {RECORD})")
    n = int(record["n"])
    rows = {int(r["index"]): r for r in read_manifest(target)}
    present, leftovers = target.stores()
    counts: dict[tuple[str, str, bool], dict[str, int]] = {}
    frames = samples = 0
    failures = []
    missing = []
    for index in range(n):
        row = rows.get(index)
        if row is None:
            missing.append(index)
            continue
        p = row_scenario(row)
        key = (str(p["model"]), str(p["protocol"]), float(p["p_scar"] or 0.0) > 0)
        cell = counts.setdefault(key, {"complete": 0, "failed": 0})
        complete = row.get("status") == "complete" and index in present
        # the cheap integrity check (mech2ep.data.integrity): a damaged store is not complete
        damaged = damage(target.store_ref(index)) if complete else None
        if complete and damaged is None:
            cell["complete"] += 1
            frames += int(row.get("frames") or 0)
            samples += max(0, int(row.get("frames") or 0) - WINDOW + 1)
        else:
            cell["failed"] += 1
            error = f"damaged: {damaged}" if damaged else row.get("error") or row.get("status")
            failures.append({"index": index, "error": error})
    return {
        "out": target.where,
        "n": n,
        "seed": record.get("seed"),
        "spec_hash": record.get("spec_hash"),
        "overrides": record.get("overrides", {}),
        "counts": [
            {"model": k[0], "protocol": k[1], "scar": k[2], **v} for k, v in sorted(counts.items())
        ],
        "complete": sum(v["complete"] for v in counts.values()),
        "failed": len(failures),
        "missing": missing,
        "frames": frames,
        "samples": samples,
        "disk_bytes": target.disk_bytes(),
        "failures": failures,
        "leftovers": leftovers,
    }

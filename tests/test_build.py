"""Dataset builds on Dask: tiny simulations (dp 6 mm, 40 ms), resumable, failures recorded."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from mech2ep.cli.main import app
from mech2ep.data.build import build_dataset, dataset_info, read_manifest, simulation_config
from mech2ep.data.location import row_name, store_name
from mech2ep.data.simulator import get_simulator
from mech2ep.data.spec import DatasetSpec, parse_spec
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError

TINY = {"dp": 6.0, "duration": 40.0}


def tiny_spec(n: int, **changes: object) -> DatasetSpec:
    """The Table 3 spec with n simulations (the tests pass --dp 6 --duration 40: at least two
    frames for any drawn Δt_save)."""
    return parse_spec({"n": n, **changes})


def _manifest_state(out: Path) -> dict[str, tuple[str, int]]:
    return {
        p.name: (p.read_text(), p.stat().st_mtime_ns) for p in sorted((out / "manifest").iterdir())
    }


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Three tiny simulations on a 2-worker LocalCluster."""
    out = tmp_path_factory.mktemp("dataset") / "ds"
    calls = []
    summary = build_dataset(
        tiny_spec(3), out, seed=0, workers=2, progress=lambda *a: calls.append(a), **TINY
    )
    return out, summary, calls


def test_build_writes_every_store_and_row(built):
    out, summary, calls = built
    assert (summary.ran, summary.completed, summary.failed, summary.skipped) == (3, 3, 0, 0)
    assert calls[0] == (0, 0, 3) and calls[-1] == (3, 0, 3)
    record = json.loads((out / "dataset.json").read_text())
    assert record["seed"] == 0 and record["n"] == 3 and record["overrides"] == TINY
    assert (out / "spec.yaml").exists()
    rows = read_manifest(out)
    assert [r["index"] for r in rows] == [0, 1, 2]
    for row in rows:
        i = row["index"]
        assert row["status"] == "complete" and row["error"] is None and row["wall_s"] > 0
        assert row["restarts"] is not None and row["frames"] >= 1
        store = open_store(out / store_name(i))
        expected = get_simulator("sph").dump(simulation_config(tiny_spec(3), 0, i, **TINY))
        assert store.attrs["config"] == expected
        assert (
            row["parameters"]["electrophysiology.model"] == expected["electrophysiology"]["model"]
        )
        assert row["parameters"]["geometry.dp"] == 6.0
    assert sorted(p.name for p in (out / "sims").iterdir()) == [
        "00000.zarr",
        "00001.zarr",
        "00002.zarr",
    ]


def test_rerun_skips_complete_simulations(built, no_cluster):
    out, _, _ = built
    before = _manifest_state(out)
    summary = build_dataset(None, out, **TINY)  # the recorded spec and seed
    assert no_cluster == []  # no Dask client or cluster was started
    assert (summary.skipped, summary.ran) == (3, 0)
    assert _manifest_state(out) == before


def test_a_build_with_work_left_asks_for_a_client(tmp_path, no_cluster):
    """The other side of the reruns above: the observed factory is the one a build uses."""
    with pytest.raises(AssertionError, match="was started"):
        build_dataset(tiny_spec(1), tmp_path / "ds", **TINY)
    assert no_cluster == [(None, 2)]  # (scheduler, workers): a LocalCluster of 2


def test_changed_spec_seed_or_override_refused(built):
    out, _, _ = built
    with pytest.raises(Mech2epError, match=r"dataset\.json.*different spec"):
        build_dataset(tiny_spec(3, scar=True), out, **TINY)
    with pytest.raises(Mech2epError, match="--seed 0, not 1"):
        build_dataset(None, out, seed=1)
    with pytest.raises(Mech2epError, match="--dp"):
        build_dataset(None, out, dp=4.0)


def test_info_counts_and_png(built, tmp_path):
    out, _, _ = built
    info = dataset_info(out)
    assert info["complete"] == 3 and info["failed"] == 0 and info["missing"] == []
    assert {(c["model"], c["protocol"]) for c in info["counts"]} == {
        ("AP", "S1"),
        ("AP", "S1S2"),
        ("FK", "S1"),
    }
    assert info["disk_bytes"] > 0 and info["frames"] >= 3
    png = tmp_path / "hist.png"
    result = CliRunner().invoke(app, ["dataset", "info", str(out), "--png", str(png)])
    assert result.exit_code == 0, result.output
    assert "AP" in result.output and png.read_bytes()[:4] == b"\x89PNG"


def test_worker_exception_is_a_failed_row_then_retried(tmp_path, monkeypatch):
    """A task that raises on the worker fails its row only; a rerun retries it."""
    from distributed import LocalCluster

    import mech2ep.data.simulation as simulation

    original = simulation.build_heart

    def flaky(config):
        if config.electrophysiology.protocol == "S1S2":  # index 1
            raise RuntimeError("worker exploded\nsecond line")
        return original(config)

    monkeypatch.setattr(simulation, "build_heart", flaky)
    out = tmp_path / "ds"
    # threads in this process, so the patched function is what the worker calls
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        summary = build_dataset(tiny_spec(2), out, scheduler=cluster.scheduler_address, **TINY)
        assert (summary.completed, summary.failed) == (1, 1)
        failed = json.loads((out / row_name(1)).read_text())
        assert failed["status"] == "failed"
        assert failed["error"] == "RuntimeError: worker exploded"
        assert failed["failure"] == "deterministic"  # the task raised: a rerun repeats it
        assert not (out / store_name(1)).exists()
        assert dataset_info(out)["failures"] == [{"index": 1, "error": failed["error"]}]
        kept = _manifest_state(out)["00000.json"]

        monkeypatch.setattr(simulation, "build_heart", original)
        again = build_dataset(None, out, scheduler=cluster.scheduler_address)
    assert (again.skipped, again.ran, again.completed) == (1, 1, 1)
    assert _manifest_state(out)["00000.json"] == kept
    assert json.loads((out / row_name(1)).read_text())["status"] == "complete"


def _crash_s1s2_tasks(first_row: str) -> None:
    """Run on a worker process: its next S1–S2 simulation kills the process outright, once
    the client has the other simulation's row (whichever task the worker started first)."""
    import mech2ep.data.simulation as simulation

    original = simulation.build_heart

    def crash(config):
        if config.electrophysiology.protocol == "S1S2":
            deadline = time.monotonic() + 120
            while not Path(first_row).exists() and time.monotonic() < deadline:
                time.sleep(0.05)
            os._exit(3)  # no exception, no cleanup: the worker process is gone
        return original(config)

    simulation.build_heart = crash


def test_a_worker_process_crash_fails_that_task_only(tmp_path):
    """A worker that dies mid-task (KilledWorker) fails that row; the build goes on."""
    import dask
    from distributed import Client, LocalCluster

    out = tmp_path / "ds"
    # No retries (the default is 3). Dask charges a worker's death to every task assigned to it,
    # running or waiting; both tasks run at once on two threads and the crash waits until the
    # client has written the other one's row, so only the crashing task is charged whatever
    # the order.
    settings = {"distributed.scheduler.allowed-failures": 0}
    with (
        dask.config.set(settings),
        LocalCluster(
            n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None
        ) as cluster,
    ):
        with Client(cluster) as client:
            client.run(_crash_s1s2_tasks, str(out / row_name(0)))
        summary = build_dataset(tiny_spec(2), out, scheduler=cluster.scheduler_address, **TINY)
    assert (summary.completed, summary.failed) == (1, 1)
    row = json.loads((out / row_name(1)).read_text())
    assert row["status"] == "failed" and "KilledWorker" in row["error"]
    assert row["failure"] == "transient"  # the worker died: a rerun may succeed
    assert "\n" not in row["error"]
    assert not (out / store_name(1)).exists()
    assert json.loads((out / row_name(0)).read_text())["status"] == "complete"
    assert [p.name for p in (out / "sims").iterdir()] == ["00000.zarr"]  # no half store


@pytest.mark.slow
def test_sigterm_of_the_client_leaves_only_complete_stores(tmp_path):
    """SIGTERM: futures cancelled, cluster closed, temporary stores removed, exit 130."""
    out = tmp_path / "ds"
    command = [sys.executable, "-m", "mech2ep", "dataset", "build", "--out", str(out)]
    # n 3: draw 3 (FK reentry) asks for a calibrated speed dp 6 cannot reach, refused up front
    command += ["--n", "3", "--dp", "6", "--duration", "40", "--workers", "2"]
    proc = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )
    try:
        deadline = time.monotonic() + 120
        while not list((out / "sims").glob("[0-9]*.zarr")):
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        proc.wait(60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130
    entries = list((out / "sims").iterdir())
    assert not [e for e in entries if e.name.startswith(".")]
    for entry in entries:
        open_store(entry)


def test_dataset_samples_renders_a_png(built, tmp_path):
    from stores import write_store

    out, _, _ = built  # its 20 ms simulations are shorter than one 6-frame window
    result = CliRunner().invoke(
        app, ["dataset", "samples", str(out), "--png", str(tmp_path / "a.png")]
    )
    assert result.exit_code == 1 and "6 frames" in str(result.exception)
    directory = tmp_path / "ds"
    write_store(directory / "sims" / "00000.zarr", frames=8)
    png = tmp_path / "samples.png"
    result = CliRunner().invoke(
        app, ["dataset", "samples", str(directory), "--png", str(png), "--n", "2"]
    )
    assert result.exit_code == 0, result.output
    assert "2 of 3 samples" in result.output and png.read_bytes()[:4] == b"\x89PNG"

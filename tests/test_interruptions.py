"""Interruptions (issue 15.6): SIGKILL of a dataset build's client or workers at seeded points
of its progress (issue 30: not after seeded wall-clock delays, which hit other points on a
faster or slower machine), two clients on one directory, SIGKILL of `train` mid-epoch and
of `simulate`.

Every process runs in its own session, so whatever it leaves alive is found and killed at the
end; the tests check that a killed client's workers exit on their own.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import psutil
import pytest
import torch
import yaml

from cli_run import mech2ep, mech2ep_in_process
from mech2ep.data.build import read_manifest, run_simulation, simulation_config
from mech2ep.data.lock import LOCK, build_lock
from mech2ep.data.spec import parse_spec, spec_to_yaml
from mech2ep.data.store import open_store
from mech2ep.nn.checkpoint import load, read_checkpoint
from mech2ep.nn.training import TrainConfig, train
from waves import write_wave_store

CLI = [sys.executable, "-m", "mech2ep"]
TINY = ["--dp", "6", "--duration", "40", "--workers", "2"]


def _launch(args: list[str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [*CLI, *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def _wait_for(condition: Callable[[], bool], proc: subprocess.Popen[bytes], what: str) -> None:
    deadline = time.monotonic() + 120
    while not condition():
        assert proc.poll() is None, f"the process ended before {what}"
        assert time.monotonic() < deadline, f"no {what} after 120 s"
        time.sleep(0.02)


def _session_alive(sid: int) -> list[psutil.Process]:
    alive = []
    for p in psutil.process_iter():
        try:
            if os.getsid(p.pid) == sid and p.status() != psutil.STATUS_ZOMBIE:
                alive.append(p)
        except (ProcessLookupError, psutil.Error):
            continue
    return alive


def _reap(proc: subprocess.Popen[bytes], grace: float = 15.0) -> bool:
    """Wait for the process and everything of its session; True if they all ended by
    themselves within ``grace`` seconds (the rest is killed)."""
    if proc.poll() is None:
        proc.wait(120)
    deadline = time.monotonic() + grace
    while _session_alive(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = _session_alive(proc.pid)
    for p in left:
        p.kill()
    return not left


def _workers(proc: subprocess.Popen[bytes]) -> list[psutil.Process]:
    try:
        children = psutil.Process(proc.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []
    return [c for c in children if "spawn_main" in " ".join(c.cmdline())]


def _digest(store: Path) -> str:
    """A checksum of a store's reference and frame arrays (not its timing attributes)."""
    group = open_store(store).group
    h = hashlib.sha256()
    for name in sorted(_array_names(group)):
        h.update(name.encode())
        h.update(np.ascontiguousarray(group[name][...]).tobytes())
    return h.hexdigest()


def _array_names(group: object, prefix: str = "") -> list[str]:
    names = []
    for key, member in group.members():  # type: ignore[attr-defined]
        path = f"{prefix}{key}"
        names += _array_names(member, f"{path}/") if hasattr(member, "members") else [path]
    return names


def _state(out: Path) -> dict[int, tuple[dict[str, object], str]]:
    """(parameters, frame checksum) of every complete simulation, by index."""
    rows = {r["index"]: r for r in read_manifest(out) if r["status"] == "complete"}
    return {i: (r["parameters"], _digest(out / r["store"])) for i, r in sorted(rows.items())}


def _check_no_damage(out: Path) -> dict[str, float]:
    """Every final-named store is complete, and rows say complete only for those;
    ``{store: wall_s}``."""
    sims = out / "sims"
    walls = {}
    for store in sims.glob("[0-9]*.zarr") if sims.is_dir() else []:
        walls[store.name] = open_store(store).attrs["wall_s"]
    for row in read_manifest(out) if (out / "manifest").is_dir() else []:
        if row["status"] == "complete":
            assert row["store"].split("/")[-1] in walls, row
    return walls


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "spec.yaml"
    path.write_text(spec_to_yaml(parse_spec({"n": 3})))
    return path


@pytest.fixture(scope="module")
def reference(spec_file: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The same dataset's simulations run one by one in this process, as a build's tasks run
    them (the same configurations, the same task function), without any interruption."""
    out = tmp_path_factory.mktemp("reference")
    spec = parse_spec(yaml.safe_load(spec_file.read_text()))
    state = {}
    for i in range(spec.n):
        config = simulation_config(spec, 0, i, dp=6.0, duration=40.0).model_dump(mode="json")
        row = run_simulation(i, config, str(out / f"{i:05d}.zarr"))
        assert row["status"] == "complete", row
        state[i] = (row["parameters"], _digest(out / f"{i:05d}.zarr"))
    return state


def _temporaries(out: Path) -> set[str]:
    return {p.name for p in out.glob("sims/.*")}


def _finals(out: Path) -> set[str]:
    return {p.name for p in out.glob("sims/[0-9]*.zarr")}


def _event(out: Path, kind: str) -> Callable[[], bool]:
    """A condition that becomes true at a point of the build's own progress, counted from
    now (never from the wall clock, which runs at the machine's speed): ``started`` a new
    simulation's temporary store appears; ``frames`` some temporary store holds recorded
    frames (a simulation in mid-run); ``completed`` another store gets its final name."""
    before_temporary, before_final = _temporaries(out), _finals(out)
    if kind == "started":
        return lambda: bool(_temporaries(out) - before_temporary)
    if kind == "frames":
        return lambda: any(any(t.glob("frames/*/c/*")) for t in out.glob("sims/.*"))
    assert kind == "completed", kind
    return lambda: bool(_finals(out) - before_final)


EVENTS = ("started", "frames", "completed")


@pytest.mark.parametrize(
    "kills",
    [pytest.param(3, id="3-kills"), pytest.param(10, id="10-kills", marks=pytest.mark.slow)],
)
def test_sigkill_at_seeded_points_loses_nothing(
    kills: int, spec_file: Path, reference: dict, tmp_path: Path
) -> None:
    """Kill the client or one of its workers at seeded points of the build's progress
    (:func:`_event`), resume each time: no corrupt store, no completed simulation redone, no
    duplicate, the final dataset equal to an uninterrupted build's (manifest parameters and
    array checksums)."""
    out = tmp_path / "ds"
    args = ["dataset", "build", "--spec", str(spec_file), "--out", str(out), *TINY]
    rng = random.Random(kills)
    history = []
    for k in range(kills):
        kept = _check_no_damage(out)
        # the first kill is always mid-simulation, so every run has one of that kind
        event, victim = (
            EVENTS[1] if k == 0 else rng.choice(EVENTS),
            rng.choice(["client", "worker"]),
        )
        happened = _event(out, event)  # counted from before the launch
        proc = _launch(args)
        while proc.poll() is None and not happened():
            time.sleep(0.005)
        workers = _workers(proc) if victim == "worker" else []
        killed = "nothing (the build finished first)"
        if proc.poll() is None:
            (workers[0] if workers else psutil.Process(proc.pid)).kill()
            killed = "worker" if workers else "client"
        history.append((event, killed))
        assert _reap(proc), "processes of a killed build were still running 15 s later"
        after = _check_no_damage(out)
        assert {k: after[k] for k in kept} == kept  # completed stores stay, untouched
    assert history[0][1] != "nothing (the build finished first)", history

    for _ in range(2):  # failed rows (a worker killed three times) are retried by a rerun
        final = subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=600)
        assert final.returncode == 0, final.stderr
        if all(r["status"] == "complete" for r in read_manifest(out)):
            break
    names = sorted(p.name for p in (out / "sims").iterdir())
    assert names == [f"{i:05d}.zarr" for i in range(3)], (names, history)  # no leftovers
    rows = sorted(p.name for p in (out / "manifest").iterdir())
    assert rows == [f"{i:05d}.json" for i in range(3)]
    assert _state(out) == reference, history


def test_a_second_client_is_refused_and_a_killed_one_leaves_no_lock(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    first = _launch(["dataset", "build", "--out", str(out), "--n", "2", "--dp", "6",
                     "--duration", "3000", "--workers", "2"])  # fmt: skip
    try:
        _wait_for(lambda: any(out.glob("sims/.*")), first, "a temporary store")
        temporary = sorted(out.glob("sims/.*"))
        second = mech2ep("dataset", "build", "--out", str(out), "--dp", "6")
        assert second.returncode == 1
        assert len(second.stderr.strip().splitlines()) == 1 and "Traceback" not in second.stderr
        assert "another dataset build is writing" in second.stderr, second.stderr
        assert f"pid {first.pid} on" in second.stderr
        assert all(t.exists() for t in temporary)  # the refused client removed nothing
        assert json.loads((out / LOCK).read_text())["pid"] == first.pid
        first.kill()
    finally:
        _reap(first)
    with build_lock(out):  # non-blocking: it raises if the killed client still held it
        pass


def test_train_killed_mid_epoch_resumes_bit_identical(tmp_path: Path) -> None:
    data = tmp_path / "waves"
    for i in range(2):
        write_wave_store(data / "sims" / f"{i:05d}.zarr", seed=i, side=6, frames=30)
    common = ["--data", str(data), "--epochs", "2", "--batch-size", "2", "--seed", "3",
              "--samples-per-epoch", "400", "--no-augment"]  # fmt: skip
    settings = {"data": [str(data)], "epochs": 2, "batch_size": 2, "seed": 3,
                "samples_per_epoch": 400, "augment": False}  # fmt: skip
    train(TrainConfig.model_validate({**settings, "out": str(tmp_path / "whole")}))

    # SIGKILL from inside, after a seeded batch of epoch 2 (a kill after a fraction of epoch
    # 1's time missed epoch 2 on a machine whose load fell between the epochs)
    run = tmp_path / "killed"
    fraction = random.Random(0).uniform(0.15, 0.85)
    config = {**settings, "out": str(run)}
    killer = (
        "import os, signal\n"
        "from mech2ep.nn.training import TrainConfig, train\n"
        "def progress(epoch, done, total, samples):\n"
        f"    if epoch == 2 and done == max(1, int({fraction} * total)):\n"
        "        os.kill(os.getpid(), signal.SIGKILL)\n"
        f"train(TrainConfig.model_validate({config!r}), progress=progress)\n"
    )
    killed = subprocess.run([sys.executable, "-c", killer], capture_output=True, text=True)
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    assert read_checkpoint(run / "last.pt")["epoch"] == 1  # killed in epoch 2
    resumed = mech2ep("train", *common, "--out", str(run), "--resume")
    assert resumed.returncode == 0, resumed.stderr
    a, b = load(tmp_path / "whole" / "last.pt"), load(run / "last.pt")
    for (name, p), q in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        assert torch.equal(p, q), name


def test_simulate_killed_leaves_nothing_under_the_output_name(tmp_path: Path) -> None:
    out = tmp_path / "sim.zarr"
    args = ["simulate", "--dp", "6", "--duration", "3000", "--out", str(out)]
    proc = _launch(args)
    try:
        _wait_for(lambda: any(tmp_path.glob(".sim.zarr.*/frames")), proc, "a temporary store")
        proc.send_signal(signal.SIGKILL)
    finally:
        _reap(proc)
    assert not out.exists()
    assert len(list(tmp_path.glob(".sim.zarr.*"))) == 1  # its temporary store, hidden


def test_a_full_disk_while_writing_leaves_the_old_store_and_no_partial_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every zarr write after the first few fails with ENOSPC, as on a full disk (after 3:
    while the arrays are created; after 25: among the frames): one line naming the store,
    exit 1, the store already under --out intact, no temporary left."""
    import errno

    from zarr.storage import LocalStore

    out = tmp_path / "sim.zarr"
    args = ["simulate", "--no-mechanics", "--dp", "6", "--duration", "100", "--out", str(out)]
    assert mech2ep_in_process(*args).returncode == 0
    before = _digest(out)
    real_set = LocalStore.set
    for after_writes in (3, 25):
        writes = [0]

        async def full_disk_set(
            self: LocalStore,
            key: str,
            value: object,
            writes: list[int] = writes,
            limit: int = after_writes,
        ) -> None:
            writes[0] += 1
            if writes[0] > limit:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.root / key))
            await real_set(self, key, value)

        monkeypatch.setattr(LocalStore, "set", full_disk_set)
        result = mech2ep_in_process(*args, "--overwrite", "--seed", "5")
        monkeypatch.undo()
        assert writes[0] > after_writes  # the failure happened
        assert result.returncode == 1
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
        assert str(out) in lines[0] and "No space left on device" in lines[0]
        assert _digest(out) == before
        assert sorted(p.name for p in tmp_path.iterdir()) == ["sim.zarr"]

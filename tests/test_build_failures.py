"""`dataset build` that cannot or did not succeed (issue 30.4, 30.5): every argument, the spec's
heart file and its calibrated speeds are checked before anything is written, each refusal is
one line, and a batch with failed simulations exits 1, its advice by the kind of failure.

The refusals run through the console entry point in this process and start no Dask cluster
(the ``no_cluster`` fixture); the failed batches run on an in-process ``LocalCluster`` whose
simulations fail at once (a patched heart builder), so no simulation runs anywhere.
"""

from __future__ import annotations

import errno
import json
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from cli_run import mech2ep_in_process
from mech2ep.data.build import (
    DETERMINISTIC,
    TRANSIENT,
    build_dataset,
    failure_kind,
    row_failure,
)
from mech2ep.data.location import row_name
from mech2ep.data.spec import MAX_SIMULATIONS, parse_spec, spec_to_yaml
from mech2ep.errors import Mech2epError

TINY = ("--dp", "6", "--duration", "40")


def _snapshot(folder: Path) -> dict[str, tuple[bytes, int]]:
    """Every file under ``folder`` with its bytes and modification time."""
    return {
        str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _one_error_line(result: subprocess.CompletedProcess[str], *says: str) -> str:
    """The single stderr line of a refused command (no blank line, no traceback), checked to
    name each of ``says``."""
    lines = result.stderr.splitlines()
    assert result.returncode == 1, result.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    for word in says:
        assert word in lines[0], lines[0]
    return lines[0]


BAD_ARGUMENTS = [
    pytest.param(("--dp", "-1"), ("--dp -1", "above 0"), id="dp-negative"),
    pytest.param(("--dp", "0"), ("--dp 0",), id="dp-zero"),
    pytest.param(("--duration", "nan"), ("--duration nan", "finite"), id="duration-nan"),
    pytest.param(("--duration", "inf"), ("--duration inf", "finite"), id="duration-inf"),
    pytest.param(("--duration", "20"), ("--duration 20", "dt_save"), id="duration-below-dt-save"),
    pytest.param(("--n", "0"), ("--n 0", "at least 1"), id="n-zero"),
    pytest.param(("--n", str(MAX_SIMULATIONS + 1)), ("--n", "at most 100,000"), id="n-too-big"),
    pytest.param(("--seed", "-1"), ("--seed -1",), id="seed-negative"),
    pytest.param(("--workers", "0"), ("--workers 0",), id="workers-zero"),
]


@pytest.mark.parametrize(("args", "says"), BAD_ARGUMENTS)
def test_a_bad_argument_creates_nothing(tmp_path, no_cluster, args, says):
    out = tmp_path / "new" / "ds"
    result = mech2ep_in_process("dataset", "build", "--out", str(out), *TINY, *args)
    _one_error_line(result, *says)
    assert not (tmp_path / "new").exists() and no_cluster == []


@pytest.mark.parametrize(
    ("where", "says"),
    [("afile", "is a file, not a folder"), ("afile/ds", "afile is a file, not a folder")],
)
def test_an_out_that_is_no_folder_is_refused(tmp_path, no_cluster, where, says):
    (tmp_path / "afile").write_text("x\n")
    result = mech2ep_in_process("dataset", "build", "--out", str(tmp_path / where), *TINY)
    _one_error_line(result, "--out", says)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]
    assert (tmp_path / "afile").read_text() == "x\n"


def test_the_corrected_rerun_is_accepted(tmp_path, no_cluster):
    """The issue's case: --dp -1 once recorded itself, so --dp 6 was refused afterwards."""
    out = tmp_path / "ds"
    _one_error_line(mech2ep_in_process("dataset", "build", "--out", str(out), "--dp", "-1"))
    with pytest.raises(AssertionError, match="was started"):  # past every check, to the work
        build_dataset(parse_spec({"n": 1}), out, dp=6.0, duration=40.0)
    assert json.loads((out / "dataset.json").read_text())["overrides"] == {
        "dp": 6.0,
        "duration": 40.0,
    }


@pytest.fixture
def recorded(tmp_path: Path, no_cluster: list[tuple[object, ...]]) -> Path:
    """A dataset folder with its spec and record written (the build stopped at the cluster)."""
    out = tmp_path / "ds"
    with pytest.raises(AssertionError, match="was started"):
        build_dataset(parse_spec({"n": 2}), out, dp=6.0, duration=40.0)
    return out


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (("--dp", "nan"), ("--dp nan",)),
        (("--n", "0"), ("--n 0",)),
        (("--duration", "-5"), ("--duration -5",)),
        (("--n", str(MAX_SIMULATIONS + 1)), ("at most",)),
    ],
)
def test_a_bad_argument_leaves_a_dataset_unchanged(recorded, args, says):
    before = _snapshot(recorded)
    _one_error_line(mech2ep_in_process("dataset", "build", "--out", str(recorded), *args), *says)
    assert _snapshot(recorded) == before


def test_a_spec_beyond_the_bound_is_refused_at_once(tmp_path, no_cluster):
    spec = tmp_path / "huge.yaml"
    spec.write_text("n: 1000000000\n")
    out = tmp_path / "ds"
    result = mech2ep_in_process("dataset", "build", "--spec", str(spec), "--out", str(out))
    _one_error_line(result, "huge.yaml", "n = 1000000000", "100,000", "seeds")
    assert not out.exists()
    with pytest.raises(Mech2epError, match="at most 100,000"):
        parse_spec({"n": MAX_SIMULATIONS + 1})
    assert parse_spec({"n": MAX_SIMULATIONS}).n == MAX_SIMULATIONS


def _heart_files(folder: Path) -> dict[str, Path]:
    folder.mkdir()
    files = {
        "garbage": folder / "garbage.vtu",
        "empty": folder / "empty.vtu",
        "not-vtk": folder / "heart.txt",
        "missing": folder / "nowhere.vtu",
        "folder": folder / "a-folder.vtu",
    }
    files["garbage"].write_text("not a heart\n")
    files["empty"].write_bytes(b"")
    files["not-vtk"].write_text("x\n")
    files["folder"].mkdir()
    return files


@pytest.mark.parametrize("kind", ["garbage", "empty", "not-vtk", "missing", "folder"])
def test_an_unreadable_heart_file_is_refused_before_any_draw(tmp_path, no_cluster, capfd, kind):
    heart = _heart_files(tmp_path / "hearts")[kind]
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_to_yaml(parse_spec({"n": 2, "fixed": {"geometry.heart": str(heart)}})))
    out = tmp_path / "ds"
    result = mech2ep_in_process("dataset", "build", "--spec", str(spec), "--out", str(out), *TINY)
    _one_error_line(result, "fixed.geometry.heart", str(heart))
    assert not out.exists() and no_cluster == []
    assert capfd.readouterr().err == ""  # nothing from VTK on the descriptor either


@pytest.fixture
def unreachable_speeds(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    """Slab waves that always block (as FK's slowest calibrated wave does at dp 6 for every
    factor in the search's range), and a private calibration cache."""
    from mech2ep.sim import calibration

    monkeypatch.setenv("MECH2EP_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(calibration, "_slab_speed", lambda *args: 0.0)
    return tmp_path / "cache" / "calibration.json"


def test_an_unreachable_calibration_is_refused_before_any_work(
    tmp_path, no_cluster, monkeypatch, unreachable_speeds
):
    """The issue's case: the default spec at --dp 6 --n 4 calibrates FK's reentry (draw 3) to
    25 % of the continuum speed, which no factor reaches there; refused before anything is
    written, naming the model, spacing and spec key, and at once the next time (cached)."""
    from mech2ep.sim import calibration

    out = tmp_path / "ds"
    args = ("dataset", "build", "--out", str(out), "--n", "4", *TINY)
    line = _one_error_line(
        mech2ep_in_process(*args), "FK at dp 6 mm", "D 0.00625", "calibrate_cv (S1S2)"
    )
    assert "rerun" not in line and not out.exists() and no_cluster == []

    def measured(*args: object) -> float:
        raise AssertionError("a failed search was run again")

    monkeypatch.setattr(calibration, "_slab_speed", measured)
    assert _one_error_line(mech2ep_in_process(*args)) == line
    assert "v1:FK:dp=6:D=0.00625" in json.loads(unreachable_speeds.read_text())


def test_a_calibration_the_table_serves_runs_no_search(tmp_path, no_cluster, unreachable_speeds):
    """AP's reentry at dp 6 (draw 1) is in the shipped table: no slab run, on to the work."""
    with pytest.raises(AssertionError, match="was started"):
        build_dataset(parse_spec({"n": 2}), tmp_path / "ds", dp=6.0, duration=40.0)
    assert not unreachable_speeds.exists()


@pytest.fixture(scope="module")
def scheduler() -> Iterator[str]:
    """A LocalCluster of one thread in this process (patched functions reach its tasks)."""
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        dashboard_address=None,
        scheduler_kwargs={"dashboard_address": ":0"},  # its HTTP server: a free port
    ) as cluster:
        yield cluster.scheduler_address


def _failing_hearts(monkeypatch: pytest.MonkeyPatch, error: BaseException) -> None:
    import mech2ep.data.simulation as simulation

    def fail(config: object) -> None:
        raise error

    monkeypatch.setattr(simulation, "build_heart", fail)


def test_a_deterministic_failure_exits_1_without_rerun_advice(tmp_path, monkeypatch, scheduler):
    _failing_hearts(monkeypatch, Mech2epError("template 1: this heart cannot be generated"))
    out = tmp_path / "ds"
    args = ("dataset", "build", "--out", str(out), "--n", "1", "--scheduler", scheduler, *TINY)
    result = mech2ep_in_process(*args)
    assert result.returncode == 1, result.stderr
    lines = result.stderr.splitlines()
    assert lines[0] == "failed 00000 (deterministic): template 1: this heart cannot be generated"
    assert len(lines) == 2 and lines[1].startswith("error: 1 of 1 simulations failed")
    assert "fail the same way" in lines[1] and "--allow-failures" in lines[1]
    assert "rerun the same command" not in result.stderr
    row = json.loads((out / row_name(0)).read_text())
    assert (row["status"], row["failure"]) == ("failed", DETERMINISTIC)

    accepted = mech2ep_in_process(*args, "--allow-failures")  # retried, fails again, exit 0
    assert accepted.returncode == 0, accepted.stderr
    assert accepted.stderr.splitlines()[-1].endswith("accepted (--allow-failures)")


def test_a_transient_failure_exits_1_and_advises_a_rerun(tmp_path, monkeypatch, scheduler):
    _failing_hearts(monkeypatch, MemoryError())
    out = tmp_path / "ds"
    args = ("dataset", "build", "--out", str(out), "--n", "1", "--scheduler", scheduler, *TINY)
    result = mech2ep_in_process(*args)
    assert result.returncode == 1, result.stderr
    lines = result.stderr.splitlines()
    assert lines[0] == "failed 00000 (transient): MemoryError"
    assert len(lines) == 2 and "1 transient" in lines[1]
    assert "rerun the same command to retry them" in lines[1]
    assert json.loads((out / row_name(0)).read_text())["failure"] == TRANSIENT


class KilledWorker(Exception):
    """Named as Dask's: the kind is told by the type's name, without importing Dask."""


@pytest.mark.parametrize(
    ("error", "kind"),
    [
        (Mech2epError("no factor reached the continuum speed"), DETERMINISTIC),
        (RuntimeError("a numerical bug"), DETERMINISTIC),
        (FileNotFoundError(errno.ENOENT, "no such file"), DETERMINISTIC),
        (OSError("This file was not able to be automatically read by pyvista."), DETERMINISTIC),
        (MemoryError(), TRANSIENT),
        (TimeoutError(), TRANSIENT),
        (ConnectionResetError(), TRANSIENT),
        (OSError(errno.ENOSPC, "No space left on device"), TRANSIENT),
        (KilledWorker("worker died 3 times"), TRANSIENT),
    ],
)
def test_failure_kinds(error, kind):
    assert failure_kind(error) == kind


def test_wall_limit_is_transient():
    from mech2ep.errors import WallLimitReached

    assert failure_kind(WallLimitReached(10.0, 50.0, 100.0)) == TRANSIENT


def test_rows_written_before_kinds_were_recorded():
    assert row_failure({"status": "complete"}) is None
    assert row_failure({"status": "failed", "error": "KilledWorker: ('x', ...)"}) == TRANSIENT
    assert row_failure({"status": "failed", "error": "speed calibration of FK"}) == DETERMINISTIC
    assert row_failure({"status": "failed", "failure": TRANSIENT, "error": "x"}) == TRANSIENT

"""Dataset builds to fsspec URLs: file:// on Dask workers, the upload order in memory://."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import fsspec
import pytest
from typer.testing import CliRunner

from cli_run import mech2ep
from mech2ep.cli.main import app
from mech2ep.data.build import build_dataset, dataset_info, read_manifest
from mech2ep.data.location import UrlDir
from mech2ep.data.remote import ROOT, upload_store
from mech2ep.data.spec import parse_spec
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError
from stores import write_store

TINY = {"dp": 6.0, "duration": 40.0}  # as tests/test_build.py


@pytest.fixture
def memory_root(tmp_path):
    """A fresh folder of fsspec's in-memory filesystem (shared by this process only)."""
    fs = fsspec.filesystem("memory")
    root = f"/{tmp_path.name}"
    yield fs, root
    if fs.exists(root):
        fs.rm(root, recursive=True)


def _recording(monkeypatch, fs, fail_after: int | None = None) -> list[str]:
    """Record every file that reaches ``fs`` (put_file, pipe_file), optionally failing."""
    order: list[str] = []
    for method in ("put_file", "pipe_file"):
        original = getattr(fs, method)

        def wrapper(path1, *args, _original=original, _method=method, **kwargs):
            target = path1 if _method == "pipe_file" else args[0]
            if fail_after is not None and len(order) >= fail_after:
                raise ConnectionError("the network went away")
            order.append(str(target))
            return _original(path1, *args, **kwargs)

        monkeypatch.setattr(fs, method, wrapper)
    return order


def test_upload_puts_the_root_zarr_json_last(tmp_path, memory_root, monkeypatch):
    fs, root = memory_root
    local = write_store(tmp_path / "00000.zarr")
    files = sorted(p.relative_to(local).as_posix() for p in local.rglob("*") if p.is_file())
    order = _recording(monkeypatch, fs)
    upload_store(local, fs, f"{root}/sims/00000.zarr")
    assert order[-1] == f"{root}/sims/00000.zarr/{ROOT}"
    assert sorted(p.split("/00000.zarr/", 1)[1] for p in order) == files
    assert len(files) > 5 and f"{root}/sims/00000.zarr/frames/{ROOT}" in order[:-1]
    store = open_store(f"memory://{root}/sims/00000.zarr")
    assert store.attrs["status"] == "complete" and store.time.shape == (4,)


def test_files_deleted_during_an_upload_are_put_again_before_the_root(
    tmp_path, memory_root, monkeypatch
):
    """A rerun elsewhere deleting the partial store mid-upload: no root over missing files."""
    fs, root = memory_root
    local = write_store(tmp_path / "00002.zarr")
    remote = f"{root}/sims/00002.zarr"
    original = fs.put_file
    calls = []

    def put_file(lpath, rpath, *args, **kwargs):
        calls.append(rpath)
        if len(calls) == 4:
            fs.rm(remote, recursive=True)  # the other build's discard of a "partial" store
        return original(lpath, rpath, *args, **kwargs)

    monkeypatch.setattr(fs, "put_file", put_file)
    upload_store(local, fs, remote)
    files = {p.relative_to(local).as_posix() for p in local.rglob("*") if p.is_file()}
    assert {f[len(remote) + 1 :] for f in fs.find(remote)} == files
    assert len(calls) > len(files) - 1  # the three deleted files were put again
    assert open_store(f"memory://{remote}").attrs["status"] == "complete"


def test_an_interrupted_upload_is_no_store_and_a_rerun_discards_it(
    tmp_path, memory_root, monkeypatch
):
    fs, root = memory_root
    local = write_store(tmp_path / "00001.zarr")
    _recording(monkeypatch, fs, fail_after=3)
    with pytest.raises(ConnectionError):
        upload_store(local, fs, f"{root}/sims/00001.zarr")
    monkeypatch.undo()
    assert len(fs.find(f"{root}/sims/00001.zarr")) == 3
    assert not fs.exists(f"{root}/sims/00001.zarr/{ROOT}")
    with pytest.raises(Mech2epError, match="not a simulation store"):
        open_store(f"memory://{root}/sims/00001.zarr")

    target = UrlDir(f"memory://{root}")
    fs.pipe_file(f"{root}/dataset.json", json.dumps({"n": 2, "seed": 0}).encode())
    info = dataset_info(f"memory://{root}")
    assert info["leftovers"] == 1 and info["complete"] == 0 and info["missing"] == [0, 1]
    target.remove_leftovers()
    assert 1 in target.store_candidates(2) and 0 not in target.store_candidates(2)
    target.discard_store(1)
    assert not fs.exists(f"{root}/sims/00001.zarr")


def test_unusable_urls_are_one_line_errors():
    result = mech2ep("dataset", "build", "--out", "nosuchproto://bucket/ds", "--n", "1")
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == [
        "error: nosuchproto://bucket/ds: unsupported URL protocol 'nosuchproto' (not an fsspec "
        "protocol; use a local path, file://, s3://, gcs://, az://, ...)"
    ]
    with pytest.raises(Mech2epError, match="memory:// is private to each process"):
        build_dataset(None, "memory://ds")
    if importlib.util.find_spec("s3fs") is None:
        with pytest.raises(Mech2epError, match=r"s3://bucket/ds: .*pip install s3fs"):
            build_dataset(None, "s3://bucket/ds")


@pytest.fixture(scope="module")
def url_built(tmp_path_factory):
    """Two tiny simulations built to a file:// URL on a 2-worker LocalCluster."""
    path = tmp_path_factory.mktemp("url") / "ds"
    url = path.as_uri()
    summary = build_dataset(parse_spec({"n": 2}), url, seed=0, workers=2, **TINY)
    return path, url, summary


def test_build_to_a_url_writes_every_store_and_row(url_built):
    path, url, summary = url_built
    assert url.startswith("file:///") and summary.out == url
    assert (summary.ran, summary.completed, summary.failed, summary.skipped) == (2, 2, 0, 0)
    assert json.loads((path / "dataset.json").read_text())["overrides"] == TINY
    assert (path / "spec.yaml").exists()
    assert [r["status"] for r in read_manifest(url)] == ["complete", "complete"]
    assert sorted(p.name for p in (path / "sims").iterdir()) == ["00000.zarr", "00001.zarr"]
    assert sorted(p.name for p in (path / "manifest").iterdir()) == ["00000.json", "00001.json"]
    for i in range(2):
        assert open_store(f"{url}/sims/{i:05d}.zarr").attrs["status"] == "complete"
        assert open_store(path / "sims" / f"{i:05d}.zarr").attrs["config"]["geometry"]["dp"] == 6


def test_rerun_to_a_url_skips_complete_simulations(url_built, no_cluster):
    path, url, _ = url_built
    before = {p.name: p.stat().st_mtime_ns for p in (path / "manifest").iterdir()}
    summary = build_dataset(None, url, **TINY)
    assert no_cluster == []  # no Dask client or cluster was started
    assert (summary.skipped, summary.ran) == (2, 0)
    assert {p.name: p.stat().st_mtime_ns for p in (path / "manifest").iterdir()} == before
    with pytest.raises(Mech2epError, match="--seed 0, not 3"):
        build_dataset(None, url, seed=3)


def test_dataset_info_on_a_url(url_built):
    path, url, _ = url_built
    info = dataset_info(url)
    assert info["out"] == url and info["complete"] == 2 and info["failed"] == 0
    assert info["leftovers"] == 0 and info["disk_bytes"] == dataset_info(path)["disk_bytes"] > 0
    result = CliRunner().invoke(app, ["dataset", "info", url])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert f"dataset {url}" in lines and "2 of 2 complete (seed 0)" in lines


def test_a_partial_remote_store_is_absent_and_rebuilt(url_built):
    """A store whose upload stopped before its root zarr.json is rebuilt by the rerun."""
    path, url, _ = url_built
    kept = open_store(path / "sims" / "00000.zarr").attrs["wall_s"]
    (path / "sims" / "00001.zarr" / ROOT).unlink()  # the upload died before its last put
    with pytest.raises(Mech2epError):
        open_store(f"{url}/sims/00001.zarr")
    info = dataset_info(url)
    assert info["complete"] == 1 and info["leftovers"] == 1

    summary = build_dataset(None, url, workers=2)
    assert (summary.skipped, summary.ran, summary.completed) == (1, 1, 1)
    assert open_store(f"{url}/sims/00001.zarr").attrs["status"] == "complete"
    assert open_store(f"{url}/sims/00000.zarr").attrs["wall_s"] == kept
    assert dataset_info(url)["complete"] == 2 and dataset_info(url)["leftovers"] == 0
    assert not [p for p in Path(path).rglob(".*")]  # no temporary files left behind

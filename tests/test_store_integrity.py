"""Damage from outside a store (issue 30 item 5): its integrity record, the check on open,
``mech2ep dataset verify``, a build resume, and one-line errors from every reader.

A store records the size and CRC-32 of each of its files when it is finished
(:mod:`mech2ep.data.integrity`). Measured on a store of dp-3 size (5,952 particles, 100 frames
with positions, 216 files, 6.8 MB; 2 shared cores): the cheap check on open takes 1.1 ms
(median of 30), of 15.8 ms for the whole ``open_store`` (Zarr's own opening of the arrays'
metadata: 11.6 ms); the record is 9.8 kB of the root ``zarr.json`` and costs 22 ms when a store
is finished (its bytes are read back once); ``dataset verify`` of that store (every CRC) takes
18 ms. No timing is asserted here (tests must not depend on the machine's speed); what makes
the check cheap is asserted instead: it reads metadata files only, never a chunk.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from cli_run import mech2ep_in_process
from mech2ep.data.integrity import RECORD_KEY, StoreFiles, verify_store
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError
from waves import write_wave_store

VOLTAGE_CHUNK = "frames/voltage/c/5/0"  # frame 5: the target of the first window


def strip_record(store: Path) -> Path:
    """Make ``store`` look written before records were kept (no integrity record)."""
    root = store / "zarr.json"
    meta = json.loads(root.read_text())
    meta["attributes"].pop(RECORD_KEY)
    root.write_text(json.dumps(meta))
    return store


# --- the kinds of damage --------------------------------------------------------------------


def delete_chunk(store: Path) -> None:
    (store / VOLTAGE_CHUNK).unlink()


def cut_chunk_in_half(store: Path) -> None:
    chunk = store / VOLTAGE_CHUNK
    data = chunk.read_bytes()
    chunk.write_bytes(data[: len(data) // 2])


def zero_chunk(store: Path) -> None:
    """The same size, other bytes: passes the size check, fails to decode."""
    chunk = store / VOLTAGE_CHUNK
    chunk.write_bytes(bytes(chunk.stat().st_size))


def flip_a_byte(store: Path) -> None:
    """One byte changed near the end, the size kept."""
    chunk = store / VOLTAGE_CHUNK
    data = bytearray(chunk.read_bytes())
    data[-5] ^= 0xFF
    chunk.write_bytes(bytes(data))


def unknown_dtype(store: Path) -> None:
    meta = store / "frames/voltage/zarr.json"
    data = json.loads(meta.read_text())
    data["data_type"] = "float99"
    meta.write_text(json.dumps(data))


def truncate_metadata(store: Path) -> None:
    meta = store / "frames/voltage/zarr.json"
    text = meta.read_text()
    meta.write_text(text[: len(text) // 2])


class _Payload:
    """Unpickling this object would create the file ``target`` (the code that must not run)."""

    def __init__(self, target: str) -> None:
        self.target = target

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (Path.touch, (self.target,))  # type: ignore[return-value]


def pickle_codec(store: Path) -> None:
    """``frames/voltage`` replaced by a Zarr v2 array whose filter is ``pickle`` and whose
    chunks are pickles that would create ``<store>.ran`` when loaded."""
    folder = store / "frames/voltage"
    shape = json.loads((folder / "zarr.json").read_text())["shape"]
    shutil.rmtree(folder)
    folder.mkdir()
    meta = {
        "zarr_format": 2,
        "shape": shape,
        "chunks": [1, shape[1]],
        "dtype": "<f2",
        "compressor": None,
        "fill_value": 0,
        "filters": [{"id": "pickle", "protocol": 5}],
        "order": "C",
        "dimension_separator": ".",
    }
    (folder / ".zarray").write_text(json.dumps(meta))
    for k in range(shape[0]):
        (folder / f"{k}.0").write_bytes(pickle.dumps(_Payload(f"{store}.ran")))


#: (damage, words its message has besides the store and array)
DAMAGE: dict[str, tuple[Callable[[Path], None], str]] = {
    "chunk-deleted": (delete_chunk, "chunk 5.0 is missing"),
    "chunk-cut-in-half": (cut_chunk_in_half, "chunk 5.0 is damaged"),
    "chunk-zeroed": (zero_chunk, "chunk 5.0 is damaged"),
    "dtype-unknown": (unknown_dtype, "float99"),
    "metadata-truncated": (truncate_metadata, "not valid JSON"),
    "pickle-codec": (pickle_codec, "'pickle'"),
}
#: What a store without a record can still tell: all but a deleted chunk (read as fill value).
UNRECORDED = [name for name in DAMAGE if name != "chunk-deleted"]


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A wave store (6³ points, 8 frames) and a tiny model's checkpoint beside it."""
    from mech2ep.nn.checkpoint import save_checkpoint
    from mech2ep.nn.model import Mech2epModel, ModelConfig
    from mech2ep.nn.network import network_config

    d = tmp_path_factory.mktemp("integrity")
    write_wave_store(d / "good.zarr", seed=0, side=6, frames=8)
    write_wave_store(d / "other.zarr", seed=1, side=6, frames=8)
    tiny = Mech2epModel(ModelConfig(network=network_config("tiny"), voxel_size=2.0))
    save_checkpoint(d / "tiny.pt", tiny)
    return d


def damaged_copy(pristine: Path, where: Path, kind: str, *, recorded: bool = True) -> Path:
    """A copy of the pristine store at ``where``, damaged in the way ``kind`` names."""
    shutil.copytree(pristine / "good.zarr", where)
    if not recorded:
        strip_record(where)
    DAMAGE[kind][0](where)
    return where


# --- the record and the check on open ---------------------------------------------------------


def test_a_finished_store_records_every_file_but_its_root(pristine: Path) -> None:
    store = pristine / "good.zarr"
    record = json.loads((store / "zarr.json").read_text())["attributes"][RECORD_KEY]
    files = {p.relative_to(store).as_posix(): p for p in store.rglob("*") if p.is_file()}
    assert set(record["files"]) == set(files) - {"zarr.json"}
    for name, value in record["files"].items():
        size, _crc = value.split()
        assert int(size) == files[name].stat().st_size
    assert record["chunks"]["frames/voltage"] == 8
    assert record["chunks"]["reference/scar"] == 0  # all false: no chunk written, none expected
    opened = open_store(store)
    assert opened.recorded and RECORD_KEY not in opened.attrs
    verdict = verify_store(store)
    assert (verdict.state, verdict.problems) == ("ok", [])


def test_the_check_on_open_refuses_a_missing_chunk(pristine: Path, tmp_path: Path) -> None:
    store = damaged_copy(pristine, tmp_path / "s.zarr", "chunk-deleted")
    with pytest.raises(Mech2epError) as caught:
        open_store(store)
    message = str(caught.value)
    assert message.startswith(str(store)) and "\n" not in message
    assert "array frames/voltage cannot be read: chunk 5.0 is missing" in message


def test_the_check_on_open_reads_metadata_only(pristine: Path, monkeypatch) -> None:
    """Cheap: sizes from ``stat``, and the files read are the arrays' and groups' metadata."""
    read: list[str] = []
    original = StoreFiles.read

    def recording(self: StoreFiles, names: list[str]) -> dict[str, bytes | None]:
        read.extend(names)
        return original(self, names)

    monkeypatch.setattr(StoreFiles, "read", recording)
    open_store(pristine / "good.zarr")
    assert read and all(name.endswith("zarr.json") for name in read)
    assert "frames/voltage/zarr.json" in read and not any("/c/" in name for name in read)


@pytest.mark.parametrize("kind", ["chunk-cut-in-half", "dtype-unknown", "metadata-truncated"])
def test_the_check_on_open_refuses_changed_files(pristine: Path, tmp_path: Path, kind: str) -> None:
    store = damaged_copy(pristine, tmp_path / "s.zarr", kind)
    with pytest.raises(Mech2epError, match="frames/voltage") as caught:
        open_store(store)
    assert DAMAGE[kind][1] in str(caught.value)


def test_a_chunk_that_does_not_decode_is_one_line_naming_it(pristine: Path, tmp_path: Path) -> None:
    store = open_store(damaged_copy(pristine, tmp_path / "s.zarr", "chunk-zeroed"))
    assert store.voltage(2).shape == (216,)  # the other chunks still read
    with pytest.raises(Mech2epError) as caught:
        store.voltage()
    assert str(caught.value) == (
        f"{tmp_path / 's.zarr'}: array frames/voltage cannot be read: "
        "chunk 5.0 is damaged (blosc decompression failed)"
    )


def test_a_store_without_a_record_opens_unverified(pristine: Path, tmp_path: Path) -> None:
    store = strip_record(shutil.copytree(pristine / "good.zarr", tmp_path / "old.zarr"))
    opened = open_store(store)
    assert not opened.recorded
    expected = open_store(pristine / "good.zarr")
    np.testing.assert_array_equal(opened.voltage(), expected.voltage())
    verdict = verify_store(store)
    assert verdict.state == "unverified" and "no integrity record" in verdict.line


@pytest.mark.parametrize("kind", UNRECORDED)
def test_a_store_without_a_record_still_refuses_damage(
    pristine: Path, tmp_path: Path, kind: str
) -> None:
    store = damaged_copy(pristine, tmp_path / "old.zarr", kind, recorded=False)
    with pytest.raises(Mech2epError, match="frames/voltage") as caught:
        opened = open_store(store)
        opened.voltage()
    assert DAMAGE[kind][1] in str(caught.value) and "\n" not in str(caught.value)


def test_the_pickle_codec_never_runs(pristine: Path, tmp_path: Path) -> None:
    for recorded in (True, False):
        store = damaged_copy(
            pristine, tmp_path / f"p{recorded}.zarr", "pickle-codec", recorded=recorded
        )
        with pytest.raises(Mech2epError, match="codec 'pickle'"):
            open_store(store)
        assert verify_store(store).state == "damaged"
        assert not Path(f"{store}.ran").exists()
    pickle.loads((store / "frames/voltage/0.0").read_bytes())  # the payload is live
    assert Path(f"{store}.ran").exists()


# --- dataset verify ---------------------------------------------------------------------------


@pytest.mark.parametrize("kind", [*DAMAGE, "byte-flipped", "chunk-added"])
def test_verify_finds_every_kind_of_damage(pristine: Path, tmp_path: Path, kind: str) -> None:
    store = tmp_path / "s.zarr"
    if kind == "byte-flipped":  # the same size: the CRC-32 tells, whether it decodes or not
        shutil.copytree(pristine / "good.zarr", store)
        flip_a_byte(store)
        words = "CRC-32 differs"
    elif kind == "chunk-added":  # a chunk the writer did not write (all fill value)
        shutil.copytree(pristine / "good.zarr", store)
        (store / "reference/scar/c").mkdir()
        (store / "reference/scar/c/0").write_bytes((store / VOLTAGE_CHUNK).read_bytes())
        words = "array reference/scar cannot be read: chunk 0 was not written with the store"
    else:
        damaged_copy(pristine, store, kind)
        words = DAMAGE[kind][1]
    verdict = verify_store(store)
    assert verdict.state == "damaged" and words in verdict.line, verdict.problems


def test_dataset_verify_lists_each_store_and_exits_1(pristine: Path, tmp_path: Path) -> None:
    sims = tmp_path / "ds" / "sims"
    shutil.copytree(pristine / "good.zarr", sims / "00000.zarr")
    damaged_copy(pristine, sims / "00001.zarr", "chunk-deleted")
    strip_record(shutil.copytree(pristine / "good.zarr", sims / "00002.zarr"))
    result = mech2ep_in_process("dataset", "verify", str(tmp_path / "ds"))
    assert result.returncode == 1, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("ok          sims/00000.zarr  ")
    assert lines[1] == (
        "damaged     sims/00001.zarr  array frames/voltage cannot be read: chunk 5.0 is missing"
    )
    assert lines[2].startswith("unverified  sims/00002.zarr  ")
    assert lines[3] == "3 stores: 1 ok, 1 unverified, 1 damaged"
    errors = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(errors) == 1 and errors[0].startswith("error: 1 of 3 stores")
    shutil.rmtree(sims / "00001.zarr")
    again = mech2ep_in_process("dataset", "verify", str(tmp_path / "ds"))
    assert again.returncode == 0 and again.stderr == "", again.stderr
    one = mech2ep_in_process("dataset", "verify", str(sims / "00000.zarr"))
    assert one.returncode == 0 and one.stdout.startswith(f"ok          {sims / '00000.zarr'}")


def test_a_remote_store_is_checked_through_fsspec(pristine: Path) -> None:
    import fsspec

    from mech2ep.data.remote import upload_store

    fs = fsspec.filesystem("memory")
    root = "/integrity-test"
    try:
        for name in ("00000.zarr", "00001.zarr"):
            upload_store(pristine / "good.zarr", fs, f"{root}/sims/{name}")
        fs.rm(f"{root}/sims/00001.zarr/{VOLTAGE_CHUNK}")
        assert open_store(f"memory://{root}/sims/00000.zarr").recorded
        with pytest.raises(Mech2epError, match=r"chunk 5\.0 is missing"):
            open_store(f"memory://{root}/sims/00001.zarr")
        result = mech2ep_in_process("dataset", "verify", f"memory://{root}")
        assert result.returncode == 1 and "00001.zarr" in result.stdout
        assert "1 ok, 0 unverified, 1 damaged" in result.stdout
    finally:
        fs.rm(root, recursive=True)


# --- the commands: one line naming the store and the array --------------------------------------


def _commands(d: Path, store: Path) -> dict[str, list[str]]:
    train_data = d / "train"
    train_data.mkdir(exist_ok=True)
    for name, source in (("00000.zarr", store), ("00001.zarr", d.parent / "other.zarr")):
        if not (train_data / name).exists():
            shutil.copytree(source, train_data / name)
    return {
        "predict": ["predict", "--model", str(d.parent / "tiny.pt"), "--input", str(store),
                    "--out", str(d / "pred.zarr")],
        "export": ["export", str(store), "--vtu", str(d / "vtu")],
        "evaluate": ["evaluate", "--model", str(d.parent / "tiny.pt"), "--mean", "0.5",
                     "--data", str(store), "--out", str(d / "report")],
        "train": ["train", "--data", str(train_data), "--out", str(d / "run"), "--size", "tiny",
                  "--epochs", "1", "--batch-size", "1", "--samples-per-epoch", "3",
                  "--val-fraction", "0.5"],
    }  # fmt: skip


def _one_line_naming(result: object, *words: str) -> None:
    out = result.stdout + result.stderr  # type: ignore[attr-defined]
    lines = [line for line in result.stderr.splitlines() if line.strip()]  # type: ignore[attr-defined]
    assert result.returncode == 1, out  # type: ignore[attr-defined]
    assert "Traceback" not in out, out
    assert len(lines) == 1 and lines[0].startswith("error: "), out
    for word in words:
        assert word in lines[0], (word, lines[0])


@pytest.mark.parametrize("command", ["predict", "export", "evaluate", "train"])
@pytest.mark.parametrize("kind", list(DAMAGE))
def test_every_reader_says_one_line(
    pristine: Path, tmp_path: Path, kind: str, command: str
) -> None:
    work = pristine / f"{kind}-{command}"
    store = damaged_copy(pristine, work / "bad.zarr", kind)
    result = mech2ep_in_process(*_commands(work, store)[command])
    name = "00000.zarr" if command == "train" else "bad.zarr"
    _one_line_naming(result, name, "frames/voltage", DAMAGE[kind][1])
    assert not Path(f"{store}.ran").exists()


@pytest.mark.parametrize("kind", UNRECORDED)
def test_a_reader_of_an_unrecorded_store_says_one_line(pristine: Path, kind: str) -> None:
    work = pristine / f"old-{kind}"
    store = damaged_copy(pristine, work / "bad.zarr", kind, recorded=False)
    result = mech2ep_in_process(*_commands(work, store)["predict"])
    _one_line_naming(result, "bad.zarr", "frames/voltage", DAMAGE[kind][1])


# --- a build resume ---------------------------------------------------------------------------


def test_a_resume_rebuilds_a_damaged_store(tmp_path: Path, monkeypatch) -> None:
    """A wave store stands in for each simulation; a deleted chunk makes ``dataset info``
    count the store failed and the rerun simulate it again."""
    from distributed import LocalCluster

    import mech2ep.data.simulation as simulation
    from mech2ep.data.build import build_dataset, dataset_info
    from mech2ep.data.spec import parse_spec

    simulated: list[str] = []

    def fake_simulation(heart: object, settings: object, out: Path, **_: object) -> Path:
        simulated.append(out.name)
        fresh = write_wave_store(out.with_name(f".{out.name}.new"), seed=len(simulated))
        if out.exists():
            shutil.rmtree(out)
        os.replace(fresh, out)
        return out

    monkeypatch.setattr(simulation, "build_heart", lambda settings: None)
    monkeypatch.setattr(simulation, "simulate_to_store", fake_simulation)
    out = tmp_path / "ds"
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        first = build_dataset(parse_spec({"n": 2}), out, scheduler=cluster.scheduler_address)
        assert (first.completed, first.failed) == (2, 0)
        delete_chunk(out / "sims" / "00001.zarr")
        info = dataset_info(out)
        assert info["complete"] == 1 and info["failures"][0]["index"] == 1
        assert "chunk 5.0 is missing" in info["failures"][0]["error"]
        again = build_dataset(None, out, scheduler=cluster.scheduler_address)
    assert (again.skipped, again.ran, again.completed) == (1, 1, 1)
    assert sorted(simulated) == ["00000.zarr", "00001.zarr", "00001.zarr"]
    assert verify_store(out / "sims" / "00001.zarr").state == "ok"
    assert dataset_info(out)["complete"] == 2

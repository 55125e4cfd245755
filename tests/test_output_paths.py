# ruff: noqa: E501  (the table reads best one case per line)
"""Every output option of every command refuses a bad place before any work (issue 30.3):
a file where a folder is needed, a folder this process cannot write into, and an existing
output (without --overwrite where the command has it; of the wrong kind where the output is
replaced by design). Each case: exit 1, one line on stderr naming the path, no traceback, and
nothing under the inputs' folder changed (no new file or folder, the old outputs untouched).

Outputs replaced by design (no --overwrite asked): geometry's heart and picture, every --png
and --mp4 (a picture or video is written beside its name and renamed over it), evaluate's
report folder (rewritten). For these the third case is an existing output of the other kind
(a folder where the file goes, a file where the folder goes).
"""

from __future__ import annotations

import os
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from cli_run import mech2ep_in_process
from mech2ep.cli.checks import check_output, made_folder, refuse_empty_config
from mech2ep.errors import Mech2epError
from waves import write_wave_store

#: The three bad places (the folder ``ro`` is chmod 0o500).
UNDER_A_FILE, UNWRITABLE, EXISTS = "under-a-file", "unwritable", "exists"


@dataclass(frozen=True)
class Case:
    """``command`` ``option`` given ``bad`` (one of the three places), the arguments run
    (``{d}``: the inputs' folder) and the path the error line must name."""

    command: str
    option: str
    bad: str
    args: tuple[str, ...]
    path: str

    @property
    def name(self) -> str:
        """The test id: command, option and bad place."""
        return f"{self.command.replace(' ', '-')}{self.option}-{self.bad}"


GEOMETRY = ("geometry", "--template", "1", "--seed", "1", "--dp", "3")
SIM = ("simulate", "--no-mechanics", "--dp", "6", "--duration", "100")
EXPORT = ("export", "{d}/waves/00000.zarr")
PREDICT = ("predict", "--model", "{d}/tiny.pt", "--input", "{d}/waves/00000.zarr")
EVALUATE = ("evaluate", "--model", "{d}/tiny.pt", "--mean", "0.5", "--data", "{d}/waves")
TRAIN = ("train", "--data", "{d}/waves", "--epochs", "1")
BUILD = ("dataset", "build", "--n", "2", "--dp", "6", "--duration", "40")
VERIFY_EP = ("verify", "ep", "--quick", "--model", "AP")
FEM = ("fem", "simulate", "--resolution", "very-low", "--duration", "40", "--no-mechanics")


def _case(command: str, option: str, bad: str, args: tuple[str, ...], path: str) -> Case:
    """The case that runs ``args`` with ``option path`` appended."""
    return Case(command, option, bad, (*args, option, path), path)


CASES = (
    _case("geometry", "--out", UNDER_A_FILE, GEOMETRY, "{d}/afile/o.vtu"),
    _case("geometry", "--out", UNWRITABLE, GEOMETRY, "{d}/ro/o.vtu"),
    _case("geometry", "--out", EXISTS, GEOMETRY, "{d}/adir.vtu"),
    _case("geometry", "--png", UNDER_A_FILE, (*GEOMETRY, "--out", "{d}/h.vtu"), "{d}/afile/h.png"),
    _case("geometry", "--png", UNWRITABLE, (*GEOMETRY, "--out", "{d}/h.vtu"), "{d}/ro/h.png"),
    _case("geometry", "--png", EXISTS, (*GEOMETRY, "--out", "{d}/h.vtu"), "{d}/adir.png"),
    _case("simulate", "--out", UNDER_A_FILE, SIM, "{d}/afile/s.zarr"),
    _case("simulate", "--out", UNWRITABLE, SIM, "{d}/ro/s.zarr"),
    _case("simulate", "--out", EXISTS, SIM, "{d}/old.zarr"),
    _case("export", "--vtu", UNDER_A_FILE, EXPORT, "{d}/afile/v"),
    _case("export", "--vtu", UNWRITABLE, EXPORT, "{d}/ro/v"),
    _case("export", "--vtu", EXISTS, EXPORT, "{d}/oldvtu"),
    _case("export", "--png", UNDER_A_FILE, EXPORT, "{d}/afile/x.png"),
    _case("export", "--png", UNWRITABLE, EXPORT, "{d}/ro/x.png"),
    _case("export", "--png", EXISTS, EXPORT, "{d}/adir.png"),
    _case("export", "--mp4", UNDER_A_FILE, EXPORT, "{d}/afile/x.mp4"),
    _case("export", "--mp4", UNWRITABLE, EXPORT, "{d}/ro/x.mp4"),
    _case("export", "--mp4", EXISTS, EXPORT, "{d}/adir.mp4"),
    _case("export", "--npz", UNDER_A_FILE, (*EXPORT, "--observe", "walls"), "{d}/afile/m.npz"),
    _case("export", "--npz", UNWRITABLE, (*EXPORT, "--observe", "walls"), "{d}/ro/m.npz"),
    _case("export", "--npz", EXISTS, (*EXPORT, "--observe", "walls"), "{d}/old.npz"),
    _case("predict", "--out", UNDER_A_FILE, PREDICT, "{d}/afile/p.zarr"),
    _case("predict", "--out", UNWRITABLE, PREDICT, "{d}/ro/p.zarr"),
    _case("predict", "--out", EXISTS, PREDICT, "{d}/old.zarr"),
    _case("predict", "--png", UNDER_A_FILE, (*PREDICT, "--out", "{d}/p.zarr"), "{d}/afile/p.png"),
    _case("predict", "--png", UNWRITABLE, (*PREDICT, "--out", "{d}/p.zarr"), "{d}/ro/p.png"),
    _case("predict", "--png", EXISTS, (*PREDICT, "--out", "{d}/p.zarr"), "{d}/adir.png"),
    _case("predict", "--activation-png", UNDER_A_FILE, (*PREDICT, "--out", "{d}/p.zarr"), "{d}/afile/a.png"),
    _case("predict", "--activation-png", UNWRITABLE, (*PREDICT, "--out", "{d}/p.zarr"), "{d}/ro/a.png"),
    _case("predict", "--activation-png", EXISTS, (*PREDICT, "--out", "{d}/p.zarr"), "{d}/adir.png"),
    _case("predict", "--mp4", UNDER_A_FILE, (*PREDICT, "--out", "{d}/p.zarr"), "{d}/afile/p.mp4"),
    _case("predict", "--mp4", UNWRITABLE, (*PREDICT, "--out", "{d}/p.zarr"), "{d}/ro/p.mp4"),
    _case("predict", "--mp4", EXISTS, (*PREDICT, "--out", "{d}/p.zarr"), "{d}/adir.mp4"),
    _case("evaluate", "--out", UNDER_A_FILE, EVALUATE, "{d}/afile/r"),
    _case("evaluate", "--out", UNWRITABLE, EVALUATE, "{d}/ro/r"),
    _case("evaluate", "--out", EXISTS, EVALUATE, "{d}/afile"),
    _case("train", "--out", UNDER_A_FILE, TRAIN, "{d}/afile/run"),
    _case("train", "--out", UNWRITABLE, TRAIN, "{d}/ro/run"),
    _case("train", "--out", EXISTS, TRAIN, "{d}/oldrun"),
    _case("model ship", "--out", UNDER_A_FILE, ("model", "ship", "{d}/tiny.pt"), "{d}/afile/m.pt"),
    _case("model ship", "--out", UNWRITABLE, ("model", "ship", "{d}/tiny.pt"), "{d}/ro/m.pt"),
    _case("model ship", "--out", EXISTS, ("model", "ship", "{d}/tiny.pt"), "{d}/old.pt"),
    _case("model calibrate", "--out", UNDER_A_FILE, ("model", "calibrate", "{d}/tiny.pt", "--data", "{d}/tiny.pt"), "{d}/afile/c.pt"),
    _case("model calibrate", "--out", UNWRITABLE, ("model", "calibrate", "{d}/tiny.pt", "--data", "{d}/tiny.pt"), "{d}/ro/c.pt"),
    _case("model calibrate", "--out", EXISTS, ("model", "calibrate", "{d}/tiny.pt", "--data", "{d}/tiny.pt"), "{d}/old.pt"),
    _case("model init", "--out", UNDER_A_FILE, ("model", "init"), "{d}/afile/m.pt"),
    _case("model init", "--out", UNWRITABLE, ("model", "init"), "{d}/ro/m.pt"),
    _case("model init", "--out", EXISTS, ("model", "init"), "{d}/old.pt"),
    _case("dataset build", "--out", UNDER_A_FILE, BUILD, "{d}/afile/ds"),
    _case("dataset build", "--out", UNWRITABLE, BUILD, "{d}/ro/ds"),
    _case("dataset build", "--out", EXISTS, BUILD, "{d}/afile"),
    _case("dataset info", "--png", UNDER_A_FILE, ("dataset", "info", "{d}/waves"), "{d}/afile/h.png"),
    _case("dataset info", "--png", UNWRITABLE, ("dataset", "info", "{d}/waves"), "{d}/ro/h.png"),
    _case("dataset info", "--png", EXISTS, ("dataset", "info", "{d}/waves"), "{d}/adir.png"),
    _case("dataset samples", "--png", UNDER_A_FILE, ("dataset", "samples", "{d}/waves"), "{d}/afile/s.png"),
    _case("dataset samples", "--png", UNWRITABLE, ("dataset", "samples", "{d}/waves"), "{d}/ro/s.png"),
    _case("dataset samples", "--png", EXISTS, ("dataset", "samples", "{d}/waves"), "{d}/adir.png"),
    _case("verify ep", "--json", UNDER_A_FILE, VERIFY_EP, "{d}/afile/v.json"),
    _case("verify ep", "--json", UNWRITABLE, VERIFY_EP, "{d}/ro/v.json"),
    _case("verify ep", "--json", EXISTS, VERIFY_EP, "{d}/adir.png"),
    _case("verify mechanics", "--json", UNDER_A_FILE, ("verify", "mechanics", "--quick"), "{d}/afile/v.json"),
    _case("verify mechanics", "--json", UNWRITABLE, ("verify", "mechanics", "--quick"), "{d}/ro/v.json"),
    _case("verify mechanics", "--json", EXISTS, ("verify", "mechanics", "--quick"), "{d}/adir.png"),
    _case("fem simulate", "--out", UNDER_A_FILE, FEM, "{d}/afile/f.zarr"),
    _case("fem simulate", "--out", UNWRITABLE, FEM, "{d}/ro/f.zarr"),
    _case("fem simulate", "--out", EXISTS, FEM, "{d}/old.zarr"),
    _case("verify fem", "--json", UNDER_A_FILE, ("verify", "fem", "--quick"), "{d}/afile/v.json"),
    _case("verify fem", "--json", UNWRITABLE, ("verify", "fem", "--quick"), "{d}/ro/v.json"),
    _case("verify fem", "--json", EXISTS, ("verify", "fem", "--quick"), "{d}/adir.png"),
)  # fmt: skip

#: Output options whose checks live in modules this table does not cover yet, and why.
ELSEWHERE: dict[tuple[str, str], str] = {}

#: Parameters (by name) that name a place to write, and those that name a file to read: a
#: new path parameter must be put in one of them (and, if an output, get its cases).
OUTPUT_PARAMETERS = {"out", "png", "activation_png", "mp4", "vtu", "json_path", "npz"}
INPUT_PATH_PARAMETERS = {
    "config",
    "heart",
    "surface",
    "mesh",
    "spec",
    "checkpoint",
    "directory",
    "points",
}


def _inputs(d: Path) -> None:
    """The bad places and the tiny inputs the commands need up to their checks."""
    from mech2ep.nn.checkpoint import save_checkpoint
    from mech2ep.nn.model import Mech2epModel, ModelConfig
    from mech2ep.nn.network import network_config

    (d / "afile").write_text("a file, not a folder\n")
    (d / "ro").mkdir()
    for folder in ("adir.vtu", "adir.png", "adir.mp4", "old.zarr", "oldvtu", "oldrun"):
        (d / folder).mkdir()
    (d / "old.zarr" / "keep.txt").write_text("old")
    (d / "oldvtu" / "old_00000.vtu").write_text("old")
    (d / "oldrun" / "last.pt").write_text("a run's checkpoint")
    (d / "old.pt").write_text("old")
    (d / "old.npz").write_bytes(b"an earlier motion file")
    for i in range(2):
        write_wave_store(d / "waves" / f"{i:05d}.zarr", seed=i, side=4, frames=7)
    tiny = Mech2epModel(ModelConfig(network=network_config("tiny"), voxel_size=2.0))
    save_checkpoint(d / "tiny.pt", tiny)
    (d / "ro").chmod(0o500)


def _snapshot(d: Path) -> dict[str, tuple[bool, int, int]]:
    """Every path under ``d``: (is a folder, size, modification time in ns)."""
    found = {}
    for root, dirs, files in os.walk(d):
        for name in [*dirs, *files]:
            path = Path(root) / name
            stat = path.lstat()
            found[str(path.relative_to(d))] = (path.is_dir(), stat.st_size, stat.st_mtime_ns)
    return found


def _can_write_anyway(folder: Path) -> bool:
    """Whether this process writes into ``folder`` despite its mode 0o500 (root does)."""
    return os.access(folder, os.W_OK)


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, dict[str, Any]]]:
    """Every case run through the console entry point in this process, with the snapshots
    of the inputs' folder before and after it (unwritable cases not run where root writes)."""
    d = tmp_path_factory.mktemp("places")
    _inputs(d)
    done: dict[str, Any] = {}
    try:
        for case in CASES:
            if case.bad == UNWRITABLE and _can_write_anyway(d / "ro"):
                continue  # it would do the real work: skipped in the test with the reason
            before = _snapshot(d)
            result = mech2ep_in_process(*(a.replace("{d}", str(d)) for a in case.args))
            done[case.name] = (result, before, _snapshot(d))
        yield d, done
    finally:
        (d / "ro").chmod(0o700)  # so pytest can remove it


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_a_bad_output_place_is_one_line_and_changes_nothing(results, case: Case) -> None:
    d, done = results
    if case.name not in done:
        pytest.skip("this process writes into a chmod 0o500 folder anyway (root)")
    result, before, after = done[case.name]
    path = case.path.replace("{d}", str(d))
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    shown = f"rc {result.returncode}: {result.stderr[-600:]}"
    assert result.returncode == 1, shown
    assert len(lines) == 1 and lines[0].startswith("error: "), shown
    assert "Traceback" not in result.stderr + result.stdout, shown
    assert path in lines[0], (path, lines[0])
    assert after == before, f"changed: {sorted(set(after.items()) ^ set(before.items()))}"


def _output_options() -> set[tuple[str, str]]:
    """(command, option) of every parameter of the app that names a place to write; a path
    parameter in neither list fails, so a new output cannot slip by unclassified."""
    import typer

    from mech2ep.cli.main import app

    found: set[tuple[str, str]] = set()

    def walk(command: object, words: tuple[str, ...]) -> None:
        subs = getattr(command, "commands", None)
        for name, sub in (subs or {}).items():
            walk(sub, (*words, name))
        if subs:
            return
        hints = typing.get_type_hints(command.callback)  # type: ignore[attr-defined]
        for param in command.params:  # type: ignore[attr-defined]
            option = next((o for o in param.opts if o.startswith("--")), param.name)
            if param.name in OUTPUT_PARAMETERS:
                found.add((" ".join(words), option))
            elif "Path" in str(hints.get(param.name)):
                assert param.name in INPUT_PATH_PARAMETERS, (words, param.name)

    walk(typer.main.get_command(app), ())
    return found


def test_every_output_option_has_the_three_bad_places() -> None:
    """Enumerated from the app: each output option has a case for each bad place."""
    options = _output_options()
    assert set(ELSEWHERE) <= options, sorted(set(ELSEWHERE) - options)
    have = {(c.command, c.option, c.bad) for c in CASES}
    for command, option in sorted(options - set(ELSEWHERE)):
        for bad in (UNDER_A_FILE, UNWRITABLE, EXISTS):
            assert (command, option, bad) in have, f"no {bad} case for {command} {option}"


# the shared checks themselves


def test_an_output_replaced_by_design_may_exist(tmp_path: Path) -> None:
    (tmp_path / "x.png").write_bytes(b"old")
    assert check_output(tmp_path / "x.png", what="--png", overwrite=None) == tmp_path / "x.png"
    assert check_output(tmp_path / "x.png", what="--png", overwrite=True) == tmp_path / "x.png"
    with pytest.raises(Mech2epError, match="exists; choose another --png or pass --overwrite"):
        check_output(tmp_path / "x.png", what="--png", overwrite=False)


def test_a_missing_chain_of_folders_is_a_good_place(tmp_path: Path) -> None:
    deep = tmp_path / "a" / "b" / "c.zarr"
    assert check_output(deep, what="--out", overwrite=False, folder=True) == deep
    assert not (tmp_path / "a").exists()  # checked, not created


def test_a_file_higher_up_is_named(tmp_path: Path) -> None:
    (tmp_path / "f").write_text("")
    with pytest.raises(Mech2epError, match=r"f is a file, not a folder"):
        check_output(tmp_path / "f" / "a" / "b.vtu", what="--out", overwrite=None)


def test_made_folder_removes_what_it_made_when_the_block_fails(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError), made_folder(tmp_path / "new" / "report", "--out"):
        (tmp_path / "new" / "report" / "half.json").write_text("{")
        raise RuntimeError("the run failed")
    assert list(tmp_path.iterdir()) == []


def test_made_folder_keeps_a_folder_that_was_there(tmp_path: Path) -> None:
    (tmp_path / "report").mkdir()
    (tmp_path / "report" / "old.json").write_text("{}")
    with pytest.raises(RuntimeError), made_folder(tmp_path / "report", "--out"):
        raise RuntimeError("the run failed")
    assert (tmp_path / "report" / "old.json").read_text() == "{}"
    with made_folder(tmp_path / "done", "--out"):
        pass
    assert (tmp_path / "done").is_dir()  # a run that succeeds keeps its folder


def test_an_empty_config_is_refused_and_a_set_one_passes(tmp_path: Path) -> None:
    (tmp_path / "empty.yaml").write_text("# only a comment\n")
    (tmp_path / "set.yaml").write_text("seed: 3\n")
    with pytest.raises(Mech2epError, match=r"empty\.yaml: is empty"):
        refuse_empty_config(tmp_path / "empty.yaml")
    refuse_empty_config(tmp_path / "set.yaml")  # settings: no error
    refuse_empty_config(None)

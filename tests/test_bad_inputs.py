# ruff: noqa: E501  (the table reads best one case per line)
"""Bad input, systematically (issue 15.4): every case exits 1 with one line on stderr that names
the file or parameter and the problem, no traceback, and nothing written under the output name.

Every case runs through the console entry point in this process (`cli_run.mech2ep_in_process`:
the same error handling, without a ~4 s interpreter start per case); a few run as real
subprocesses too, so the console path itself is covered.
"""

from __future__ import annotations

import json
import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from cli_run import mech2ep_all, mech2ep_in_process
from waves import write_wave_store


@dataclass(frozen=True)
class Case:
    """A command (``{d}`` is the inputs' folder), what its error line must contain, and the
    output that must not exist afterwards (relative to the folder; None: the command writes
    nothing)."""

    name: str
    args: tuple[str, ...]
    says: tuple[str, ...]
    output: str | None = None


SIM = ("simulate", "--no-mechanics", "--dp", "6", "--duration", "100")
EVALUATE = ("evaluate", "--model", "{d}/tiny.pt", "--data", "{d}/waves", "--out", "{d}/report")
PREDICT = ("predict", "--model", "{d}/tiny.pt", "--out", "{d}/pred.zarr", "--input")

CASES = (
    # configuration files
    Case("yaml-invalid", (*SIM, "--config", "{d}/invalid.yaml", "--out", "{d}/s.zarr"), ("invalid.yaml",), "s.zarr"),
    Case("yaml-list", (*SIM, "--config", "{d}/list.yaml", "--out", "{d}/s.zarr"), ("list.yaml", "mapping"), "s.zarr"),
    Case("yaml-wrong-type", (*SIM, "--config", "{d}/wrongtype.yaml", "--out", "{d}/s.zarr"), ("electrophysiology.d_iso",), "s.zarr"),
    Case("yaml-unknown-key", (*SIM, "--config", "{d}/unknown.yaml", "--out", "{d}/s.zarr"), ("electrophysiology.speed",), "s.zarr"),
    Case("yaml-key-not-a-name", (*SIM, "--config", "{d}/numberkey.yaml", "--out", "{d}/s.zarr"), ("numberkey.yaml", "key 1 under electrophysiology"), "s.zarr"),
    Case("yaml-missing-file", (*SIM, "--config", "{d}/nowhere.yaml", "--out", "{d}/s.zarr"), ("nowhere.yaml",), "s.zarr"),
    # simulate flags
    Case("dp-negative", (*SIM, "--dp", "-1", "--out", "{d}/s.zarr"), ("--dp",), "s.zarr"),
    Case("dp-too-small", ("simulate", "--dp", "0.05", "--out", "{d}/s.zarr"), ("--dp 0.05", "GiB"), "s.zarr"),
    Case("model-unknown", (*SIM, "--model", "XX", "--out", "{d}/s.zarr"), ("--model",), "s.zarr"),
    Case("protocol-unknown", (*SIM, "--protocol", "S3", "--out", "{d}/s.zarr"), ("--protocol",), "s.zarr"),
    Case("dt-save-too-long", (*SIM, "--dt-save", "500", "--out", "{d}/s.zarr"), ("dt_save 500", "duration 100"), "s.zarr"),
    Case("scar-fraction-above-one", (*SIM, "--scar-fraction", "1.5", "--out", "{d}/s.zarr"), ("--scar-fraction",), "s.zarr"),
    Case("out-under-a-file", (*SIM, "--out", "{d}/afile.txt/s.zarr"), ("afile.txt",), None),
    Case("heart-missing", (*SIM, "--heart", "{d}/nowhere.vtu", "--out", "{d}/s.zarr"), ("nowhere.vtu",), "s.zarr"),
    Case("heart-empty", (*SIM, "--heart", "{d}/empty.vtu", "--out", "{d}/s.zarr"), ("empty.vtu", "is empty"), "s.zarr"),
    Case("heart-not-vtk", (*SIM, "--heart", "{d}/garbage.vtu", "--out", "{d}/s.zarr"), ("garbage.vtu", "not a mech2ep heart"), "s.zarr"),
    Case("yaml-empty", (*SIM, "--config", "{d}/empty.yaml", "--out", "{d}/s.zarr"), ("empty.yaml", "is empty"), "s.zarr"),
    Case("yaml-only-comments", (*SIM, "--config", "{d}/comments.yaml", "--out", "{d}/s.zarr"), ("comments.yaml", "is empty"), "s.zarr"),
    # the FEM simulator (more in tests/test_fem_simulate.py: meshes, surfaces, each flag)
    Case("fem-site-unknown", ("fem", "simulate", "--site", "apex", "--out", "{d}/f.zarr"), ("--site", "LV, RV, septum"), "f.zarr"),
    Case("fem-mesh-garbage", ("fem", "simulate", "--mesh", "{d}/garbage.vtu", "--out", "{d}/f.zarr"), ("garbage.vtu",), "f.zarr"),
    Case("fem-config-unknown-key", ("fem", "simulate", "--config", "{d}/unknown.yaml", "--out", "{d}/f.zarr"), ("electrophysiology.speed",), "f.zarr"),
    # dataset specs and folders
    Case("spec-inverted-range", ("dataset", "build", "--spec", "{d}/inverted.yaml", "--out", "{d}/ds"), ("inverted.yaml", "d_iso.S1"), "ds"),
    Case("spec-unknown-key", ("dataset", "build", "--spec", "{d}/spec_unknown.yaml", "--out", "{d}/ds"), ("spec_unknown.yaml", "colour"), "ds"),
    Case("spec-list", ("dataset", "build", "--spec", "{d}/list.yaml", "--out", "{d}/ds"), ("list.yaml",), "ds"),
    Case("dataset-info-not-a-dataset", ("dataset", "info", "{d}/empty"), ("empty",), None),
    Case("dataset-verify-no-stores", ("dataset", "verify", "{d}/empty"), ("empty", "no simulation stores"), None),
    Case("dataset-info-a-file", ("dataset", "info", "{d}/afile.txt"), ("afile.txt",), None),
    # training
    Case("train-no-stores", ("train", "--data", "{d}/empty", "--out", "{d}/run"), ("empty",), "run"),
    Case("train-data-a-file", ("train", "--data", "{d}/afile.txt", "--out", "{d}/run"), ("afile.txt",), "run"),
    Case("train-zero-epochs", ("train", "--data", "{d}/waves", "--out", "{d}/run", "--epochs", "0"), ("--epochs",), "run"),
    Case("train-init-missing", ("train", "--data", "{d}/waves", "--out", "{d}/run", "--init", "{d}/nowhere.pt"), ("nowhere.pt",), "run"),
    Case("train-yaml-empty", ("train", "--data", "{d}/waves", "--out", "{d}/run", "--config", "{d}/empty.yaml"), ("empty.yaml", "is empty"), "run"),
    Case("train-init-other-model", ("train", "--data", "{d}/waves", "--out", "{d}/run", "--init", "{d}/tiny.pt", "--size", "small"), ("--init", "different model"), "run"),
    # motion inputs
    Case("npz-wrong-key", (*PREDICT, "{d}/wrongkey.npz"), ("wrongkey.npz", "positions"), "pred.zarr"),
    Case("npz-wrong-dtype", (*PREDICT, "{d}/strings.npz"), ("strings.npz",), "pred.zarr"),
    Case("npz-wrong-shape", (*PREDICT, "{d}/flat.npz"), ("flat.npz", "(T, N, 3)"), "pred.zarr"),
    Case("npz-nan", (*PREDICT, "{d}/nan.npz"), ("nan.npz",), "pred.zarr"),
    Case("npz-one-frame", (*PREDICT, "{d}/oneframe.npz"), ("oneframe.npz", "frame"), "pred.zarr"),
    Case("npz-metres", (*PREDICT, "{d}/metres.npz"), ("metres.npz", "mm"), "pred.zarr"),
    Case("npz-not-a-zip", (*PREDICT, "{d}/garbage.npz"), ("garbage.npz",), "pred.zarr"),
    Case("vtu-point-counts-differ", (*PREDICT, "{d}/vtus"), ("vtus",), "pred.zarr"),
    Case("store-missing-array", (*PREDICT, "{d}/noframes.zarr"), ("noframes.zarr",), "pred.zarr"),
    Case("store-half-written", (*PREDICT, "{d}/half.zarr"), ("half.zarr",), "pred.zarr"),
    # checkpoints
    Case("checkpoint-corrupt", ("predict", "--model", "{d}/corrupt.pt", "--input", "{d}/waves/00000.zarr", "--out", "{d}/pred.zarr"), ("corrupt.pt",), "pred.zarr"),
    Case("checkpoint-truncated", ("predict", "--model", "{d}/truncated.pt", "--input", "{d}/waves/00000.zarr", "--out", "{d}/pred.zarr"), ("truncated.pt",), "pred.zarr"),
    Case("checkpoint-weights-of-another-size", ("predict", "--model", "{d}/mismatch.pt", "--input", "{d}/waves/00000.zarr", "--out", "{d}/pred.zarr"), ("mismatch.pt",), "pred.zarr"),
    Case("checkpoint-holding-an-object", ("predict", "--model", "{d}/pickled.pt", "--input", "{d}/waves/00000.zarr", "--out", "{d}/pred.zarr"), ("pickled.pt", "pickled Python objects", "will not be loaded"), "pred.zarr"),
    Case("checkpoint-a-raw-pickle", ("predict", "--model", "{d}/raw.pt", "--input", "{d}/waves/00000.zarr", "--out", "{d}/pred.zarr"), ("raw.pt", "pickled Python objects", "will not be loaded"), "pred.zarr"),
    Case("evaluate-data-missing", ("evaluate", "--model", "{d}/tiny.pt", "--data", "{d}/nowhere", "--out", "{d}/report"), ("nowhere",), "report"),
    Case("evaluate-figures-negative", (*EVALUATE, "--figures", "-1"), ("--figures -1", "≥ 0"), "report"),
    Case("evaluate-viewer-negative", (*EVALUATE, "--viewer", "-3"), ("--viewer -3", "≥ 0"), "report"),
    Case("evaluate-workers-zero", (*EVALUATE, "--workers", "0"), ("--workers 0", "≥ 1"), "report"),
    Case("evaluate-store-fails-leaves-no-report", ("evaluate", "--model", "{d}/tiny.pt", "--mean", "0.5", "--data", "{d}/half.zarr", "--out", "{d}/report"), ("half.zarr",), "report"),
    Case("evaluate-store-fails-leaves-no-parents", ("evaluate", "--model", "{d}/tiny.pt", "--mean", "0.5", "--data", "{d}/half.zarr", "--out", "{d}/new/deeper/report"), ("half.zarr",), "new"),
    Case("evaluate-backend-unknown", (*EVALUATE, "--backend", "gpu"), ("--backend gpu", "sparse"), "report"),
    Case("predict-backend-unknown", ("predict", "--model", "{d}/tiny.pt", "--input", "{d}/waves/00000.zarr", "--out", "{d}/pred.zarr", "--backend", "gpu"), ("gpu", "sparse"), "pred.zarr"),
    Case("export-input-missing", ("export", "{d}/nowhere.zarr", "--png", "{d}/x.png"), ("nowhere.zarr",), "x.png"),
    Case("geometry-template-unknown", ("geometry", "--template", "99", "--out", "{d}/h.vtu"), ("--template 99",), "h.vtu"),
    Case("model-ship-not-a-checkpoint", ("model", "ship", "{d}/afile.txt", "--out", "{d}/shipped.pt"), ("afile.txt",), "shipped.pt"),
    Case("model-calibrate-no-uncertainty", ("model", "calibrate", "{d}/tiny.pt", "--data", "{d}/waves", "--out", "{d}/cal.pt"), ("tiny.pt", "predicts no uncertainty"), "cal.pt"),
    Case("model-init-size-unknown", ("model", "init", "--size", "huge", "--out", "{d}/init.pt"), ("--size", "huge"), "init.pt"),
    Case("model-summary-size-unknown", ("model", "summary", "--size", "huge"), ("--size", "huge"), None),
    Case("verify-ep-model-unknown", ("verify", "ep", "--model", "XX"), ("'XX'", "AP"), None),
    Case("dataset-spec-n-zero", ("dataset", "spec", "--n", "0"), ("n = 0",), None),
    Case("dataset-samples-no-stores", ("dataset", "samples", "{d}/empty", "--png", "{d}/samples.png"), ("empty", "no simulation stores"), "samples.png"),
)  # fmt: skip


def _inputs(d: Path) -> None:
    """Every malformed input of the table, under ``d``."""
    import torch

    from mech2ep.nn.checkpoint import save_checkpoint
    from mech2ep.nn.model import Mech2epModel, ModelConfig
    from mech2ep.nn.network import network_config

    (d / "invalid.yaml").write_text("electrophysiology: [unclosed\n")
    (d / "list.yaml").write_text("- 1\n- 2\n")
    (d / "wrongtype.yaml").write_text("electrophysiology:\n  d_iso: fast\n")
    (d / "unknown.yaml").write_text("electrophysiology:\n  speed: 1\n")
    (d / "numberkey.yaml").write_text("electrophysiology:\n  1: 2\n")
    (d / "inverted.yaml").write_text("n: 4\nelectrophysiology:\n  d_iso: {S1: [0.4, 0.2]}\n")
    (d / "spec_unknown.yaml").write_text("n: 4\ncolour: red\n")
    (d / "afile.txt").write_text("not a directory\n")
    (d / "empty.yaml").write_text("")
    (d / "comments.yaml").write_text("# nothing set here\n\n")
    (d / "empty.vtu").write_bytes(b"")
    (d / "garbage.vtu").write_bytes(b"<VTKFile but not really")
    (d / "empty").mkdir()
    for i in range(2):
        write_wave_store(d / "waves" / f"{i:05d}.zarr", seed=i, side=6, frames=8)
    x = np.random.default_rng(0).uniform(0, 60, size=(8, 50, 3)).astype(np.float32)
    np.savez(d / "wrongkey.npz", pos=x)
    np.savez(d / "strings.npz", positions=np.full((8, 50, 3), "a"))
    np.savez(d / "flat.npz", positions=x[:, :, 0])
    nan = x.copy()
    nan[3, 7, 1] = np.nan
    np.savez(d / "nan.npz", positions=nan)
    np.savez(d / "oneframe.npz", positions=x[:1])
    np.savez(d / "metres.npz", positions=x / 1000.0)
    (d / "garbage.npz").write_bytes(b"not a zip archive at all")
    import pyvista as pv

    (d / "vtus").mkdir()
    for k, n in enumerate([50, 50, 51, 50, 50, 50, 50]):  # the third frame has one more
        points = x[0, :1].repeat(n, axis=0) + np.arange(n, dtype=np.float32)[:, None]
        grid = pv.PolyData(points).cast_to_unstructured_grid()
        grid.save(d / "vtus" / f"frame_{k:03d}.vtu")
    write_wave_store(d / "noframes.zarr", seed=3, side=6, frames=8)
    import shutil

    shutil.rmtree(d / "noframes.zarr" / "frames" / "positions")
    write_wave_store(d / "half.zarr", seed=4, side=6, frames=8)
    (d / "half.zarr" / "zarr.json").unlink()
    tiny = Mech2epModel(ModelConfig(network=network_config("tiny"), voxel_size=2.0))
    save_checkpoint(d / "tiny.pt", tiny)
    data = (d / "tiny.pt").read_bytes()
    (d / "truncated.pt").write_bytes(data[: len(data) // 2])
    (d / "corrupt.pt").write_bytes(np.random.default_rng(1).bytes(4096))
    payload = torch.load(d / "tiny.pt", weights_only=True)
    payload["model"] = Mech2epModel(
        ModelConfig(network=network_config("small"), voxel_size=2.0)
    ).state_dict()
    torch.save(payload, d / "mismatch.pt")
    # an object torch's weights-only loader refuses (harmless here: a path), as torch.save
    # writes it and as a raw pickle (which torch also warns about, in two lines)
    torch.save({"format": "mech2ep-checkpoint", "model": Path("x")}, d / "pickled.pt")
    (d / "raw.pt").write_bytes(pickle.dumps({"model": Path("x")}, protocol=4))


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, object]]:
    d = tmp_path_factory.mktemp("bad")
    _inputs(d)
    commands = [[a.replace("{d}", str(d)) for a in case.args] for case in CASES]
    done = [mech2ep_in_process(*command) for command in commands]
    return d, {case.name: r for case, r in zip(CASES, done, strict=True)}


#: Cases also run as real subprocesses (one per kind of input).
IN_A_SUBPROCESS = ("yaml-unknown-key", "npz-nan")


#: Commands without a case in the table, and why.
NO_CASE = {
    "verify mechanics": "its only inputs are --quick and --json, whose place is checked only "
    "after the whole verification (src/mech2ep/cli/verify.py)",
    "verify fem": "the same: --quick and --json (its places: tests/test_output_paths.py)",
}


def _commands() -> dict[str, object]:
    """Every command of the ``mech2ep`` app that runs (not a group), by its words."""
    import typer

    from mech2ep.cli.main import app

    found: dict[str, object] = {}

    def walk(command: object, words: tuple[str, ...]) -> None:
        subs = getattr(command, "commands", None)
        if not subs:
            found[" ".join(words)] = command
        for name, sub in (subs or {}).items():
            walk(sub, (*words, name))

    walk(typer.main.get_command(app), ())
    return found


def _command_of(args: tuple[str, ...]) -> str:
    """The command a case runs: its leading words that name commands (not options)."""
    words = [a for a in args[:2] if not a.startswith("-") and "{d}" not in a]
    commands = _commands()
    return " ".join(words) if " ".join(words) in commands else words[0]


def test_every_command_has_a_bad_input_case() -> None:
    """A command added to the app without a case here (or a case naming no command) fails."""
    commands = _commands()
    covered = {_command_of(case.args) for case in CASES}
    assert covered <= set(commands), sorted(covered - set(commands))
    missing = set(commands) - covered - set(NO_CASE)
    assert not missing, f"commands without a bad-input case: {sorted(missing)}"
    assert len({c.name for c in CASES}) == len(CASES), "two cases share a name"


def test_every_option_a_case_passes_is_an_option_of_its_command() -> None:
    """A renamed or removed flag would make its cases fail for the wrong reason (a usage
    error, or an option the command never reads): each flag must be the command's own."""
    commands = _commands()
    for case in CASES:
        command = commands[_command_of(case.args)]
        known = {opt for param in command.params for opt in param.opts}  # type: ignore[attr-defined]
        flags = {a for a in case.args if a.startswith("--")}
        assert flags <= known, (case.name, sorted(flags - known))


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_is_one_line_and_writes_nothing(results, case: Case) -> None:
    d, by_name = results
    _check(case, by_name[case.name], d)


def test_the_console_script_path_gives_the_same_lines(results) -> None:
    d, by_name = results
    cases = [c for c in CASES if c.name in IN_A_SUBPROCESS]
    commands = [[a.replace("{d}", str(d)) for a in case.args] for case in cases]
    for case, result in zip(cases, mech2ep_all(commands), strict=True):
        _check(case, result, d)
        assert result.stderr.strip() == by_name[case.name].stderr.strip()


def _check(case: Case, result: object, d: Path) -> None:
    lines = [line for line in result.stderr.splitlines() if line.strip()]  # type: ignore[attr-defined]
    shown = json.dumps({"rc": result.returncode, "stderr": result.stderr[-600:]})  # type: ignore[attr-defined]
    assert result.returncode == 1, shown  # type: ignore[attr-defined]
    assert len(lines) == 1 and lines[0].startswith("error: "), shown
    assert "Traceback" not in result.stderr + result.stdout, shown  # type: ignore[attr-defined]
    for word in case.says:
        assert word in lines[0], (word, lines[0])
    if case.output is not None:
        assert not (d / case.output).exists(), f"{case.output} was written"

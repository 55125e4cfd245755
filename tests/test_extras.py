"""The core installs and runs without PyTorch; a command that needs ``mech2ep[nn]`` says so in
one line. PyTorch stays installed: each check runs in a subprocess in which importing it fails,
as it does where it is not installed (``sys.modules[name] = None``)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

#: What ``mech2ep[nn]`` installs, by top-level module.
NN_MODULES = ("torch", "torchvision", "ocnn", "tensorboard")
#: The modules that may import them: the network and the torch training samples.
NEEDS_NN = ("mech2ep.nn", "mech2ep.data.samples")


def without_nn(code: str) -> str:
    """Python source that makes importing any of :data:`NN_MODULES` fail, then runs ``code``."""
    return f"import sys\nfor name in {NN_MODULES!r}:\n    sys.modules[name] = None\n{code}"


#: ``python -c CLI ARGS`` runs the console entry point with ARGS, PyTorch unimportable.
CLI = without_nn("sys.argv[0] = 'mech2ep'\nfrom mech2ep.cli.main import run\nrun()")


def run_all(commands: list[list[str]], cwd: Path) -> list[subprocess.CompletedProcess[str]]:
    """Run ``python -c CLI ARGS`` for each ARGS at once; results in the order given."""
    running = [
        subprocess.Popen(
            [sys.executable, "-c", CLI, *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=cwd,
        )
        for args in commands
    ]
    results = []
    for args, process in zip(commands, running, strict=True):
        stdout, stderr = process.communicate(timeout=300)
        results.append(subprocess.CompletedProcess(args, process.returncode, stdout, stderr))
    return results


def test_every_core_module_imports_without_torch() -> None:
    """Every module of the package outside the network imports, and none pulls in PyTorch."""
    code = without_nn(
        "import importlib, pkgutil\n"
        "import mech2ep\n"
        "names = [m.name for m in pkgutil.walk_packages(mech2ep.__path__, 'mech2ep.')]\n"
        f"core = [n for n in names if not n.startswith({NEEDS_NN!r}) "
        "and n != 'mech2ep.__main__']\n"
        "for name in core:\n"
        "    importlib.import_module(name)\n"
        f"loaded = [m for m in {NN_MODULES!r} if sys.modules.get(m) is not None]\n"
        "print(len(core), loaded)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    count, loaded = out.stdout.split(maxsplit=1)
    assert int(count) > 50 and loaded.strip() == "[]"


def test_core_commands_run_without_torch(tmp_path: Path) -> None:
    """`--version`, `geometry`, `dataset spec` and `verify --help` (the simulation itself runs
    without torch in test_packaging, from the wheel)."""
    results = run_all(
        [
            ["--version"],
            ["geometry", "--list-templates"],
            ["dataset", "spec"],
            ["verify", "ep", "--help"],
        ],
        tmp_path,
    )
    for result in results:
        assert result.returncode == 0, (result.args, result.stderr)
    assert results[0].stdout.startswith("mech2ep ")
    assert len(results[1].stdout.splitlines()) == 10


@pytest.mark.parametrize(
    ("args", "command"),
    [
        (["train", "--data", "ds", "--out", "run"], "mech2ep train"),
        (["predict", "--input", "sim.zarr", "--out", "pred.zarr"], "mech2ep predict"),
        (["evaluate", "--data", "ds", "--out", "report"], "mech2ep evaluate"),
        (["model", "summary"], "mech2ep model summary"),
        (["model", "init", "--size", "tiny", "--out", "m.pt"], "mech2ep model init"),
        (["dataset", "samples", "ds", "--png", "s.png"], "mech2ep dataset samples"),
    ],
)
def test_a_command_that_needs_the_nn_extra_says_which_in_one_line(
    tmp_path: Path, args: list[str], command: str
) -> None:
    (result,) = run_all([args], tmp_path)
    assert result.returncode == 1
    assert result.stderr == f'error: {command} needs PyTorch: pip install "mech2ep[nn]"\n'
    assert result.stdout == ""
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_ocnn_missing_alone_is_named(tmp_path: Path) -> None:
    """With PyTorch present but ocnn missing, the line names ocnn."""
    code = "import sys\nsys.modules['ocnn'] = None\nsys.argv[0] = 'mech2ep'\n"
    code += "from mech2ep.cli.main import run\nrun()"
    result = subprocess.run(
        [sys.executable, "-c", code, "model", "summary"], capture_output=True, text=True
    )
    assert result.returncode == 1
    assert result.stderr == 'error: mech2ep model summary needs ocnn: pip install "mech2ep[nn]"\n'


def test_an_extra_that_is_installed_but_broken_is_one_line_too() -> None:
    from mech2ep.errors import missing_extra

    error = ImportError("libcudnn.so.9: cannot open shared object file", name="torch._C")
    line = missing_extra(error, "mech2ep train")
    assert line == (
        "mech2ep train needs PyTorch, which is installed but does not import: "
        "libcudnn.so.9: cannot open shared object file"
    )
    assert missing_extra(ModuleNotFoundError("x", name="yaml"), "mech2ep train") is None


def test_importing_the_network_without_torch_names_the_extra() -> None:
    """From Python, not only the CLI: ``import mech2ep.nn`` says which extra is missing."""
    code = without_nn("import mech2ep.nn")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 1
    last = out.stderr.strip().splitlines()[-1]
    assert last == 'ModuleNotFoundError: mech2ep.nn needs PyTorch: pip install "mech2ep[nn]"'

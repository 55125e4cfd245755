"""The wheel works outside the checkout: built from a copy of the sources, installed into a fresh
virtual environment in a temporary directory, and run from there, with the shipped model as
package data.

The new environment has none of the dependencies itself: a ``.pth`` line puts this environment's
site-packages after its own (a plain path, so this environment's editable install of mech2ep
is not picked up), and the wheel goes in with ``pip install --no-deps``. A from-scratch install
with the real dependencies is checked by hand (docs/install.md).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from mech2ep.pretrained import DEFAULT
from test_extras import CLI

CHECKOUT = Path(__file__).resolve().parents[1]
#: Where the package and the default shipped model were imported from.
WHERE = (
    "import mech2ep, mech2ep.pretrained as p, mech2ep.sim.calibration as c\n"
    "print(mech2ep.__file__)\nprint(p.model_path())\nprint(c.TABLE_PATH)"
)


@dataclass(frozen=True)
class Installed:
    """The wheel's environment: its interpreter, and a working directory outside the checkout."""

    python: Path
    work: Path
    wheel: Path

    def start(self, *args: str, no_nn: bool = False) -> subprocess.Popen[str]:
        """Start ``mech2ep ARGS`` in :attr:`work` without PYTHONPATH; with ``no_nn``, through
        ``python -c`` with PyTorch unimportable."""
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        if no_nn:
            command = [str(self.python), "-c", CLI]
        else:
            command = [str(self.python.parent / "mech2ep")]
        return subprocess.Popen(
            [*command, *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=self.work,
            env=env,
        )

    def run(self, *args: str, no_nn: bool = False) -> subprocess.CompletedProcess[str]:
        return finish(self.start(*args, no_nn=no_nn))


def finish(process: subprocess.Popen[str]) -> subprocess.CompletedProcess[str]:
    stdout, stderr = process.communicate(timeout=600)
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Installed:
    root = tmp_path_factory.mktemp("wheel")
    assert not root.is_relative_to(CHECKOUT)
    # build from a copy holding only what the wheel is made of, so that nothing else of the
    # checkout can end up in it and no build files appear in the working tree
    source = root / "source"
    (source / "src").mkdir(parents=True)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(CHECKOUT / name, source / name)
    shutil.copytree(
        CHECKOUT / "src" / "mech2ep",
        source / "src" / "mech2ep",
        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"),
    )
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--quiet"]
    offline = ["--no-deps", "--no-index", "--no-cache-dir"]
    subprocess.run(
        [*pip, "wheel", *offline, "--no-build-isolation", "-w", str(root / "dist"), str(source)],
        check=True,
        capture_output=True,
    )
    (wheel,) = (root / "dist").glob("mech2ep-*.whl")

    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    ours = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (Path(site) / "_outer_site_packages.pth").write_text("\n".join(sorted(ours)) + "\n")
    subprocess.run(
        [*pip, "--python", str(python), "install", *offline, str(wheel)],
        check=True,
        capture_output=True,
    )
    work = root / "work"
    work.mkdir()
    return Installed(python, work, wheel)


def test_the_installed_package_is_the_wheel_with_its_model(installed: Installed) -> None:
    result = installed.run("--version")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "mech2ep 0.1.0"

    where = subprocess.run(
        [str(installed.python), "-c", WHERE], capture_output=True, text=True, cwd=installed.work
    )
    assert where.returncode == 0, where.stderr
    package, model, table = (Path(line) for line in where.stdout.split())
    venv = installed.python.parent.parent
    for path in (package, model, table):
        assert path.is_relative_to(venv) and not path.is_relative_to(CHECKOUT), path
    assert model.is_file() and model.stat().st_size > 1e6
    assert table.is_file()  # the speed-calibration table ships as package data


def test_the_wheel_holds_the_default_model_only_and_the_viewer(installed: Installed) -> None:
    """One checkpoint, the default (the earlier ones stay in the repository's models/), and
    the report viewer with the three.js it inlines and its licence."""
    with zipfile.ZipFile(installed.wheel) as wheel:
        names = set(wheel.namelist())
    assert sorted(n for n in names if n.endswith(".pt")) == [f"mech2ep/pretrained/{DEFAULT}.pt"]
    vendor = {"three.core.min.js", "three.module.min.js", "OrbitControls.js", "LICENSE"}
    assert {f"mech2ep/analysis/vendor/{n}" for n in vendor} <= names
    assert "mech2ep/analysis/viewer.js" in names
    assert installed.wheel.stat().st_size < 4e6  # 13.2 MB with all eight models


def test_the_earlier_models_load_by_path_from_the_wheel(installed: Installed) -> None:
    """By path from the checkout's models/; by name, one line that says where they went."""
    earlier = CHECKOUT / "models" / "cpu-tiny-7.pt"
    script = (
        "import mech2ep.nn as nn, mech2ep.pretrained as p\n"
        f"print(list(nn.load({str(earlier)!r}).config.network.encoder))\n"
        "p.model_path('cpu-tiny-7')"
    )
    result = subprocess.run(
        [str(installed.python), "-c", script], capture_output=True, text=True, cwd=installed.work
    )
    assert result.stdout.strip() == "[8, 16, 32]", result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert "no longer shipped" in last and "models/cpu-tiny-7.pt" in last, result.stderr


def test_the_wheel_verifies_simulates_and_predicts_with_the_shipped_model(
    installed: Installed,
) -> None:
    """`verify ep` (about 27 s of one core) beside a tiny simulation with mechanics, both with
    PyTorch unimportable (the core needs none); then the simulation's voltage predicted from its
    motion by the default shipped model."""
    verify = installed.start("verify", "ep", "--quick", "--model", "AP", no_nn=True)
    sim = installed.run(
        *("simulate", "--dp", "6", "--duration", "120", "--dt-save", "20", "--out", "sim.zarr"),
        no_nn=True,
    )
    assert sim.returncode == 0, sim.stderr
    pred = installed.run("predict", "--input", "sim.zarr", "--out", "pred.zarr")
    assert pred.returncode == 0, pred.stderr
    assert "7 frames" in pred.stdout and "2 frames predicted" in pred.stdout, pred.stdout
    assert (installed.work / "pred.zarr").is_dir()
    verified = finish(verify)
    assert verified.returncode == 0, verified.stderr
    assert "AP" in verified.stdout

"""The command line: version, template list, a real run, and one-line errors for bad input."""

from __future__ import annotations

import pytest

from cli_run import mech2ep
from mech2ep import __version__
from shapes import open_hemisphere


def test_version_and_help() -> None:
    result = mech2ep("--version")
    assert result.returncode == 0 and result.stdout.strip() == f"mech2ep {__version__}"
    result = mech2ep("--help")
    assert result.returncode == 0 and "geometry" in result.stdout


def test_list_templates_prints_one_line_per_template() -> None:
    result = mech2ep("geometry", "--list-templates")
    assert result.returncode == 0
    lines = result.stdout.strip().splitlines()
    assert len(lines) >= 10
    for number, line in enumerate(lines, 1):
        assert line.split()[0] == str(number)
        assert "lv_wall=" in line and "rv_offset=" in line


def test_geometry_writes_heart_surface_and_png(tmp_path) -> None:
    out = tmp_path / "h" / "heart.vtu"
    result = mech2ep(
        "geometry",
        "--template",
        "2",
        "--seed",
        "3",
        "--dp",
        "5",
        "--out",
        str(out),
        "--png",
        str(tmp_path / "heart.png"),
    )
    assert result.returncode == 0, result.stderr
    assert "particles" in result.stdout and "mL" in result.stdout
    assert out.is_file() and out.with_suffix(".vtp").is_file()
    assert (tmp_path / "heart.png").stat().st_size > 10_000
    assert result.stderr == ""


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--template", "99"], "--template 99"),
        (["--dp", "-2"], "--dp"),
        (["--surface", "nowhere.stl"], "not found"),
        (["--surface", "OPEN"], "not closed"),
        (["--surface", "GARBAGE"], "cannot read"),
        (["--out", "heart.txt", "--dp", "6"], ".vtu"),
    ],
)
def test_bad_input_is_one_line_error(tmp_path, args: list[str], message: str) -> None:
    open_hemisphere(tmp_path / "open.stl")
    (tmp_path / "garbage.vtp").write_text("<VTKFile> not really\n")
    args = [{"OPEN": "open.stl", "GARBAGE": "garbage.vtp"}.get(a, a) for a in args]
    result = mech2ep("geometry", *args, cwd=tmp_path)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ") and message in lines[0]
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "heart.vtu").exists()

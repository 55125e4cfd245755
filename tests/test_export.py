"""ParaView export of a simulation store: PVD index, per-frame VTUs, atomic output, CLI."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from cli_run import mech2ep
from mech2ep.data import export_vtu, open_store
from mech2ep.errors import Mech2epError
from stores import DP, DT, FRAMES, displacement, lattice, voltage, write_store


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_store(tmp_path_factory.mktemp("store") / "sim.zarr")


def _pvd(path: Path) -> list[tuple[float, str]]:
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    return [(float(d.get("timestep", "nan")), d.get("file", "")) for d in root.iter("DataSet")]


def test_pvd_lists_every_frame_with_its_time(store: Path, tmp_path: Path) -> None:
    out = tmp_path / "vtu"
    pvd = export_vtu(store, out)
    assert pvd == out / "sim.pvd"
    entries = _pvd(pvd)
    assert [t for t, _ in entries] == [DT * k for k in range(FRAMES)]
    assert [name for _, name in entries] == [f"sim_{k:05d}.vtu" for k in range(FRAMES)]
    assert sorted(p.name for p in out.iterdir()) == sorted(["sim.pvd", *(n for _, n in entries)])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["vtu"]  # no temporary left


def test_each_vtu_holds_the_frame(store: Path, tmp_path: Path) -> None:
    out = tmp_path / "vtu"
    export_vtu(store, out)
    x = lattice()
    for k in range(FRAMES):
        grid = pv.read(out / f"sim_{k:05d}.vtu")
        assert isinstance(grid, pv.UnstructuredGrid)
        assert grid.n_points == grid.n_cells == len(x)
        assert np.all(grid.celltypes == pv.CellType.VERTEX)
        np.testing.assert_allclose(grid.points, x + displacement(k), atol=1e-5)
        assert grid.point_data["voltage"].dtype == np.float32
        np.testing.assert_allclose(grid.point_data["voltage"], voltage(k), atol=5e-4)  # f16
        np.testing.assert_allclose(grid.point_data["displacement"], displacement(k), atol=1e-5)
        assert grid.point_data["scar"].dtype == np.uint8
        np.testing.assert_array_equal(grid.point_data["scar"], x[:, 0] < 0.5 * DP)
        np.testing.assert_array_equal(grid.point_data["region"], np.arange(len(x)) % 4)
        np.testing.assert_allclose(grid.point_data["fiber"], np.tile([0, 0.6, 0.8], (len(x), 1)))


def test_every_second_frame(store: Path, tmp_path: Path) -> None:
    entries = _pvd(export_vtu(store, tmp_path / "half", every=2))
    assert entries == [(0.0, "sim_00000.vtu"), (2 * DT, "sim_00002.vtu")]
    assert len(list((tmp_path / "half").glob("*.vtu"))) == FRAMES // 2


def test_a_store_without_mechanics_is_exported_at_rest(tmp_path: Path) -> None:
    path = write_store(tmp_path / "ep.zarr", with_positions=False)
    export_vtu(path, tmp_path / "vtu")
    grid = pv.read(tmp_path / "vtu" / "ep_00003.vtu")
    np.testing.assert_allclose(grid.points, lattice())
    assert np.all(grid.point_data["displacement"] == 0)


def test_an_existing_directory_is_kept_unless_overwritten(store: Path, tmp_path: Path) -> None:
    out = tmp_path / "vtu"
    out.mkdir()
    export_vtu(store, out, every=3)  # an empty directory is simply filled
    with pytest.raises(Mech2epError, match="not empty") as caught:
        export_vtu(store, out)
    assert str(out) in str(caught.value)
    assert len(_pvd(out / "sim.pvd")) == 2
    export_vtu(store, out, overwrite=True)
    assert len(_pvd(out / "sim.pvd")) == FRAMES
    assert sorted(p.name for p in tmp_path.iterdir()) == ["vtu"]


def test_an_interrupted_export_leaves_the_old_output(
    store: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "vtu"
    export_vtu(store, out, every=2)
    real_save = pv.UnstructuredGrid.save

    def failing_save(self, filename, *args, **kwargs):  # type: ignore[no-untyped-def]
        if Path(filename).name == "sim_00001.vtu":  # the second frame of each export
            raise RuntimeError("disk pulled out")
        return real_save(self, filename, *args, **kwargs)

    monkeypatch.setattr(pv.UnstructuredGrid, "save", failing_save)
    with pytest.raises(RuntimeError, match="disk"):
        export_vtu(store, out, overwrite=True)
    with pytest.raises(RuntimeError, match="disk"):
        export_vtu(store, tmp_path / "new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["vtu"]  # no new dir, no temporary
    assert len(_pvd(out / "sim.pvd")) == 2  # the old export, intact


@pytest.mark.parametrize("every", [0, -1])
def test_bad_every_raises(store: Path, tmp_path: Path, every: int) -> None:
    with pytest.raises(Mech2epError, match="every"):
        export_vtu(store, tmp_path / "vtu", every=every)
    assert list(tmp_path.iterdir()) == []


def test_store_positions(store: Path, tmp_path: Path) -> None:
    opened = open_store(store)
    assert opened.positions().shape == (FRAMES, len(lattice()), 3)
    np.testing.assert_allclose(opened.positions(2), lattice() + displacement(2), atol=1e-5)
    ep_only = open_store(write_store(tmp_path / "ep.zarr", with_positions=False))
    with pytest.raises(Mech2epError, match="no deformed positions"):
        ep_only.positions(0)


def test_cli_export_writes_and_reports(store: Path, tmp_path: Path) -> None:
    out = tmp_path / "vtu"
    result = mech2ep("export", str(store), "--vtu", str(out), "--every", "2")
    assert result.returncode == 0, result.stderr
    assert "2 frames" in result.stdout and str(out / "sim.pvd") in result.stdout
    assert len(_pvd(out / "sim.pvd")) == 2


def _incomplete(tmp_path: Path) -> Path:
    import zarr

    path = write_store(tmp_path / "half.zarr", frames=2)
    zarr.open_group(str(path), mode="r+").attrs["status"] = "running"
    return path


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("not-a-store", "not a simulation store"),
        ("incomplete", "incomplete"),
        ("existing", "not empty"),
        ("no-vtu", "--vtu"),
        ("every", "every"),
    ],
)
def test_cli_bad_input_is_one_line_error(
    store: Path, tmp_path: Path, case: str, message: str
) -> None:
    out = tmp_path / "vtu"
    if case == "not-a-store":
        args = [str(tmp_path / "nothing.zarr"), "--vtu", str(out)]
    elif case == "incomplete":
        args = [str(_incomplete(tmp_path)), "--vtu", str(out)]
    elif case == "existing":
        out.mkdir()
        (out / "keep.txt").write_text("mine\n")
        args = [str(store), "--vtu", str(out)]
    elif case == "no-vtu":
        args = [str(store)]
    else:
        args = [str(store), "--vtu", str(out), "--every", "0"]
    result = mech2ep("export", *args)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ") and message in lines[0]
    if case == "existing":
        assert [p.name for p in out.iterdir()] == ["keep.txt"]
    else:
        assert not out.exists()


def test_cli_png_draws_the_lit_surface_or_the_particles(store: Path, tmp_path: Path) -> None:
    """--png draws the lit surface by default; --style particles keeps the particle picture
    with motion arrows; another style is a one-line error that writes nothing."""
    from PIL import Image

    surface, particles = tmp_path / "surface.png", tmp_path / "particles.png"
    result = mech2ep("export", str(store), "--png", str(surface))
    assert result.returncode == 0, result.stderr
    assert f"wrote {surface}" in result.stdout
    result = mech2ep("export", str(store), "--png", str(particles), "--style", "particles")
    assert result.returncode == 0, result.stderr
    with Image.open(surface) as a, Image.open(particles) as b:
        assert a.size != b.size  # three views and a colour bar beside each other, or one view
    bad = mech2ep("export", str(store), "--png", str(tmp_path / "x.png"), "--style", "flat")
    assert bad.returncode == 1
    assert bad.stderr.strip().splitlines() == ["error: --style flat: choose surface or particles"]
    assert not (tmp_path / "x.png").exists()


def test_cli_png_arrows_on_the_surface_are_an_option(store: Path, tmp_path: Path) -> None:
    """--arrows adds the motion's arrows (in their own colour, unlike any voltage's) to the
    surface picture; without it there are none."""
    from PIL import Image

    from mech2ep.analysis.heart_render import SURFACE_ARROW_COLOUR

    def arrow_pixels(path: Path) -> int:
        with Image.open(path) as opened:
            rgb = np.asarray(opened.convert("RGB")).astype(int)
        target = np.array([int(SURFACE_ARROW_COLOUR[k : k + 2], 16) for k in (1, 3, 5)])
        return int((np.abs(rgb - target).max(axis=-1) < 40).sum())

    plain, arrows = tmp_path / "plain.png", tmp_path / "arrows.png"
    assert mech2ep("export", str(store), "--png", str(plain)).returncode == 0
    result = mech2ep("export", str(store), "--png", str(arrows), "--style", "surface", "--arrows")
    assert result.returncode == 0, result.stderr
    with Image.open(plain) as a, Image.open(arrows) as b:
        assert a.size == b.size
    assert arrow_pixels(plain) == 0 and arrow_pixels(arrows) > 50


def test_cli_mp4_draws_the_lit_surface_or_the_particles(store: Path, tmp_path: Path) -> None:
    """--mp4 draws the lit surface by default, as --png does; --style particles keeps the
    particle video. Both hold every frame and nothing else is left beside them."""
    import imageio.v2 as imageio

    surface, particles = tmp_path / "surface.mp4", tmp_path / "particles.mp4"
    result = mech2ep("export", str(store), "--mp4", str(surface), "--fps", "4")
    assert result.returncode == 0, result.stderr
    assert f"wrote {surface}: {FRAMES} frames at 4 fps" in result.stdout
    result = mech2ep("export", str(store), "--mp4", str(particles), "--style", "particles")
    assert result.returncode == 0, result.stderr
    shapes = []
    for path in (surface, particles):
        with imageio.get_reader(path) as reader:
            video = [np.asarray(f) for f in reader]
        assert len(video) == FRAMES
        shapes.append(video[0].shape)
    assert shapes[1] == (720, 960, 3)  # the particle video's default window
    assert shapes[0] != shapes[1] and shapes[0][1] > 2 * shapes[0][0]  # three views abreast
    assert sorted(p.name for p in tmp_path.iterdir()) == ["particles.mp4", "surface.mp4"]

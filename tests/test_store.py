"""The simulation store: round trip, atomic writes, no data lost; the simulate command."""

from __future__ import annotations

import numpy as np
import pytest

from cli_run import mech2ep
from mech2ep.data import StoreWriter, open_store
from mech2ep.errors import Mech2epError


def _reference(n: int = 6) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    return {
        "positions": rng.normal(size=(n, 3)),
        "fiber": np.tile([1.0, 0, 0], (n, 1)),
        "sheet": np.tile([0, 1.0, 0], (n, 1)),
        "scar": np.arange(n) % 3 == 0,
        "region": np.arange(n, dtype=np.uint8) % 4,
    }


def _write(path, frames: int = 3, fail_at: int | None = None, **kwargs):
    with StoreWriter(path, _reference(), frames, {"config": {"model": "AP"}}, **kwargs) as w:
        for k in range(frames):
            if k == fail_at:
                raise RuntimeError("simulated crash")
            w.frame(k, 10.0 * k, np.full(6, k / frames))
    return path


def test_round_trip(tmp_path) -> None:
    store = open_store(_write(tmp_path / "a.zarr"))
    assert np.allclose(store.time, [0, 10, 20])
    assert store.voltage().shape == (3, 6) and store.voltage().dtype == np.float16
    assert np.allclose(store.voltage(2), 2 / 3, atol=1e-3)
    assert np.array_equal(store.reference("scar"), _reference()["scar"])
    assert store.attrs["status"] == "complete" and store.attrs["config"] == {"model": "AP"}
    assert not store.has_positions


def test_a_crash_leaves_nothing_behind(tmp_path) -> None:
    with pytest.raises(RuntimeError):
        _write(tmp_path / "b.zarr", fail_at=1)
    assert list(tmp_path.iterdir()) == []


def test_an_existing_store_is_kept_unless_replaced_by_a_complete_one(tmp_path) -> None:
    path = _write(tmp_path / "c.zarr")
    with pytest.raises(Mech2epError, match="exists"):
        _write(path)
    with pytest.raises(RuntimeError):
        _write(path, fail_at=2, overwrite=True)
    assert open_store(path).attrs["status"] == "complete"  # the old one, intact
    _write(path, frames=4, overwrite=True)
    assert len(open_store(path).time) == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.zarr"]


def test_incomplete_or_foreign_directories_are_refused(tmp_path) -> None:
    with pytest.raises(Mech2epError, match="not a simulation store"):
        open_store(tmp_path / "nothing.zarr")
    with pytest.raises(Mech2epError, match="frames"):
        with StoreWriter(tmp_path / "d.zarr", _reference(), 3, {}) as w:
            w.frame(0, 0.0, np.zeros(6))  # two frames never written


def test_simulate_no_mechanics_writes_a_store(tmp_path) -> None:
    out = tmp_path / "sim.zarr"
    result = mech2ep(
        "simulate",
        "--no-mechanics",
        "--template",
        "2",
        "--dp",
        "4",
        "--model",
        "MS",
        "--duration",
        "40",
        "--dt-save",
        "10",
        "--heterogeneity",
        "0.2",
        "--scar-fraction",
        "0.1",
        "--out",
        str(out),
    )
    assert result.returncode == 0, result.stderr
    store = open_store(out)
    assert np.allclose(store.time, [0, 10, 20, 30, 40])
    assert store.voltage().max() > 0.5  # the S1 site fired
    scar = store.reference("scar")
    assert abs(scar.mean() - 0.1) < 0.01
    assert np.all(store.voltage()[:, scar] == 0)
    assert store.attrs["config"]["electrophysiology"]["model"] == "MS"
    assert store.attrs["restarts"] == 0 and not store.has_positions


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--no-mechanics", "--model", "XY"], "--model = 'XY'"),
        (["--material", "rubber"], "--material = 'rubber'"),
        (["--k-t", "-5"], "--k-t = -5"),
        (["--no-mechanics", "--scar-fraction", "2"], "--scar-fraction = 2"),
        (["--no-mechanics", "--out", "sim.h5"], ".zarr"),
        (["--no-mechanics", "--device", "tpu"], "--device"),
    ],
)
def test_simulate_bad_input_is_one_line_error(tmp_path, args, message) -> None:
    result = mech2ep("simulate", "--dp", "6", "--duration", "40", *args, cwd=tmp_path)
    assert result.returncode == 1
    lines = [line for line in result.stderr.strip().splitlines() if "CUDA" not in line]
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], result.stderr
    assert not list(tmp_path.glob("*.zarr")) and not list(tmp_path.glob(".*"))


def test_simulate_refuses_a_heart_without_fibres(tmp_path, heart3) -> None:
    import pyvista as pv

    from mech2ep.geometry import save_heart

    path = save_heart(heart3, tmp_path / "heart.vtu")
    grid = pv.read(path)
    del grid.point_data["fiber"]
    grid.save(path)
    result = mech2ep(
        "simulate",
        "--no-mechanics",
        "--heart",
        str(path),
        "--duration",
        "40",
        "--out",
        str(tmp_path / "s.zarr"),
    )
    assert result.returncode == 1
    assert result.stderr.strip().startswith("error: ") and "fiber" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1

"""``mech2ep fem simulate``: the FEM store, what reads it, and bad input (issue 32.1, Tests).

Runs at the "very low" resolution (6 mm, ~1,800 nodes) and short durations; the store it
writes is read by the schema reader, ``predict`` (with the shipped model) and ``evaluate``
unchanged. Every bad input is one line on stderr, exit status 1, and nothing written.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cli_run import kill_once_writing, mech2ep
from mech2ep.data.scenario import Scenario
from mech2ep.data.schema import read_attrs
from mech2ep.data.simulator import get_simulator
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError


@pytest.fixture(scope="module")
def fem_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A FEM heart beating for 120 ms (7 frames, frames every 20 ms), mechanics on."""
    out = tmp_path_factory.mktemp("fem") / "fem.zarr"
    done = mech2ep(
        "fem", "simulate", "--resolution", "very-low", "--duration", "120", "--site", "LV",
        "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert f"wrote {out}" in done.stdout and "AP S1 from LV" in done.stdout
    return out


def test_the_fem_store_is_a_simulation_store(fem_store: Path) -> None:
    store = open_store(fem_store)
    info = read_attrs(store.attrs)
    assert (info.kind, info.simulator, info.model, info.protocol) == (
        "simulation",
        "fem",
        "AP",
        "S1",
    )
    n = info.particles
    assert store.reference("positions").shape == (n, 3)
    assert store.reference("fiber").shape == (n, 3) and store.reference("region").shape == (n,)
    fibre = np.asarray(store.reference("fiber"), float)
    assert np.allclose(np.linalg.norm(fibre, axis=1), 1.0, atol=1e-5)
    times = np.asarray(store.time)
    assert np.allclose(times, np.arange(7) * 20.0)
    voltage = np.asarray(store.voltage())
    assert voltage.shape == (7, n) and voltage.min() >= 0 and voltage.max() <= 1
    assert (voltage[-1] > 0.5).mean() > (voltage[1] > 0.5).mean() > 0  # the wave spreads
    positions = np.asarray(store.positions())
    moved = np.linalg.norm(positions[-1] - positions[0], axis=1)
    assert moved.max() > 0.1  # the heart contracts, mm
    region = np.asarray(store.reference("region"))
    assert set(np.unique(region)) <= {0, 1, 2, 3} and (region == 2).any()
    assert store.attrs["fem"]["mechanics"].startswith("quasi-static Holzapfel-Ogden")
    assert store.attrs["fem"]["linear_solver"] in ("superlu", "pardiso")  # "auto" resolved


def test_the_horizontal_base_stays_in_its_plane(fem_store: Path) -> None:
    """The paper's FEM boundary: base nodes keep their height (vertically fixed)."""
    store = open_store(fem_store)
    reference = np.asarray(store.reference("positions"), float)
    config = get_simulator("fem").load(store.attrs["config"])
    body = get_simulator("fem").body(config)
    base = body.mesh.base_nodes()
    last = np.asarray(store.positions())[-1]
    assert base.sum() > 10
    assert np.abs(last[base, 2] - reference[base, 2]).max() < 1e-4  # float32 store, mm
    assert np.abs(last[base, :2] - reference[base, :2]).max() > 1e-3  # but free to slide


def test_predict_and_evaluate_read_the_fem_store(fem_store: Path, tmp_path: Path) -> None:
    pytest.importorskip("torch")
    pytest.importorskip("ocnn")
    predicted = tmp_path / "pred.zarr"
    done = mech2ep("predict", "--input", str(fem_store), "--out", str(predicted))
    assert done.returncode == 0, done.stderr
    view = read_attrs(open_store(predicted).attrs)
    assert (view.kind, view.simulator, view.ground_truth) == ("prediction", "fem", True)
    report = tmp_path / "report"
    done = mech2ep(
        "evaluate", "--data", str(fem_store), "--out", str(report), "--viewer", "0",
        "--figures", "0",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    metrics = json.loads((report / "metrics.json").read_text())
    rows = [r for r in metrics["simulations"] if Path(r["store"]).resolve() == fem_store.resolve()]
    assert len(rows) == 1  # the FEM store was scored, once
    assert 0.0 <= rows[0]["mae"] <= 1.0 and 0.0 < rows[0]["mae_mean"] <= 1.0  # voltages in [0, 1]
    assert rows[0]["frames"] > 0


def test_a_scenario_maps_to_the_fem_and_back() -> None:
    fem = get_simulator("fem")
    scenario = Scenario(dp=6.0, seed=3, duration=200.0, k_t=90.0, settings={})
    config = fem.configure(scenario.model_copy(update={"settings": {}}))
    assert (config.seed, config.duration, config.mechanics.k_t) == (3, 200.0, 90.0)
    assert config.geometry.element_size == 6.0
    again = fem.configure(fem.describe(config).model_copy(update={"heart": None}))
    assert again == config
    assert fem.load(fem.dump(config)) == config


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"model": "MS"}, "electrophysiology.model"),
        ({"protocol": "S1S2"}, "electrophysiology.protocol"),
        ({"p_scar": 0.1}, "electrophysiology.p_scar"),
        ({"xi_h": 0.2}, "electrophysiology.xi_h"),
    ],
)
def test_a_scenario_the_fem_cannot_run_names_its_key(change: dict, key: str) -> None:
    with pytest.raises(Mech2epError, match=key):
        get_simulator("fem").configure(Scenario(dp=6.0, **change))


def _surface_file(path: Path, closed: bool) -> Path:
    import meshio

    theta = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = np.c_[np.cos(theta), np.sin(theta), np.zeros_like(theta)] * 20.0
    points = np.vstack([ring, [[0, 0, 15.0]], [[0, 0, -15.0]]])
    top = [[k, (k + 1) % 12, 12] for k in range(12)]
    bottom = [[(k + 1) % 12, k, 13] for k in range(12)]
    cells = top + (bottom if closed else [])
    meshio.write(path, meshio.Mesh(points, [("triangle", np.array(cells))]))
    return path


def _triangles_only_vtu(path: Path) -> Path:
    import meshio

    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    meshio.write(path, meshio.Mesh(points, [("triangle", np.array([[0, 1, 2]]))]))
    return path


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--site", "apex"], "--site"),
        (["--resolution", "0"], "--resolution"),
        (["--resolution", "-3"], "--resolution"),
        (["--resolution", "huge"], "--resolution"),
        (["--d-iso", "-0.1"], "--d-iso"),
        (["--d-ratio", "0.5"], "--d-ratio"),
        (["--duration", "10"], "shorter than one frame"),
        (["--dt-save", "0.15"], "whole number of time steps"),
        (["--material", "rubber"], "--material"),
        (["--boundary", "glued"], "--boundary"),
        (["--linear-solver", "umfpack"], "--linear-solver"),
        (["--drag", "-0.3"], "--drag"),
        (["--mesh", "missing.vtu"], "--mesh missing.vtu: no such file"),
        (["--surface", "missing.stl"], "--surface missing.stl: no such file"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(
    args: list[str], message: str, tmp_path: Path
) -> None:
    out = tmp_path / "bad.zarr"
    done = mech2ep("fem", "simulate", *args, "--out", str(out), cwd=tmp_path)
    assert done.returncode == 1, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines
    assert list(tmp_path.iterdir()) == [] or not out.exists()
    assert not out.exists()


@pytest.mark.parametrize("case", ["open surface", "triangles only", "gmsh cannot mesh"])
def test_bad_geometry_files_are_one_line_and_write_nothing(case: str, tmp_path: Path) -> None:
    out = tmp_path / "bad.zarr"
    if case == "open surface":
        args = ["--surface", str(_surface_file(tmp_path / "open.stl", closed=False))]
        expected = "closed"
    elif case == "triangles only":
        args = ["--mesh", str(_triangles_only_vtu(tmp_path / "tri.vtu"))]
        expected = "tetrahedra"
    else:  # a closed surface meshed at an element size larger than itself
        args = ["--surface", str(_surface_file(tmp_path / "s.stl", closed=True))]
        args += ["--resolution", "500"]
        expected = "element size 500 mm is too large"
    done = mech2ep("fem", "simulate", *args, "--duration", "40", "--out", str(out))
    assert done.returncode == 1, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    assert expected in lines[0], lines
    assert not out.exists()


def test_a_killed_fem_run_leaves_nothing_under_its_name(tmp_path: Path) -> None:
    """SIGKILL once the run writes (its temporary store exists): no store under --out."""
    out = tmp_path / "killed.zarr"
    kill_once_writing("fem", "simulate", "--resolution", "very-low", "--duration", "2000", out=out)
    assert not out.exists()


def test_max_wall_stops_the_fem_run_cleanly(tmp_path: Path) -> None:
    out = tmp_path / "slow.zarr"
    done = mech2ep(
        "fem", "simulate", "--resolution", "very-low", "--duration", "5000", "--max-wall", "3",
        "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "--max-wall 3 s reached" in lines[0], lines
    assert not out.exists() and not list(tmp_path.glob(".slow.zarr.*"))

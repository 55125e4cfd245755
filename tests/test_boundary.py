"""The simulator-neutral boundary (issue 31.2): a dataset draws scenarios, a simulator turns
them into its own configuration and runs them into a store, and every reader takes the
store through its attribute schema. A fake simulator writing wave stores plugs in through
the registry and goes through ``dataset build``, ``dataset info``, ``evaluate``'s reader and
``predict`` unchanged: a second simulator needs nothing threaded through them."""

from __future__ import annotations

import json
import shutil
from collections.abc import Collection, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from typer.testing import CliRunner

from mech2ep.cli.main import app
from mech2ep.config import Strict
from mech2ep.data import StoreWriter, open_store
from mech2ep.data.build import build_dataset, dataset_info, read_manifest, simulation_config
from mech2ep.data.collect import collect_stores
from mech2ep.data.scenario import DOTTED, Scenario
from mech2ep.data.schema import SCHEMA_VERSION, check_attrs, read_attrs
from mech2ep.data.simulator import (
    FrameRecorder,
    get_simulator,
    register_simulator,
    simulator_for,
    simulator_names,
    unregister_simulator,
)
from mech2ep.data.spec import configure, draw, parse_spec, spec_hash
from mech2ep.errors import Mech2epError
from mech2ep.registry import DEFAULT_SIMULATOR, SIMULATORS
from mech2ep.sim.config import SimulationConfig

DRAWS = Path(__file__).parent / "data" / "default_draws.json"


# ---- SPH behind the interface: the draws of before ---------------------------------------------
def test_the_default_scenarios_map_to_the_configurations_drawn_before_the_boundary() -> None:
    """``draw`` returned SimulationConfig before; the same spec's scenarios through
    SPHSimulator give the same configurations, key for key and bit for bit, and the hash."""
    recorded = json.loads(DRAWS.read_text())
    spec = parse_spec({})
    sph = get_simulator("sph")
    for index, expected in enumerate(recorded["configs"]):
        scenario = draw(spec, 0, index)
        assert isinstance(scenario, Scenario)
        config = sph.configure(scenario)
        assert sph.dump(config) == expected
        assert configure(spec, scenario) == config
        # the scenario a store records runs the same configuration again; it is the drawn
        # one but for the S2 radius, which a focal draw leaves to the simulator's default
        described = sph.describe(config)
        assert sph.configure(described) == config
        assert described.model_copy(update={"s2_radius": scenario.s2_radius}) == scenario
    assert spec_hash(spec) == recorded["spec_hash"]


def test_every_scenario_field_is_a_key_of_the_sph_configuration() -> None:
    """The dotted names are SPH's own keys, so manifest rows and schema-1 stores read alike."""
    from mech2ep.config import flatten

    keys = set(flatten(SimulationConfig().model_dump(mode="json")))
    assert set(DOTTED.values()) <= keys
    assert set(DOTTED) == set(Scenario.model_fields) - {"settings"}


def test_the_registry_names_the_shipped_simulators() -> None:
    assert SIMULATORS == simulator_names()[: len(SIMULATORS)] and DEFAULT_SIMULATOR == "sph"
    assert simulator_for(SimulationConfig()).name == "sph"
    with pytest.raises(Mech2epError, match="simulator 'xyz': choose sph"):
        get_simulator("xyz")
    with pytest.raises(Mech2epError, match="simulator"):
        parse_spec({"simulator": "xyz"})


def test_a_fixed_key_goes_to_the_scenario_or_to_the_simulators_settings() -> None:
    spec = parse_spec({"fixed": {"electrophysiology.d_iso": 0.25, "mechanics.mass_scaling": 50}})
    scenario = draw(spec, 0, 0)
    assert scenario.d_iso == 0.25 and scenario.settings == {"mechanics.mass_scaling": 50}
    assert configure(spec, scenario).mechanics.mass_scaling == 50
    with pytest.raises(Mech2epError, match=r"^dataset spec: electrophysiology\.d_iso = -1"):
        parse_spec({"fixed": {"electrophysiology.d_iso": -1}})
    with pytest.raises(Mech2epError, match=r"^dataset spec: mechanics\.bogus"):
        parse_spec({"fixed": {"mechanics.bogus": 1}})


# ---- the heart's own spacing (issue 31.2, 5) ---------------------------------------------------
@pytest.fixture(scope="module")
def heart_file(tmp_path_factory: pytest.TempPathFactory, heart3: Any) -> Path:
    from mech2ep.geometry import save_heart

    return save_heart(heart3, tmp_path_factory.mktemp("heart") / "heart.vtu")


def test_simulate_with_a_heart_file_takes_its_spacing_and_that_spacings_defaults(
    heart_file: Path,
) -> None:
    """FK S1S2 is calibrated by default below 2.5 mm, raw above: a dp-3 heart file runs raw
    (it ran at the dp-2 default before), and a --dp that disagrees with the heart is refused."""
    from mech2ep.cli.simulate import simulation_settings

    given = {
        "geometry.heart": ("--heart", heart_file),
        "electrophysiology.model": ("--model", "FK"),
        "electrophysiology.protocol": ("--protocol", "S1S2"),
    }
    settings, _ = simulation_settings(None, given)
    ep = settings.electrophysiology
    assert settings.geometry.dp == 3.0 and (ep.calibrate_cv, ep.cv_fraction) == (False, 1.0)
    generated, _ = simulation_settings(None, {**given, "geometry.heart": ("--heart", None)})
    assert generated.electrophysiology.calibrate_cv is True  # dp 2: FK at 25 %
    with pytest.raises(Mech2epError, match=r"^--dp 2\.0: the heart file .* 3 mm"):
        simulation_settings(None, {**given, "geometry.dp": ("--dp", 2.0)})


def test_a_spec_with_a_heart_file_calibrates_for_the_hearts_spacing(heart_file: Path) -> None:
    ep = {"models": ["FK"], "protocols": ["S1S2"]}
    fixed = parse_spec({"electrophysiology": ep, "fixed": {"geometry.heart": str(heart_file)}})
    assert "FK" not in fixed.electrophysiology.calibrate_cv["S1S2"]  # dp 3's default
    assert draw(fixed, 0, 0).calibrate_cv is False
    assert draw(parse_spec({"electrophysiology": ep}), 0, 0).calibrate_cv is True  # dp 2's


# ---- a second simulator plugs in ---------------------------------------------------------------
class WaveConfig(Strict):
    """The fake simulator's configuration: a planar wave across a cubic lattice."""

    seed: int = 0
    model: str = "AP"
    protocol: str = "S1"
    p_scar: float = 0.0
    dp: float = 2.0
    dt_save: float = 10.0
    frames: int = 8
    side: int = 6


class WaveRun:
    """A planar front crossing the lattice; each point moves 0.4 mm along z times its voltage."""

    def __init__(self, positions: NDArray[np.float64], config: WaveConfig) -> None:
        self.config, self.positions = config, positions
        n = len(positions)
        self.reference = {
            "positions": positions,
            "fiber": np.tile([1.0, 0.0, 0.0], (n, 1)),
            "sheet": np.tile([0.0, 1.0, 0.0], (n, 1)),
            "scar": np.zeros(n, dtype=bool),
            "region": np.zeros(n, dtype=np.uint8),
        }
        self.n_frames, self.with_positions = config.frames, True
        self.duration = config.dt_save * (config.frames - 1)

    def provenance(self) -> dict[str, Any]:
        return {"particles": len(self.positions), "dp_mm": self.config.dp, "wave": "planar"}

    def run(self, record: FrameRecorder) -> dict[str, Any]:
        x, dp = self.positions, self.config.dp
        s = x[:, 0] - x[:, 0].min()
        for k in range(self.n_frames):
            v = 1.0 / (1.0 + np.exp(-(1.5 * dp * k - 2 * dp - s) / dp))
            record(k, self.config.dt_save * k, v, x + 0.4 * v[:, None] * np.array([0, 0, 1.0]))
        return {"restarts": 0, "steps": self.n_frames}


class WaveSimulator:
    """Implements :class:`mech2ep.data.simulator.Simulator` and imports nothing from sim."""

    name = "wave"

    def __init__(self) -> None:
        self.checked: list[int] = []  # the indices of the plans it was asked to check

    def configure(self, scenario: Scenario, *, device: str | None = None) -> WaveConfig:
        return WaveConfig(
            seed=scenario.seed,
            model=scenario.model,
            protocol=scenario.protocol,
            p_scar=scenario.p_scar,
            dp=scenario.dp,
            **scenario.settings,
        )

    def from_sources(
        self, path: Path | None, overrides: Mapping[str, Any], flags: Any = None
    ) -> WaveConfig:
        return self.configure(Scenario(**Scenario.dotted_fields(overrides)))

    def load(self, data: Mapping[str, Any]) -> WaveConfig:
        return WaveConfig.model_validate(dict(data))

    def dump(self, config: WaveConfig) -> dict[str, Any]:
        return config.model_dump(mode="json")

    def describe(self, config: WaveConfig) -> Scenario:
        return Scenario(
            seed=config.seed,
            model=config.model,
            protocol=config.protocol,
            p_scar=config.p_scar,
            dp=config.dp,
            dt_save=config.dt_save,
            duration=config.dt_save * (config.frames - 1),
            mechanics=True,
        )

    def check_device(self, device: str) -> None:
        pass

    def check(self, configs: Mapping[int, Mapping[str, Any]], fixed: Collection[str] = ()) -> None:
        self.checked.extend(configs)

    def body(self, config: WaveConfig) -> NDArray[np.float64]:
        axis = config.dp * np.arange(config.side)
        grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1)
        return grid.reshape(-1, 3) + np.random.default_rng(config.seed).uniform(-20, 20, 3)

    def prepare(self, body: NDArray[np.float64], config: WaveConfig) -> WaveRun:
        return WaveRun(body, config)


@pytest.fixture
def wave_simulator() -> Iterator[WaveSimulator]:
    register_simulator("wave", WaveSimulator, WaveConfig)
    try:
        yield get_simulator("wave")  # type: ignore[misc]
    finally:
        unregister_simulator("wave")


@pytest.fixture
def in_process_scheduler() -> Iterator[str]:
    """A Dask scheduler with one worker thread in this process (it sees the registration)."""
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        dashboard_address=None,
        scheduler_kwargs={"dashboard_address": ":0"},
    ) as cluster:
        yield cluster.scheduler_address


def test_a_second_simulator_runs_through_the_build_and_every_reader(
    wave_simulator: WaveSimulator, in_process_scheduler: str, tmp_path: Path
) -> None:
    spec = parse_spec({"n": 3, "simulator": "wave", "scar": True})
    assert spec_hash(spec) != spec_hash(parse_spec({"n": 3, "scar": True}))  # it names it
    out = tmp_path / "ds"
    summary = build_dataset(spec, out, scheduler=in_process_scheduler)
    assert (summary.completed, summary.failed) == (3, 0)
    assert wave_simulator.checked == [0, 1, 2]  # the whole plan, before any task

    rows = read_manifest(out)
    for row in rows:
        scenario = draw(spec, 0, row["index"])
        # the simulator's own keys, then the Table 3 parameters by their dotted names
        assert row["parameters"]["frames"] == 8
        assert row["parameters"]["electrophysiology.model"] == scenario.model
        assert row["parameters"]["geometry.dp"] == 2.0
        store = open_store(out / row["store"])
        info = read_attrs(store.attrs)
        assert (info.schema, info.kind, info.simulator) == (SCHEMA_VERSION, "simulation", "wave")
        assert (info.model, info.protocol, info.dp, info.particles) == (
            scenario.model,
            scenario.protocol,
            2.0,
            216,
        )
        assert info.scar_fraction == pytest.approx(scenario.p_scar)
        assert store.attrs["config"] == simulation_config(spec, 0, row["index"]).model_dump()

    # dataset info, in Python and on the command line
    info = dataset_info(out)
    assert info["complete"] == 3 and {(c["model"], c["protocol"]) for c in info["counts"]} == {
        ("AP", "S1"),
        ("AP", "S1S2"),
        ("FK", "S1"),
    }
    shown = CliRunner().invoke(app, ["dataset", "info", str(out)])
    assert shown.exit_code == 0, shown.output
    assert "3 of 3 complete" in shown.output and "FK" in shown.output

    # evaluate's reader: the Table 3 parameters from the schema
    from mech2ep.analysis.evaluate import store_parameters

    first = open_store(out / "sims" / "00000.zarr")
    parameters = store_parameters(first.attrs)
    assert (parameters["model"], parameters["protocol"], parameters["dp"]) == ("AP", "S1", 2.0)
    assert parameters["scar"] is (draw(spec, 0, 0).p_scar > 0)

    # predict: the input store's description carries over
    from mech2ep.nn.checkpoint import save_checkpoint
    from mech2ep.nn.model import Mech2epModel, ModelConfig
    from mech2ep.nn.network import SIZES
    from mech2ep.nn.predict import predict_to_store

    checkpoint = save_checkpoint(
        tmp_path / "m.pt", Mech2epModel(ModelConfig(network=SIZES["tiny"], voxel_size=3.0))
    )
    predicted = open_store(predict_to_store(checkpoint, first.where, tmp_path / "p.zarr"))
    view = read_attrs(predicted.attrs)
    assert (view.kind, view.simulator, view.model, view.ground_truth) == (
        "prediction",
        "wave",
        "AP",
        True,
    )
    assert predicted.attrs["scenario"] == first.attrs["scenario"]
    assert predicted.attrs["input_attrs"]["wave"] == "planar"

    # a resume names the recorded simulator
    with pytest.raises(Mech2epError, match="built with --simulator wave, not sph"):
        build_dataset(None, out, simulator="sph")


def test_simulate_to_store_dispatches_on_the_configurations_simulator(
    wave_simulator: WaveSimulator, tmp_path: Path
) -> None:
    from mech2ep.data.simulation import build_heart, simulate_to_store

    config = wave_simulator.configure(Scenario(model="MS", protocol="S1S2", seed=4))
    times: list[float] = []
    path = simulate_to_store(
        build_heart(config), config, tmp_path / "w.zarr", progress=lambda t, _: times.append(t)
    )
    store = open_store(path)
    assert store.attrs["simulator"] == "wave" and store.attrs["restarts"] == 0
    assert times == [10.0 * k for k in range(8)] and store.positions().shape == (8, 216, 3)
    assert read_attrs(store.attrs).model == "MS"


# ---- the schema --------------------------------------------------------------------------------
def _reference(n: int) -> dict[str, NDArray[Any]]:
    return {
        "positions": np.zeros((n, 3)),
        "fiber": np.zeros((n, 3)),
        "sheet": np.zeros((n, 3)),
        "scar": np.zeros(n, dtype=bool),
        "region": np.zeros(n, dtype=np.uint8),
    }


def test_a_store_that_states_the_schema_is_checked_before_it_is_kept(tmp_path: Path) -> None:
    attrs = {"schema": SCHEMA_VERSION, "version": "x", "particles": 4, "seed": 1, "dp_mm": 2.0}
    with pytest.raises(Mech2epError, match="attribute simulator missing"):
        with StoreWriter(tmp_path / "s.zarr", _reference(4), 1, attrs) as writer:
            writer.frame(0, 0.0, np.zeros(4))
    assert not list(tmp_path.iterdir())  # nothing kept, not even the temporary store
    scenario = Scenario().model_dump(mode="json", exclude={"settings"})
    good = {**attrs, "simulator": "x", "scenario": scenario, "config": {}, "status": "complete"}
    check_attrs(good)
    with pytest.raises(Mech2epError, match="attribute particles = 'four': not of type int"):
        check_attrs({**good, "particles": "four"})
    with pytest.raises(Mech2epError, match=r"attribute scenario: model = 'XX'"):
        check_attrs({**good, "scenario": {**scenario, "model": "XX"}})
    with pytest.raises(Mech2epError, match="store schema 3, newer than this mech2ep reads"):
        read_attrs({**good, "schema": 3})


def test_a_store_written_before_the_schema_reads_from_its_old_layout(tmp_path: Path) -> None:
    """Schema 1: no ``schema`` attribute; the Table 3 parameters from the SPH
    configuration's dotted keys, or None where a store records another layout."""
    config = SimulationConfig.model_validate(
        {"seed": 3, "geometry": {"dp": 3.0}, "electrophysiology": {"model": "MS", "p_scar": 0.1}}
    )
    path = tmp_path / "old.zarr"
    attrs = {"config": config.model_dump(mode="json"), "seed": 3, "dp_mm": 3.0, "particles": 4}
    with StoreWriter(path, _reference(4), 1, attrs) as writer:
        writer.frame(0, 0.0, np.zeros(4))
    info = read_attrs(open_store(path).attrs)
    assert (info.schema, info.simulator, info.model, info.protocol) == (1, "sph", "MS", "S1")
    assert (info.dp, info.seed, info.scar, info.dt_save) == (3.0, 3, True, 20.0)
    from stores import write_store

    foreign = read_attrs(open_store(write_store(tmp_path / "foreign.zarr")).attrs)
    assert (foreign.schema, foreign.simulator, foreign.model, foreign.dp) == (1, None, None, None)


# ---- collecting stores -------------------------------------------------------------------------
def test_collect_stores_takes_folders_and_urls(tmp_path: Path) -> None:
    import fsspec

    from waves import write_wave_store

    root = tmp_path / "ds"
    for i in range(2):
        write_wave_store(root / "sims" / f"{i:05d}.zarr", seed=i, side=3, frames=2)
    (root / "sims" / "notes.txt").write_text("not a store\n")
    local = [str(root / "sims" / f"{i:05d}.zarr") for i in range(2)]
    assert collect_stores([root]) == local
    assert collect_stores([str(root / "sims"), local[0]]) == local  # each store once
    url = f"file://{root}"
    assert collect_stores([url]) == [f"file://{p}" for p in local]
    assert collect_stores([f"{url}/sims/00001.zarr"]) == [f"file://{local[1]}"]

    memory = fsspec.filesystem("memory")
    memory.put(str(root), "/boundary-ds", recursive=True)
    try:
        found = collect_stores(["memory://boundary-ds"])
        assert found == [f"memory://boundary-ds/sims/{i:05d}.zarr" for i in range(2)]
        with pytest.raises(Mech2epError, match="no such dataset or store"):
            collect_stores(["memory://boundary-nowhere"])
    finally:
        memory.rm("/boundary-ds", recursive=True)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(Mech2epError, match="holds no simulation stores"):
        collect_stores([f"file://{empty}"])
    shutil.rmtree(root)
    with pytest.raises(Mech2epError, match="no such dataset or store"):
        collect_stores([root])

"""The coupled electromechanical run: causality, the store, failures and the CLI."""

from __future__ import annotations

import numpy as np
import pytest

from cli_run import kill_once_writing, mech2ep
from mech2ep.data.store import open_store
from mech2ep.errors import Mech2epError
from mech2ep.sim.config import SimulationConfig
from mech2ep.sim.coupled import run as run_coupled
from mech2ep.sim.electromechanics import heart_solid
from mech2ep.sim.ep import ActivationTimes, EPConfig, EPSimulation, frame_observer
from mech2ep.sim.solid import SolidConfig


def test_the_wave_causes_the_contraction(heart3) -> None:
    """Tissue the wave has reached shortens along its fibres; tissue it has not, does not.

    An AP focal beat on the dp = 3 mm heart, 160 ms: by then the wave has excited part of
    the heart. Excited particles (voltage above 0.5 for 60 ms or more) must have a mean
    fibre stretch below 1 by a clear margin; particles still at rest must not.
    """
    ep = EPSimulation(
        heart3.positions,
        heart3.volume,
        heart3.fiber,
        heart3.dp,
        EPConfig(duration=160.0, dt_save=20.0, interval=1000.0, seed=1, d_iso=0.2),
    )
    solid = heart_solid(heart3, SolidConfig(), ep.setup.het.scar, device="cpu")
    times = ActivationTimes(heart3.n_particles)
    run_coupled(ep, solid, [frame_observer(times)])
    stretch = np.linalg.norm(
        np.einsum("nab,nb->na", solid.deformation_gradient(solid.displacement()), heart3.fiber),
        axis=1,
    )
    excited = times.times <= 100.0
    resting = np.isnan(times.times)
    assert excited.sum() > 50 and resting.sum() > 50
    assert stretch[excited].mean() < 0.99  # shortened by > 1 %
    assert abs(stretch[resting].mean() - 1.0) < 0.25 * (1.0 - stretch[excited].mean())
    assert np.linalg.norm(solid.displacement(), axis=1).max() > 0.2  # it moved, in mm


def test_config_rejects_unknown_keys(tmp_path) -> None:
    path = tmp_path / "sim.yaml"
    path.write_text("mechanics:\n  stiffness: 3\n")
    with pytest.raises(Mech2epError, match=r"mechanics.stiffness: Extra inputs"):
        SimulationConfig.from_sources(path)
    path.write_text("electrophysiology: {model: ms, protocol: s1-s2}\nmechanics: {k_t: 90}\n")
    config = SimulationConfig.from_sources(path, {"mechanics.k_a": 1.2})
    ep = config.ep_config()
    assert (ep.model, ep.protocol, ep.duration, ep.d_iso) == ("MS", "S1S2", 3900.0, 0.1)
    solid = config.solid_config()
    assert solid is not None and (solid.k_t, solid.k_a) == (90.0, 1.2)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("electrophysiology: {d_iso: -0.1}\n", "sim.yaml: electrophysiology.d_iso = -0.1"),
        ("mechanics: {cfl: 1.5}\n", "sim.yaml: mechanics.cfl = 1.5"),
        ("duration: .inf\n", "sim.yaml: duration = inf"),
        ("- a list\n", "sim.yaml: must be a mapping of keys to values, not a list"),
        ("geometry: {dp: [2]}\n", "sim.yaml: geometry.dp: Input should be a valid number"),
    ],
)
def test_yaml_errors_name_the_yaml_key_not_a_flag(tmp_path, text: str, message: str) -> None:
    """A YAML user is told the key's YAML path (not a command-line flag they never typed)."""
    path = tmp_path / "sim.yaml"
    path.write_text(text)
    with pytest.raises(Mech2epError) as caught:
        SimulationConfig.from_sources(path)
    assert message in str(caught.value) and "--" not in str(caught.value)


def test_the_solver_configs_are_the_validated_sections() -> None:
    """One set of defaults: the solver configs built directly equal those of the YAML path,
    but for the speed calibration, which the YAML path takes from the registry for the model,
    protocol and spacing (AP reentry at dp 2: the continuum speed) and a solver configuration
    built by hand states (raw unless asked)."""
    config = SimulationConfig.from_sources(None, {"electrophysiology.protocol": "S1S2"})
    assert config.ep_config() == EPConfig(protocol="S1S2", calibrate_cv=True)
    assert SimulationConfig().ep_config() == EPConfig()
    assert config.solid_config() == SolidConfig()
    assert EPConfig().d_iso == 0.3 and EPConfig(protocol="S1S2").duration == 3900.0


def test_simulate_writes_positions_and_voltage(tmp_path) -> None:
    out = tmp_path / "beat.zarr"
    config = tmp_path / "sim.yaml"
    config.write_text("mechanics: {material: wang, k_t: 110}\n")
    result = mech2ep(
        "simulate",
        "--config",
        str(config),
        "--dp",
        "4",
        "--duration",
        "60",
        "--dt-save",
        "20",
        "--seed",
        "3",
        "--out",
        str(out),
    )
    assert result.returncode == 0, result.stderr
    store = open_store(out)
    assert store.has_positions and np.allclose(store.time, [0, 20, 40, 60])
    positions = store.positions()
    reference = store.reference("positions")
    assert np.array_equal(positions[0], reference)  # frame 0 is the reference state
    moved = np.linalg.norm(positions[-1] - reference, axis=1)
    assert 0.01 < moved.max() < 10.0  # mm: the stimulus site began to contract
    attrs = store.attrs
    assert attrs["config"]["mechanics"]["material"] == "wang"
    assert attrs["config"]["mechanics"]["k_t"] == 110
    assert attrs["mechanics_substeps"] > 0 and attrs["mechanics_dt_ms"] > 0


def test_a_killed_run_leaves_no_store(tmp_path) -> None:
    out = tmp_path / "killed.zarr"
    kill_once_writing("simulate", "--dp", "4", "--duration", "2000", out=out, settle=1.0)
    assert not out.exists()


def test_max_wall_stops_cleanly(tmp_path) -> None:
    out = tmp_path / "slow.zarr"
    result = mech2ep(
        "simulate", "--dp", "4", "--duration", "5000", "--max-wall", "2", "--out", str(out)
    )
    assert result.returncode == 1
    lines = [line for line in result.stderr.strip().splitlines() if "CUDA" not in line]
    assert len(lines) == 1 and "--max-wall 2 s reached" in lines[0]
    assert not out.exists() and not list(tmp_path.glob(".slow.zarr.*"))


def test_mechanics_failure_names_time_and_particle(heart3) -> None:
    """A hopeless configuration (huge tension on a soft, barely compressible-free material)
    stops with one line naming the time and the particle."""
    ep = EPSimulation(
        heart3.positions,
        heart3.volume,
        heart3.fiber,
        heart3.dp,
        EPConfig(duration=400.0, dt_save=20.0, interval=1000.0, seed=1, d_iso=0.2),
    )
    solid = heart_solid(
        heart3,
        SolidConfig(material="holzapfel", k_a=0.8, k_t=120, tension_scale=100.0, young=5.0),
        ep.setup.het.scar,
        device="cpu",
    )
    with pytest.raises(
        Mech2epError, match=r"t = \d+\.\d ms: mechanics (failed|diverged).*particle \d+"
    ):
        run_coupled(ep, solid)

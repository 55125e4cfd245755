"""The one registry of names and defaults (mech2ep.registry): every implementation registers
the registry's names, the CLI's help lists them with the defaults the configuration takes, and
``simulate`` and a dataset's draw resolve the same electrophysiology for the same model,
protocol and spacing (docs/decisions.md, "One registry of defaults (issue 31.1)")."""

from __future__ import annotations

import inspect
import re
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from mech2ep import registry
from mech2ep.cli.main import app
from mech2ep.cli.simulate import simulation_settings
from mech2ep.data.spec import DatasetSpec, EPSpace, configure, draw
from mech2ep.errors import Mech2epError
from mech2ep.registry import MATERIALS, MODELS, PROTOCOLS, S2_RADIUS_MM, WINDOW
from mech2ep.sim import material, protocols
from mech2ep.sim.config import SimulationConfig
from mech2ep.sim.coupled import CEASED, run
from mech2ep.sim.ep import EPConfig, EPParams, EPSimulation
from mech2ep.sim.ionic._registry import _REGISTRY
from mech2ep.sim.solid import SolidConfig


def test_every_name_is_implemented_under_the_registry_name() -> None:
    assert tuple(_REGISTRY) == MODELS
    assert tuple(material.MATERIALS) == MATERIALS
    assert tuple(protocols.S2_RECOVERY_MS) == ("AP", "MS", "FK", "BOCF")
    assert set(protocols.S2_RECOVERY_MS) == set(MODELS)  # every model can run S1S2
    assert CEASED == protocols.QUIET  # one threshold of silent tissue
    # the configurations' choices are the registry's, and their JSON schema lists them
    properties = EPParams.model_json_schema()["properties"]
    assert properties["model"]["enum"] == list(MODELS)
    assert properties["protocol"]["enum"] == list(PROTOCOLS)
    assert SolidConfig.model_json_schema()["properties"]["material"]["enum"] == list(MATERIALS)
    for name in MODELS:
        assert EPParams(model=name.lower()).model == name  # type: ignore[arg-type]


def test_the_window_is_one_number() -> None:
    """The sample window, the network's input channels and the frames prediction needs."""
    from mech2ep.data.samples import SampleDataset
    from mech2ep.nn.inputs import read_motion
    from mech2ep.nn.model import ModelConfig
    from mech2ep.nn.network import SIZES, NetworkConfig
    from mech2ep.nn.training import TrainConfig

    assert WINDOW == 6 and registry.FEATURES == 3 * (WINDOW - 1) == 15
    assert NetworkConfig().in_channels == registry.FEATURES
    assert all(network.in_channels == registry.FEATURES for network in SIZES.values())
    assert set(SIZES) == set(registry.NETWORK_SIZES)
    assert ModelConfig().window == WINDOW
    config = TrainConfig(data=["d"], out="o")
    assert config.window == WINDOW and config.network_config().in_channels == registry.FEATURES
    assert config.size == registry.DEFAULT_SIZE
    assert inspect.signature(SampleDataset).parameters["window"].default == WINDOW
    assert inspect.signature(read_motion).parameters["min_frames"].default == WINDOW


def _help(*command: str) -> str:
    """A command's help on one long line per option (no wrapping)."""
    result = CliRunner().invoke(app, [*command, "--help"], env={"COLUMNS": "400"})
    assert result.exit_code == 0, result.output
    return result.output


def _listed(text: str, before: str) -> tuple[list[str], str]:
    """The names listed after ``before`` ("a, b or c") and the default in brackets after."""
    found = re.search(re.escape(before) + r" ([\w, ]+?) \[([^\]]+)\]", text)
    assert found is not None, text
    names = re.split(r", | or ", found.group(1))
    return names, found.group(2)


def test_simulate_help_lists_the_implemented_names_and_the_configured_defaults() -> None:
    text = _help("simulate")
    default = SimulationConfig()
    models, model = _listed(text, "Ionic model:")
    assert models == list(_REGISTRY) and model == default.electrophysiology.model
    materials, chosen = _listed(text, "Passive law:")
    assert materials == list(material.MATERIALS) and chosen == default.mechanics.material
    assert f"Particle spacing, mm [{default.geometry.dp:g}]" in text
    for protocol in PROTOCOLS:
        ep = EPConfig(protocol=protocol)
        assert f"{ep.duration:g} for {protocol}" in text and f"{ep.d_iso:g} for {protocol}" in text
    assert "--no-calibrate-cv" in text and "BOCF 0.35" in text and "FK 0.25 below dp 2.5" in text
    sizes = _help("train")
    assert f"{' | '.join(registry.NETWORK_SIZES)} [{registry.DEFAULT_SIZE}]" in sizes


def _simulate_defaults(model: str, protocol: str, dp: float) -> SimulationConfig:
    """What ``mech2ep simulate --model M --protocol P --dp DP`` runs (no other flag)."""
    given: dict[str, tuple[str, Any]] = {
        "electrophysiology.model": ("--model", model),
        "electrophysiology.protocol": ("--protocol", protocol),
        "geometry.dp": ("--dp", dp),
        "electrophysiology.calibrate_cv": ("--calibrate-cv", None),  # not typed
    }
    settings, _ = simulation_settings(None, given)
    return settings


@pytest.mark.parametrize("dp", [2.0, 3.0])
@pytest.mark.parametrize("protocol", PROTOCOLS)
@pytest.mark.parametrize("model", MODELS)
def test_simulate_and_the_dataset_spec_resolve_the_same_electrophysiology(
    model: Any, protocol: Any, dp: float
) -> None:
    """The spec's default scenario for one model, protocol and spacing, drawn, against
    ``simulate`` with the same three flags: the same speed calibration, S2 sites, stimulus
    and restarts; the diffusivities a single run takes are the middle of the drawn ranges."""
    spec = DatasetSpec(dp=dp, electrophysiology=EPSpace(models=(model,), protocols=(protocol,)))
    drawn = configure(spec, draw(spec, 0, 0))
    given = _simulate_defaults(model, protocol, dp)
    a, b = drawn.ep_config(), given.ep_config()
    same = (
        "model", "protocol", "calibrate_cv", "cv_fraction", "s2_radius", "stimulus_radius",
        "stimulus_scale", "s2_repeats", "n_s2", "interval", "max_restarts", "duration",
    )  # fmt: skip
    assert {k: getattr(a, k) for k in same} == {k: getattr(b, k) for k in same}
    low, high = spec.electrophysiology.d_iso[protocol]
    assert low <= a.d_iso <= high and b.d_iso == pytest.approx(0.5 * (low + high))
    assert b.d_ratio == pytest.approx(np.mean(spec.electrophysiology.d_ratio))
    assert drawn.geometry.dp == given.geometry.dp == dp
    expected = registry.default_cv_fraction(model, protocol, dp)
    assert b.calibrate_cv == (expected is not None) and b.cv_fraction == (expected or 1.0)


def test_the_issue_heart_takes_the_measured_bocf_setting() -> None:
    """``simulate --no-mechanics --template 5 --seed 9090 --dp 3 --model BOCF --protocol S1S2``
    failed after 21 attempts with the solver's old default (raw) and lives with the spec's
    (35 % of the continuum speed): that is now the default of both."""
    ep = _simulate_defaults("BOCF", "S1S2", 3.0).ep_config()
    assert (ep.calibrate_cv, ep.cv_fraction, ep.s2_radius) == (True, 0.35, S2_RADIUS_MM)
    # a flag still wins, and a YAML key too
    off = SimulationConfig.from_sources(
        None, {"electrophysiology.model": "BOCF", "electrophysiology.protocol": "S1S2",
               "geometry.dp": 3.0, "electrophysiology.calibrate_cv": False},
    )  # fmt: skip
    assert (off.electrophysiology.calibrate_cv, off.electrophysiology.cv_fraction) == (False, 1.0)
    full = SimulationConfig.model_validate(
        {"geometry": {"dp": 3.0},
         "electrophysiology": {"model": "BOCF", "protocol": "S1S2", "calibrate_cv": True,
                               "cv_fraction": 1.0}},
    )  # fmt: skip
    assert full.electrophysiology.cv_fraction == 1.0
    # --calibrate-cv alone targets the model's measured fraction where there is one, else 1
    for model, fraction in (("BOCF", 0.35), ("FK", 1.0)):
        on = SimulationConfig.model_validate(
            {"geometry": {"dp": 3.0},
             "electrophysiology": {"model": model, "protocol": "S1S2", "calibrate_cv": True}},
        )  # fmt: skip
        assert on.electrophysiology.cv_fraction == fraction


def test_a_fraction_without_calibration_is_still_refused_in_one_line() -> None:
    with pytest.raises(Mech2epError, match="set calibrate_cv too") as info:
        SimulationConfig.from_sources(
            None,
            {"electrophysiology.model": "FK", "electrophysiology.protocol": "S1S2",
             "geometry.dp": 3.0, "electrophysiology.cv_fraction": 0.25},
        )  # fmt: skip
    assert "\n" not in str(info.value)


def test_restart_advice_names_the_setting_that_lives() -> None:
    cause = "S1S2: excitation ceased before 3900 ms"
    raw: dict[str, Any] = {"calibrate_cv": False, "cv_fraction": 1.0, "s2_radius": 20.0}
    advice = protocols.restart_advice(cause, model="BOCF", dp=3.0, **raw)
    assert "--calibrate-cv --cv-fraction 0.35" in advice and "40 mm S2 sites" in advice
    measured: dict[str, Any] = {"calibrate_cv": True, "cv_fraction": 0.35, "s2_radius": 40.0}
    advice = protocols.restart_advice(cause, model="BOCF", dp=3.0, **measured)
    assert "another seed" in advice and "--calibrate-cv" not in advice
    fk: dict[str, Any] = {"calibrate_cv": True, "cv_fraction": 1.0, "s2_radius": S2_RADIUS_MM}
    assert "--no-calibrate-cv" in protocols.restart_advice(cause, model="FK", dp=3.0, **fk)
    capture = "S1: the S1 stimulus at t = 0 ms did not capture (its wave never left the site)"
    assert "stimulus_radius" in protocols.restart_advice(capture, model="AP", dp=3.0, **raw)


def test_a_run_out_of_attempts_names_the_remedy() -> None:
    """A 6 mm block holds no reentry: the error after the last attempt names the measured
    setting this run did not use (MS at dp 1: the continuum speed, 40 mm sites)."""
    axes = [(np.arange(n) + 0.5) for n in (6, 6, 5)]
    x = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    n = len(x)
    config = EPConfig(
        model="MS", protocol="S1S2", d_iso=0.1, d_ratio=2.5, duration=600.0, dt_save=10.0,
        max_restarts=0, s2_radius=2.0,
    )  # fmt: skip
    ep = EPSimulation(x, np.ones(n), np.tile([1.0, 0.0, 0.0], (n, 1)), 1.0, config)
    with pytest.raises(Mech2epError) as info:
        run(ep)
    message = str(info.value)
    assert "ceased before 600 ms in 1 attempts" in message
    assert "--calibrate-cv --cv-fraction 1" in message and "40 mm S2 sites" in message
    assert "larger heart" not in message

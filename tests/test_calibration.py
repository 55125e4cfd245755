"""Speed calibration (issue 14.2): after it, plane waves at dp = 3 mm run within 5 % of the
continuum model's speed (a fine 1-D cable) along and across the fibres, where uncalibrated
they run at 8-74 % of it or block (docs/electrophysiology.md)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from mech2ep.errors import Mech2epError
from mech2ep.sim import calibration
from mech2ep.sim.calibration import cache_path, calibrated_diffusivity, speed_factor
from mech2ep.sim.conduction import cable_speed, planar_wave_speed, slab
from mech2ep.sim.config import simulated_diffusivity
from mech2ep.sim.ep import EPConfig, EPSimulation

DP, D_ISO, D_RATIO = 3.0, 0.1, 3.0  # Table 3's reentry diffusivity, where AP blocks across


@pytest.fixture(scope="module", autouse=True)
def private_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """One cache for the module (its factors are reused across tests), never the user's."""
    folder = tmp_path_factory.mktemp("cache")
    saved = os.environ.get("MECH2EP_CACHE")
    os.environ["MECH2EP_CACHE"] = str(folder)
    yield folder
    if saved is None:
        del os.environ["MECH2EP_CACHE"]
    else:
        os.environ["MECH2EP_CACHE"] = saved


def _measured(model: str, d_iso: float, d_ratio: float) -> tuple[float, float]:
    """(along, across) plane-wave speeds at DP, as the calibration measures them."""
    speeds = [
        planar_wave_speed(
            model, DP, d_iso, d_ratio, fibre, length=calibration.LENGTH,
            window=calibration.WINDOW, dt_max=None, dt_save=1.0, duration=1200.0,
        )
        for fibre in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    ]  # fmt: skip
    return speeds[0], speeds[1]


@pytest.mark.parametrize(
    "model", ["AP", *(pytest.param(m, marks=pytest.mark.slow) for m in ("FK", "MS", "BOCF"))]
)
def test_calibrated_waves_run_at_the_continuum_speed(model: str) -> None:
    raw_along, raw_across = _measured(model, D_ISO, D_RATIO)
    d_iso, d_ratio = calibrated_diffusivity(model, DP, D_ISO, D_RATIO)
    along, across = _measured(model, d_iso, d_ratio)
    target_along, target_across = cable_speed(model, D_ISO * D_RATIO), cable_speed(model, D_ISO)
    assert along == pytest.approx(target_along, rel=0.05), (raw_along, along, target_along)
    assert across == pytest.approx(target_across, rel=0.05), (raw_across, across, target_across)
    assert not raw_across > 0.95 * target_across  # it needed calibrating (AP: blocks)


def test_the_solver_uses_the_calibrated_values_and_the_cache(
    private_cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(calibration, "_table", dict)  # no shipped table: search, then cache
    calibrated = calibrated_diffusivity("AP", DP, D_ISO, D_RATIO)
    assert cache_path().parent == private_cache and cache_path().exists()

    def no_runs(*args: object) -> float:
        raise AssertionError("a cached factor was measured again")

    monkeypatch.setattr(calibration, "_slab_speed", no_runs)
    assert calibrated_diffusivity("AP", DP, D_ISO, D_RATIO) == calibrated
    x = slab(DP, length=30.0)
    n = len(x)
    config = EPConfig(model="AP", protocol="S1", d_iso=D_ISO, d_ratio=D_RATIO, duration=10.0,
                      dt_save=5.0, calibrate_cv=True)  # fmt: skip
    args = (x, np.full(n, DP**3), np.tile([1.0, 0.0, 0.0], (n, 1)), DP)
    diffusivity = simulated_diffusivity(config, DP)  # resolved before the solver is built
    assert diffusivity == calibrated
    sim = EPSimulation(*args, config, diffusivity=diffusivity)
    assert sim.setup.diffusivity == calibrated
    with pytest.raises(ValueError, match="calibrate_cv: give the solver its calibrated"):
        EPSimulation(*args, config)  # the solver does not calibrate
    raw = config.model_copy(update={"calibrate_cv": False})
    assert simulated_diffusivity(raw, DP) == (D_ISO, D_RATIO)
    assert EPSimulation(*args, raw).setup.diffusivity == (D_ISO, D_RATIO)


def test_a_speed_no_factor_reaches_is_a_one_line_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(calibration, "_slab_speed", lambda model, dp, d: 0.0)  # always blocks
    with pytest.raises(Mech2epError, match="speed calibration of AP at dp 3 mm"):
        calibration.searched_factor("AP", DP, 0.123)


#: (model, dp) rows the table must hold: every model at the CPU datasets' dp 3 and the paper's
#: dp 2 (where the dataset spec calibrates FK too); AP and MS also at dp 6 (quick coarse
#: builds, and the tests' tiny builds, which would otherwise search).
TABLE_ROWS = [(m, dp) for m in ("AP", "FK", "MS", "BOCF") for dp in (2, 3)] + [
    (m, 6) for m in ("AP", "MS")
]


def test_the_shipped_table_covers_table_3_at_the_dataset_spacing() -> None:
    """Each row of TABLE_ROWS has factors over D 0.1–1.6 mm²/ms (Table 3: D_iso 0.1–0.4, times
    a ratio up to 4), at most a factor √2 apart in D, each in the searched bracket."""
    factors = calibration._table()["factors"]
    for model, dp in TABLE_ROWS:
        row = factors[model][str(dp)]
        nodes = np.asarray(row["D"])
        assert nodes[0] <= 0.1 + 1e-9 and nodes[-1] >= 1.6 - 1e-9, model
        assert np.all(nodes[1:] / nodes[:-1] <= np.sqrt(2) * (1 + 1e-4)), model
        assert all(calibration.FACTOR_RANGE[0] < f < calibration.FACTOR_RANGE[1] for f in row["s"])


def test_a_factor_between_table_nodes_runs_at_the_continuum_speed(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """An AP draw's D between two nodes (0.2 < 0.25 < 0.283) takes the interpolated factor
    without any slab search, and a plane wave with it runs within 5 % of the 1-D cable."""
    d = 0.25
    monkeypatch.setattr(calibration, "searched_factor", lambda *a: pytest.fail("searched"))
    factor = speed_factor("AP", DP, d)
    row = calibration._table()["factors"]["AP"]["3"]
    below, above = max(x for x in row["D"] if x < d), min(x for x in row["D"] if x > d)
    f_below, f_above = (row["s"][row["D"].index(x)] for x in (below, above))
    assert min(f_below, f_above) <= factor <= max(f_below, f_above)
    along, _ = _measured("AP", d * factor, 1.0)
    assert along == pytest.approx(cable_speed("AP", d), rel=0.05)


def test_outside_the_table_the_factor_is_searched(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(calibration, "searched_factor", lambda model, dp, d: -1.0)
    assert speed_factor("AP", 2.5, 0.2) == -1.0  # a spacing the table has no row for
    assert speed_factor("AP", DP, 0.05) == -1.0  # below the table's smallest D
    assert speed_factor("AP", DP, 0.2) > 0  # a node


def test_a_fractional_target_runs_at_that_fraction_of_the_continuum_speed() -> None:
    """cv_fraction f calibrates to the continuum speed at f² D, which is f times the speed at
    D (the cable's speed scales as √D): AP at dp 3, D_iso 0.8 with f = 0.5 takes the table's
    node at 0.2 (no search), and its plane wave runs within 5 % of half the cable's speed."""
    d, f = 0.8, 0.5
    assert cable_speed("AP", f**2 * d) == pytest.approx(f * cable_speed("AP", d), rel=0.01)
    x = slab(DP, length=30.0)
    n = len(x)
    config = EPConfig(model="AP", protocol="S1", d_iso=d, d_ratio=1.0, duration=10.0,
                      dt_save=5.0, calibrate_cv=True, cv_fraction=f)  # fmt: skip
    diffusivity = simulated_diffusivity(config, DP)
    sim = EPSimulation(x, np.full(n, DP**3), np.tile([1.0, 0.0, 0.0], (n, 1)), DP, config,
                       diffusivity=diffusivity)  # fmt: skip
    assert sim.setup.diffusivity == diffusivity
    assert diffusivity == calibrated_diffusivity("AP", DP, f**2 * d, 1.0)
    along, _ = _measured("AP", *diffusivity)
    assert along == pytest.approx(f * cable_speed("AP", d), rel=0.05)
    with pytest.raises(Mech2epError, match="set calibrate_cv too"):
        EPConfig(model="AP", cv_fraction=f)


@pytest.mark.parametrize("dp", [2.0, 3.0])
def test_the_default_spec_calibrates_from_the_table(dp: float) -> None:
    """Every diffusivity a default-spec draw calibrates at dp 2 and 3 (f² × D_iso and f² × D_iso
    × D_ratio over Table 3's ranges, f each model's fraction at that spacing) lies within the
    table's nodes, so a dataset build with the defaults never searches."""
    from mech2ep.data.spec import DatasetSpec

    ep = DatasetSpec(dp=dp).electrophysiology
    for protocol, models in ep.calibrate_cv.items():
        low, high = ep.d_iso[protocol]
        for model, fraction in models.items():
            for d in (low, high, low * ep.d_ratio[0], high * ep.d_ratio[1]):
                assert calibration.table_factor(model, dp, fraction**2 * d) is not None, (
                    model, protocol, fraction**2 * d,
                )  # fmt: skip

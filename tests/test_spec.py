"""The dataset spec: Table 3 defaults, strict parsing, the balanced design, reproducible draws."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from mech2ep.cli.main import app
from mech2ep.data.spec import (
    DatasetSpec,
    EPSpace,
    configure,
    draw,
    load_spec,
    parse_spec,
    spec_hash,
    spec_to_yaml,
)
from mech2ep.errors import Mech2epError


def test_defaults_are_table_3():
    s = DatasetSpec()
    assert s.n == 1000 and s.scar is False and s.dp == 2.0
    assert s.geometry.templates == tuple(range(1, 11))
    assert s.geometry.n_deform == (8, 20)
    assert s.geometry.sigma_deform == (0.05, 0.3)
    assert s.geometry.theta_epi == (-90, -60)
    assert s.geometry.theta_span == (80, 120)
    ep = s.electrophysiology
    assert ep.models == ("AP", "FK", "MS", "BOCF") and ep.protocols == ("S1", "S1S2")
    assert ep.d_iso == {"S1": (0.2, 0.4), "S1S2": (0.1, 0.1)}
    assert ep.d_ratio == (2, 4) and ep.xi_h == (0, 0.3) and ep.p_scar == (0, 0.2)
    m = s.mechanics
    assert m.materials == ("holzapfel", "goktepe", "wang", "eriksson")
    assert m.k_a == (0.8, 1.2) and m.k_t == (80, 120) and m.young == (5, 15)
    assert s.dt_save == (13, 32)
    assert s.duration == {"S1": 2600, "S1S2": 3900}


def test_yaml_round_trip(tmp_path):
    s = DatasetSpec(n=16, scar=True)
    path = tmp_path / "spec.yaml"
    path.write_text(spec_to_yaml(s))
    assert load_spec(path) == s
    assert spec_hash(load_spec(path)) == spec_hash(s)


def test_parsing_normalises_names_and_scalars(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_text(
        "n: 8\nduration: {s1: 60, S1-S2: 90}\n"
        "electrophysiology: {models: [ap, bocf], d_iso: {S1: [0.2, 0.3], s1s2: 0.1}}\n"
        "mechanics: {materials: [Wang]}\n"
    )
    s = load_spec(path)
    assert s.electrophysiology.models == ("AP", "BOCF")
    assert s.electrophysiology.d_iso["S1S2"] == (0.1, 0.1)
    assert s.duration == {"S1": 60, "S1S2": 90}
    assert s.mechanics.materials == ("wang",)


@pytest.mark.parametrize(
    "data, words",
    [
        ({"nn": 3}, "nn"),
        ({"geometry": {"sigma": [0, 1]}}, "geometry.sigma"),
        ({"mechanics": {"k_a": [1.2, 0.8]}}, "low <= high"),
        ({"geometry": {"templates": [1, 99]}}, "templates"),
        ({"electrophysiology": {"models": ["XX"]}}, "models"),
        ({"fixed": {"mechanics.nope": 1}}, "nope"),
        ({"electrophysiology": {"d_iso": {"S1": [0.2, 0.4]}}}, "S1S2"),
    ],
)
def test_bad_spec_refused_with_its_key(data, words):
    with pytest.raises(Mech2epError, match=words):
        parse_spec(data)


def test_balanced_design_n16():
    s = DatasetSpec(n=16)
    counts = Counter((c.model, c.protocol) for c in (draw(s, 0, i) for i in range(s.n)))
    assert len(counts) == 8 and set(counts.values()) == {2}


def test_draw_reproducible_and_distinct():
    s = DatasetSpec()
    assert draw(s, 5, 3) == draw(DatasetSpec(n=7), 5, 3)  # n does not enter a draw
    configs = [draw(s, 5, i) for i in range(8)]
    assert len({c.seed for c in configs}) == 8
    assert len({c.sigma_deform for c in configs}) == 8
    assert draw(s, 6, 3).seed != configs[3].seed


def test_draws_within_ranges_and_scar_switch():
    s = DatasetSpec()
    scarred = DatasetSpec(scar=True)
    for i in range(40):
        c = draw(s, 1, i)
        assert 1 <= c.template <= 10 and 8 <= c.n_deform <= 20
        assert 0.05 <= c.sigma_deform <= 0.3 and -90 <= c.theta_epi <= -60
        assert 80 <= c.theta_endo - c.theta_epi <= 120
        assert 2 <= c.d_ratio <= 4 and 0 <= c.xi_h <= 0.3 and c.p_scar == 0
        if c.protocol == "S1":
            assert 0.2 <= c.d_iso <= 0.4 and c.duration == 2600
        else:
            assert c.d_iso == pytest.approx(0.1) and c.duration == 3900
        assert 0.8 <= c.k_a <= 1.2 and 80 <= c.k_t <= 120 and 5 <= c.young <= 15
        assert 13 <= c.dt_save <= 32
        with_scar = draw(scarred, 1, i)
        assert 0 <= with_scar.p_scar <= 0.2
        # the switch changes p_scar only
        assert with_scar.model_dump(exclude={"p_scar"}) == c.model_dump(exclude={"p_scar"})
    assert any(draw(scarred, 1, i).p_scar > 0 for i in range(40))


def test_fixed_replaces_drawn_values():
    s = parse_spec({"fixed": {"mechanics.material": "wang", "electrophysiology.max_restarts": 2}})
    assert {draw(s, 0, i).material for i in range(10)} == {"wang"}
    # a key that is no Table 3 parameter is a setting of the simulator's configuration
    assert draw(s, 0, 0).settings == {"electrophysiology.max_restarts": 2}
    assert configure(s, draw(s, 0, 0)).electrophysiology.max_restarts == 2


def test_hash_changes_with_spec_not_n():
    assert spec_hash(DatasetSpec()) == spec_hash(DatasetSpec(n=5))
    assert spec_hash(DatasetSpec()) != spec_hash(DatasetSpec(scar=True))


def test_cli_spec_prints_default_yaml():
    result = CliRunner().invoke(app, ["dataset", "spec"])
    assert result.exit_code == 0, result.output
    assert parse_spec(yaml.safe_load(result.output)) == DatasetSpec()
    scar = CliRunner().invoke(app, ["dataset", "spec", "--scar", "--n", "16"])
    assert parse_spec(yaml.safe_load(scar.output)) == DatasetSpec(scar=True, n=16)


@pytest.mark.parametrize(
    ("dp", "fk"),
    [(3.0, (False, 1.0)), (2.5, (False, 1.0)), (2.0, (True, 0.25)), (1.0, (True, 0.25))],
)
def test_default_s1s2_draws_calibrate_by_model_and_spacing_with_40_mm_sites(dp, fk):
    """The per-model setting measured in hearts (docs/decisions.md): AP and MS S1S2 draws at
    the continuum speed, BOCF at 35 % of it; FK raw at dp 3 but at 25 % of the continuum
    speed below 2.5 mm (measured at dp 2); focal draws raw; S2 sites 40 mm."""
    s = DatasetSpec(dp=dp)
    seen = {}
    for i in range(8):
        ep = configure(s, draw(s, 0, i)).electrophysiology
        seen[(ep.model, ep.protocol)] = (ep.calibrate_cv, ep.cv_fraction, ep.s2_radius)
    expected = {"AP": (True, 1.0), "MS": (True, 1.0), "BOCF": (True, 0.35), "FK": fk}
    for model, (calibrated, fraction) in expected.items():
        assert seen[(model, "S1S2")] == (calibrated, fraction, 40.0)
        assert seen[(model, "S1")][0] is False


def test_a_spec_keeps_the_calibration_it_states_or_records_whatever_its_spacing():
    """The spacing picks only the default: a stated setting (even none) stays, and a spec read
    back from its YAML (which records the setting) means the same at any dp."""
    stated = parse_spec({"dp": 2.0, "electrophysiology": {"calibrate_cv": {"S1S2": ["AP"]}}})
    assert stated.electrophysiology.calibrate_cv == {"S1S2": {"AP": 1.0}}
    assert (
        parse_spec(
            {"dp": 2.0, "electrophysiology": {"calibrate_cv": {}}}
        ).electrophysiology.calibrate_cv
        == {}
    )
    for dp in (2.0, 3.0):
        spec = DatasetSpec(dp=dp, electrophysiology=EPSpace(models=("FK",)))
        again = parse_spec(yaml.safe_load(spec_to_yaml(spec)))
        assert again == spec and spec_hash(again) == spec_hash(spec)
    # changing dp alone of a written spec does not carry the other spacing's default with it
    coarse = yaml.safe_load(spec_to_yaml(DatasetSpec(dp=3.0)))
    assert "FK" not in parse_spec({**coarse, "dp": 2.0}).electrophysiology.calibrate_cv["S1S2"]


def test_the_calibrated_models_field_reads_names_and_fractions_and_fixed_still_wins():
    # the field reads names as the other fields do; a fixed value still wins
    t = parse_spec({"electrophysiology": {"calibrate_cv": {"s1-s2": ["fk"], "S1": ["ap"]}}})
    assert t.electrophysiology.calibrate_cv == {"S1S2": {"FK": 1.0}, "S1": {"AP": 1.0}}
    assert [draw(t, 0, i).calibrate_cv for i in range(4)] == [
        True, False, False, True,  # AP S1, AP S1S2, FK S1, FK S1S2
    ]  # fmt: skip
    u = parse_spec({"fixed": {"electrophysiology.calibrate_cv": False}})
    assert not any(draw(u, 0, i).calibrate_cv for i in range(8))
    # a mapping gives each model its target as a fraction of the continuum speed
    v = parse_spec({"electrophysiology": {"calibrate_cv": {"S1S2": {"bocf": 0.35, "AP": 1}}}})
    ep = {(e.model, e.protocol): e for e in (draw(v, 0, i) for i in range(8))}
    assert (ep["BOCF", "S1S2"].calibrate_cv, ep["BOCF", "S1S2"].cv_fraction) == (True, 0.35)
    assert (ep["AP", "S1S2"].calibrate_cv, ep["AP", "S1S2"].cv_fraction) == (True, 1.0)
    assert (ep["BOCF", "S1"].calibrate_cv, ep["BOCF", "S1"].cv_fraction) == (False, 1.0)


@pytest.mark.parametrize("bad", [{"S1S2": ["XX"]}, {"S1S2": {"AP": 1.5}}, {"S1S2": {"AP": 0}}])
def test_bad_calibrated_model_is_one_line_naming_the_field(bad):
    with pytest.raises(Mech2epError, match="calibrate_cv") as info:
        parse_spec({"electrophysiology": {"calibrate_cv": bad}})
    assert "\n" not in str(info.value)


def test_a_dataset_spec_written_before_the_fields_keeps_its_meaning_and_hash(tmp_path):
    """tests/data/legacy_spec.yaml is the spec.yaml that an earlier version wrote for
    data/cpu-train-reentry-ap (no calibrate_cv or s2_radius keys); that version recorded the
    hash below in the dataset's dataset.json. Read back as a dataset's own spec it means what
    it meant (no model calibrated by the spec, 20 mm sites) and hashes as recorded, so the
    dataset still resumes; read as a new spec it takes today's defaults and hashes otherwise."""
    from mech2ep.data.location import dataset_dir, read_spec

    recorded = "edce3df2b52edc4cf4c67712294b7a6aba59818ad9afe9ec3ec95c27c42f4280"
    (tmp_path / "spec.yaml").write_text(
        (Path(__file__).parent / "data" / "legacy_spec.yaml").read_text()
    )
    old = read_spec(dataset_dir(tmp_path))
    assert old.electrophysiology.calibrate_cv == {} and old.electrophysiology.s2_radius == 20.0
    assert spec_hash(old) == recorded
    new = load_spec(tmp_path / "spec.yaml")
    assert new.electrophysiology.calibrate_cv["S1S2"] == {"AP": 1.0, "MS": 1.0, "BOCF": 0.35}
    assert spec_hash(new) != recorded
    # the fields hash only by what they do to the spec's own (model, protocol) pairs
    focal = {"electrophysiology": {"protocols": ["S1"]}}
    assert spec_hash(parse_spec(focal)) == spec_hash(
        parse_spec({"electrophysiology": {"protocols": ["S1"], "calibrate_cv": {}, "s2_radius": 9}})
    )


def test_shape_fraction_draws_shapes_and_changes_nothing_else():
    """``geometry.shapes`` with ``shape_fraction`` puts about that fraction of the draws on a
    random shape, drawn after everything else: each scenario is the one the spec without
    shapes draws (same seed, template, parameters), plus its shape; the spec without shapes
    keeps its hash (the legacy-hash test above: the new keys are left out at their defaults)."""
    plain = parse_spec({"n": 200})
    shaped = parse_spec({"n": 200, "geometry": {"shapes": ["blob"], "shape_fraction": 0.3}})
    assert spec_hash(plain) == spec_hash(parse_spec({"n": 200, "geometry": {"shapes": []}}))
    assert spec_hash(shaped) != spec_hash(plain)
    on_shape = 0
    for i in range(200):
        a, b = draw(plain, 5, i), draw(shaped, 5, i)
        assert a.shape is None and b.shape in (None, "blob")
        on_shape += b.shape is not None
        assert a.model_dump(exclude={"shape"}) == b.model_dump(exclude={"shape"})
    assert 40 <= on_shape <= 80  # binomial(200, 0.3): mean 60, sd 6.5
    config = configure(
        shaped, next(draw(shaped, 5, i) for i in range(200) if draw(shaped, 5, i).shape)
    )
    assert config.geometry.shape == "blob"


def test_a_drag_range_draws_log_uniformly_and_changes_nothing_else():
    """``mechanics.drag`` draws the surroundings' drag log-uniformly in its range, after every
    other draw: each scenario is the plain spec's plus its drag (a setting the SPH configuration
    takes); the plain spec keeps its hash. Log-uniform on [0.01, 0.3]: the median is
    √(0.01·0.3) = 0.055 and a quarter of the draws lie below 0.01·30^0.25 = 0.023."""
    plain = parse_spec({"n": 200})
    dragged = parse_spec({"n": 200, "mechanics": {"drag": [0.01, 0.3]}})
    assert spec_hash(plain) == spec_hash(parse_spec({"n": 200, "mechanics": {"drag": None}}))
    assert spec_hash(dragged) != spec_hash(plain)
    drags = []
    for i in range(200):
        a, b = draw(plain, 5, i), draw(dragged, 5, i)
        assert "mechanics.drag" not in a.settings
        drags.append(b.settings.pop("mechanics.drag"))
        assert a.model_dump() == b.model_dump()
    drags = np.array(drags)
    assert drags.min() >= 0.01 and drags.max() <= 0.3
    assert 0.045 <= np.median(drags) <= 0.068  # ±2.5 sd of a 200-draw median, in log space
    assert 0.17 <= np.mean(drags < 0.01 * 30**0.25) <= 0.33
    assert configure(dragged, draw(dragged, 5, 0)).mechanics.drag == pytest.approx(
        draw(dragged, 5, 0).settings["mechanics.drag"]
    )
    with pytest.raises(Mech2epError, match=r"mechanics\.drag") as info:
        parse_spec({"mechanics": {"drag": [0.0, 0.3]}})
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("geometry", "words"),
    [
        ({"shapes": ["teapot"]}, r"geometry.shapes: shapes \['teapot'\]: random shape families"),
        ({"shape_fraction": 0.5}, "needs shapes"),
        ({"shapes": ["blob"], "shape_fraction": 1.5}, "shape_fraction"),
    ],
)
def test_bad_shapes_are_refused_in_one_line(geometry, words):
    with pytest.raises(Mech2epError, match=words) as info:
        parse_spec({"geometry": geometry})
    assert "\n" not in str(info.value)


def test_the_fem_simulator_refuses_a_shape():
    from mech2ep.data.scenario import Scenario
    from mech2ep.data.simulator import get_simulator

    scenario = Scenario(model="AP", protocol="S1", calibrate_cv=False, shape="blob")
    with pytest.raises(Mech2epError, match=r"geometry\.shape blob: the FEM simulator"):
        get_simulator("fem").configure(scenario)

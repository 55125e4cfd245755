"""The shipped model: it loads by name, its configuration is the code's, and on a heart of a
template it never saw it beats the mean predictor by a stated margin. The earlier models, kept
in the repository's models/ folder, load by path (and by name in a checkout)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mech2ep import nn, pretrained
from mech2ep.analysis.metrics import score_simulation
from mech2ep.errors import Mech2epError
from mech2ep.nn.checkpoint import read_checkpoint
from mech2ep.nn.model import ModelConfig
from mech2ep.pretrained import DEFAULT, EARLIER, MODELS, model_path

#: The held-out MAE must be at most this fraction of the mean predictor's (measured on the
#: test's own simulation: cpu-tiny-8, the default, 0.23 (MAE 0.096 against 0.410); cpu-tiny-7
#: 0.23 (0.093 against 0.409); cpu-tiny-6 0.24 (0.099 against 0.409); cpu-tiny-5 0.25 (0.101
#: against 0.409); cpu-tiny-4 0.27 (0.110 against 0.410); cpu-tiny-3 0.24; cpu-tiny-2 0.29;
#: docs/model-card.md has the test set).
MARGIN = 0.5


#: The repository's folder of the earlier models.
EARLIER_FOLDER = Path(__file__).resolve().parents[1] / "models"


def _kept(recorded: Any, built: Any) -> bool:
    """Every recorded field is in ``built`` with the same value (fields added to the code
    since, with their defaults, may be there too)."""
    if isinstance(recorded, dict):
        return isinstance(built, dict) and all(
            k in built and _kept(v, built[k]) for k, v in recorded.items()
        )
    return bool(recorded == built)


def _check_payload(name_or_path: str | Path) -> None:
    """The checkpoint reads, and its recorded configuration is one this code builds, field
    for field."""
    payload = read_checkpoint(name_or_path)
    config = ModelConfig.model_validate(payload["model_config"])
    assert _kept(payload["model_config"], config.model_dump(mode="json"))
    assert payload["data"]["target_mean"] is not None and payload["train_config"] is not None


def test_the_package_ships_the_default_only_and_it_loads_by_name() -> None:
    assert list(MODELS) == [DEFAULT]
    path = model_path(DEFAULT)
    assert path.parent == Path(pretrained.__file__).parent and path.stat().st_size < 25e6
    assert sorted(p.name for p in path.parent.glob("*.pt")) == [f"{DEFAULT}.pt"]
    _check_payload(DEFAULT)
    assert model_path("pretrained") == path
    assert nn.load("pretrained").config == nn.load(DEFAULT).config


def test_the_earlier_models_load_by_path_and_by_name_in_a_checkout() -> None:
    assert sorted(p.stem for p in EARLIER_FOLDER.glob("*.pt")) == sorted(EARLIER)
    assert DEFAULT not in EARLIER
    for name in EARLIER:
        path = EARLIER_FOLDER / f"{name}.pt"
        assert path.stat().st_size < 25e6
        assert model_path(name) == path  # the name still resolves from this checkout
        _check_payload(path)
    readme = (EARLIER_FOLDER / "README.md").read_text()
    assert all(f"`{name}`" in readme for name in EARLIER)
    assert nn.load(EARLIER_FOLDER / "cpu-tiny-7.pt").config == nn.load("cpu-tiny-7").config


def test_an_earlier_name_outside_a_checkout_says_where_it_went(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setattr(pretrained, "EARLIER_FOLDER", tmp_path)  # as from an installed wheel
    with pytest.raises(Mech2epError, match=r"no longer shipped.*models/cpu-tiny-7\.pt") as caught:
        nn.load("cpu-tiny-7")
    assert "\n" not in str(caught.value)


def test_an_unknown_name_is_a_one_line_error() -> None:
    with pytest.raises(Mech2epError, match="no such shipped model") as caught:
        model_path("nonexistent")
    assert "\n" not in str(caught.value)


def test_it_beats_the_mean_predictor_on_an_unseen_heart(tmp_path: Path) -> None:
    """Template 10 (never in training), a new seed, an MS focal beat at dp = 3 mm."""
    from mech2ep.data.simulation import build_heart, simulate_to_store
    from mech2ep.data.store import open_store
    from mech2ep.sim.config import SimulationConfig

    config = SimulationConfig.from_sources(
        None,
        {
            "seed": 4242,
            "duration": 600.0,
            "dt_save": 20.0,
            "geometry.template": 10,
            "geometry.dp": 3.0,
            "electrophysiology.model": "MS",
            "electrophysiology.interval": 1000.0,
        },
    )
    store = open_store(simulate_to_store(build_heart(config), config, tmp_path / "beat.zarr"))
    model = nn.load("pretrained")
    prediction = model.predict(store.positions())
    mean = float(read_checkpoint("pretrained")["data"]["target_mean"])
    score = score_simulation(
        store.voltage().astype(np.float32),
        prediction,
        store.time,
        store.reference("positions"),
        mean,
    )
    print(f"MAE {score.mae:.3f} against the mean predictor's {score.mae_mean:.3f}")
    assert score.wave_frames > 5  # the wave crossed the heart in the predicted frames
    assert score.mae <= MARGIN * score.mae_mean, score

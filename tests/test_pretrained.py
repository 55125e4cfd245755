"""The shipped model: it loads by name, its configuration is the code's, and on a heart of a
template it never saw it beats the mean predictor by a stated margin."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mech2ep import nn
from mech2ep.analysis.metrics import score_simulation
from mech2ep.errors import Mech2epError
from mech2ep.nn.checkpoint import read_checkpoint
from mech2ep.nn.model import ModelConfig
from mech2ep.pretrained import DEFAULT, MODELS, model_path

#: The held-out MAE must be at most this fraction of the mean predictor's (measured on the
#: test's own simulation: cpu-tiny-8, the default, 0.23 (MAE 0.096 against 0.410); cpu-tiny-7
#: 0.23 (0.093 against 0.409); cpu-tiny-6 0.24 (0.099 against 0.409); cpu-tiny-5 0.25 (0.101
#: against 0.409); cpu-tiny-4 0.27 (0.110 against 0.410); cpu-tiny-3 0.24; cpu-tiny-2 0.29;
#: docs/model-card.md has the test set).
MARGIN = 0.5


def test_every_shipped_model_loads_by_name_and_is_small() -> None:
    for name in MODELS:
        path = model_path(name)
        assert path.stat().st_size < 25e6
        payload = read_checkpoint(name)
        # the recorded configuration is one this code builds, field for field
        config = ModelConfig.model_validate(payload["model_config"])
        assert config.model_dump(mode="json") == payload["model_config"]
        assert payload["data"]["target_mean"] is not None and payload["train_config"] is not None
    assert nn.load("pretrained").config == nn.load(DEFAULT).config


def test_an_unknown_name_is_a_one_line_error() -> None:
    with pytest.raises(Mech2epError, match="no such shipped model"):
        model_path("nonexistent")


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

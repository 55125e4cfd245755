"""Hearts from a user's unlabelled surface (issue 15.3): how they are held, and that paced
runs with mechanics capture and never invert, for every ionic model.

The surface is a template heart's boundary written as STL (labels lost, so no base, no
regions): what a user gets from another tool.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from mech2ep.geometry import make_heart
from mech2ep.geometry.heart import Heart
from mech2ep.geometry.labels import Region
from mech2ep.sim.config import SimulationConfig
from mech2ep.sim.coupled import CoupledSimulation, Frame
from mech2ep.sim.electromechanics import HELD_DEPTH_DP, held_particles

MODELS = ("AP", "FK", "MS", "BOCF")


@pytest.fixture(scope="module")
def surface_heart(tmp_path_factory: pytest.TempPathFactory) -> Heart:
    """Template 1, seed 3 at dp 3 mm, its surface as an unlabelled STL, filled again."""
    heart = make_heart(1, 3, 3.0)
    path = tmp_path_factory.mktemp("surface") / "heart.stl"
    mesh = heart.boundary.to_pyvista()
    mesh.clear_data()
    mesh.save(path)
    return Heart.from_surface(path, 3.0, 0)


def test_an_unlabelled_surface_is_held_at_the_wider_end(surface_heart: Heart) -> None:
    """No base and no regions: the held layer is the 1.5 dp at the end of the long axis with
    more particles in its last 10 % (brute force from the positions)."""
    heart = surface_heart
    assert np.all(heart.region == Region.UNKNOWN)
    held, how = held_particles(heart)
    s = heart.positions @ heart.long_axis
    band = 0.1 * np.ptp(s)
    upper = np.sum(s >= s.max() - band) >= np.sum(s <= s.min() + band)
    depth = HELD_DEPTH_DP * heart.dp
    expected = s >= s.max() - depth if upper else s <= s.min() + depth
    np.testing.assert_array_equal(held, expected)
    assert 0 < held.sum() < 0.1 * len(s) and "no base labelled" in how


def test_a_generated_heart_is_held_by_its_base_layer() -> None:
    heart = make_heart(1, 0, 4.0)
    held, how = held_particles(heart)
    np.testing.assert_array_equal(held, heart.region == Region.BASE)
    assert how == "base layer" and held.any()


def run_on_surface(heart: Heart, model: str, seed: int, duration: float) -> tuple[float, int]:
    """(fraction of particles ever excited, restarts) of a paced run with mechanics; raises
    if the solid fails (an inverted particle)."""
    config = SimulationConfig.model_validate(
        {
            "seed": seed,
            "duration": duration,
            "dt_save": 20.0,
            "electrophysiology": {"model": model, "protocol": "S1"},
        }
    )
    sim = CoupledSimulation(heart, config)
    ever: NDArray[np.bool_] = np.zeros(heart.n_particles, bool)

    def record(frame: Frame) -> None:
        if frame.index == 0:
            ever[:] = False
        ever[:] |= frame.voltage > 0.5

    result = sim.run([record])
    assert result.mechanics is not None and result.mechanics["held_particles"] > 0
    return float(ever.mean()), result.restarts


@pytest.mark.parametrize(
    "model", [pytest.param(m, marks=() if m in ("AP", "MS") else pytest.mark.slow) for m in MODELS]
)
def test_paced_runs_on_the_surface_capture_and_hold(surface_heart: Heart, model: str) -> None:
    """One seed per model, 300 ms with mechanics: the wave leaves its site (≥ 20 % of the
    heart excited) and the solid never inverts (a MechanicsFailure would raise)."""
    excited, _ = run_on_surface(surface_heart, model, seed=1, duration=300.0)
    assert excited >= 0.2, excited


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
def test_ten_seeds_per_model_on_the_surface(surface_heart: Heart, model: str) -> None:
    """Ten seeds, 600 ms with mechanics (the issue's failure came at 271 ms): every run
    captures (≥ 50 % excited) and none inverts."""
    for seed in range(10):
        excited, restarts = run_on_surface(surface_heart, model, seed, duration=600.0)
        print(f"{model} seed {seed}: {excited:.0%} excited, {restarts} restarts")
        assert excited >= 0.5, (seed, excited)

"""Stimulus capture (issue 15.3): sites of at least 2 dp, a stimulus that does not take is
detected at a frame and the run restarts with a fresh draw, or stops with a one-line error.

References: the site sizes against a brute-force count of lattice points in a ball; the
dead-stimulus case of the issue (template 1, seed 1, dp 4, AP S1: before the fix only the
stimulated site ever excited, the same run at dp 3 activated 67 % of the heart by 400 ms).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from cli_run import mech2ep
from conftest import warp_devices
from mech2ep.errors import Mech2epError
from mech2ep.sim.ep import EPConfig, EPSimulation
from mech2ep.sim.protocols import (
    CAPTURE_MARGIN_DP,
    MIN_SITE_RADIUS_DP,
    QUIET,
    make_protocol,
)

DP = 1.0


def lattice(nx: int, ny: int, nz: int, dp: float = DP, offset: float = 0.0) -> NDArray[np.float64]:
    """Particles on a cubic lattice of spacing dp, mm."""
    g = np.stack(np.meshgrid(*(np.arange(k) for k in (nx, ny, nz)), indexing="ij"), axis=-1)
    return g.reshape(-1, 3) * dp + np.array([offset, 0.0, 0.0])


def ep_sim(x: NDArray[np.float64], dp: float = DP, **overrides: object) -> EPSimulation:
    """AP S1 on particles x with fibres along x."""
    config = EPConfig(**{"model": "AP", "protocol": "S1", "dt_save": 10.0, **overrides})  # type: ignore[arg-type]
    n = len(x)
    return EPSimulation(x, np.full(n, dp**3), np.tile([1.0, 0.0, 0.0], (n, 1)), dp, config)


@pytest.mark.parametrize("dp", [1.0, 3.0, 4.0])
def test_site_radius_is_at_least_two_spacings(dp: float) -> None:
    """Asked for 3 mm, the S1 site holds exactly the particles within max(3, 2 dp) mm of its
    centre, and its capture reach those within 2 dp more (brute-force distances)."""
    x = lattice(14, 14, 14, dp)
    for seed in range(5):
        site = make_protocol("S1", x, np.random.default_rng(seed), 2.0, radius=3.0, dp=dp).sites[0]
        d = np.linalg.norm(x - x[site.centre], axis=1)
        radius = max(3.0, MIN_SITE_RADIUS_DP * dp)
        np.testing.assert_array_equal(site.particles, np.flatnonzero(d <= radius + 1e-9))
        reach = radius + CAPTURE_MARGIN_DP * dp
        assert site.near is not None
        np.testing.assert_array_equal(np.sort(site.near), np.flatnonzero(d <= reach + 1e-9))
    # an interior site of 2 dp holds 33 lattice points (1 + 6 + 12 + 8 + 6)
    ball = np.linalg.norm(lattice(9, 9, 9, dp) - 4 * dp, axis=1) <= 2 * dp + 1e-9
    assert int(ball.sum()) == 33


def test_without_dp_radii_are_as_given_and_capture_unchecked() -> None:
    """Hand-built and dp-less protocols (plane stimuli in convergence studies) are unchanged."""
    x = lattice(14, 14, 14, 3.0)
    site = make_protocol("S1", x, np.random.default_rng(0), 2.0, radius=3.0).sites[0]
    d = np.linalg.norm(x - x[site.centre], axis=1)
    np.testing.assert_array_equal(site.particles, np.flatnonzero(d <= 3.0 + 1e-9))
    assert site.near is None


def test_capture_decided_from_the_voltage() -> None:
    """Not captured while only the site is excited; lost once the tissue is quiet or the next
    pulse is due; captured once a particle beyond the reach is excited."""
    x = lattice(20, 5, 5)
    protocol = make_protocol("S1", x, np.random.default_rng(1), 2.0, interval=600.0, dp=DP)
    site = protocol.sites[0]
    assert site.near is not None
    v = np.zeros(len(x))
    v[site.particles] = 0.9
    protocol.observe_capture(v)
    assert protocol.uncaptured(1.0, v) is None  # still in the pulse
    assert protocol.uncaptured(100.0, v) is None  # the site is excited, the wave may come
    assert protocol.uncaptured(600.0, v) is site  # the next pulse is due: it did not take
    quiet = np.full(len(x), 0.5 * QUIET)
    protocol.observe_capture(quiet)
    assert protocol.uncaptured(200.0, quiet) is site
    beyond = np.setdiff1d(np.arange(len(x)), site.near)
    v[beyond[0]] = 0.6
    protocol.observe_capture(v)
    assert site.captured
    assert protocol.uncaptured(2000.0, quiet) is None  # once captured, always captured


def test_a_stimulus_that_never_takes_stops_with_one_line() -> None:
    """A pulse far below threshold: every attempt is lost at the first quiet frame and the
    run stops after max_restarts with the cause."""
    x = lattice(12, 12, 3)
    sim = ep_sim(x, duration=400.0, stimulus_scale=1e-4, max_restarts=2)
    starts: list[float] = []
    with pytest.raises(Mech2epError) as caught:
        sim.run([lambda t, v: starts.append(t) if t == 0.0 else None])
    message = str(caught.value)
    assert "did not capture" in message and "in 3 attempts" in message, message
    assert "stimulus_radius" in message and "\n" not in message
    assert len(starts) == 3  # the first attempt and two fresh draws


def island_seed(x: NDArray[np.float64], island: NDArray[np.bool_]) -> int:
    """A seed whose first S1 site is drawn in the island."""
    for seed in range(200):
        sim = ep_sim(x, seed=seed, duration=1000.0, interval=900.0)
        sim.start()
        if island[sim.protocol.sites[0].particles].all():
            return seed
    raise AssertionError("no seed draws its first site in the island")


@pytest.fixture(scope="module")
def slab_and_island() -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """A 12 x 12 x 3 mm slab and, 40 mm away, a 3 x 3 x 3 island smaller than a site's reach:
    a wave started in the island cannot leave it."""
    slab = lattice(12, 12, 3)
    island = lattice(3, 3, 3, offset=40.0)
    x = np.concatenate([slab, island])
    return x, np.arange(len(x)) >= len(slab)


@pytest.mark.parametrize("device", [None, *warp_devices()])
def test_a_site_that_cannot_capture_is_drawn_again(
    slab_and_island: tuple[NDArray[np.float64], NDArray[np.bool_]], device: str | None
) -> None:
    """The first site falls in the island: its wave never leaves, the attempt is dropped at a
    frame, and a fresh draw in the slab runs to the end (both EP paths restart alike)."""
    x, island = slab_and_island
    seed = island_seed(x, island)
    sim = ep_sim(x, seed=seed, duration=1000.0, interval=900.0)
    if device is not None:
        from mech2ep.sim.ep_warp import WarpEPSimulation

        n = len(x)
        sim = WarpEPSimulation(  # type: ignore[assignment]
            x, np.full(n, DP**3), np.tile([1.0, 0.0, 0.0], (n, 1)), DP, sim.config, device=device
        )
    ever = np.zeros(len(x), bool)

    def observe(t: float, v: NDArray[np.float64]) -> None:
        if t == 0.0:
            ever[:] = False
        ever[:] |= v > 0.5

    result = sim.run([observe])
    assert result.restarts >= 1
    assert not island[sim.protocol.sites[0].particles].any()  # the last draw: in the slab
    assert ever[~island].mean() > 0.9  # and its wave crossed the slab


def test_the_issues_dead_heart_now_captures(tmp_path: object) -> None:
    """`simulate --template 1 --seed 1 --dp 4 --model AP --protocol S1 --duration 400`: the
    wave now leaves the site (before: only the site excited, rest by 160 ms)."""
    import zarr

    out = f"{tmp_path}/dp4.zarr"
    result = mech2ep(
        "simulate", "--template", "1", "--seed", "1", "--dp", "4", "--model", "AP",
        "--protocol", "S1", "--duration", "400", "--no-mechanics", "--out", out,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    v = np.asarray(zarr.open_group(out, mode="r")["frames/voltage"])
    assert (v > 0.5).any(axis=0).mean() > 0.5  # measured 0.64 with mechanics


def test_simulate_reports_a_stimulus_that_never_takes(tmp_path: object) -> None:
    """At the CLI: exit 1, one line naming the cause, no store."""
    import pathlib

    config = pathlib.Path(f"{tmp_path}/weak.yaml")
    config.write_text("electrophysiology:\n  stimulus_scale: 0.0001\n  max_restarts: 1\n")
    out = pathlib.Path(f"{tmp_path}/weak.zarr")
    result = mech2ep(
        "simulate", "--config", str(config), "--dp", "4", "--duration", "300",
        "--no-mechanics", "--out", str(out),
    )  # fmt: skip
    assert result.returncode == 1
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "did not capture" in lines[0], result.stderr
    assert "Traceback" not in result.stderr + result.stdout
    assert not out.exists()

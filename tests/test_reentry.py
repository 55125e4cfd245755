"""S1–S2 reentry induction: the S2 timing rule, sustained reentry per model, restarts.

Slabs are thin lattices (fibres along x, dp = 1 mm, D_iso = 0.1 mm²/ms as the paper's
reentrant runs). The quick tests check the rule on a strip and on synthetic voltages; the
slow ones (``-m slow``) run a drawn S1–S2 protocol for 2 s per ionic model and check that the
excitation is still alive and re-entrant.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError
from mech2ep.sim.config import simulated_diffusivity
from mech2ep.sim.ep import EPConfig, EPSimulation
from mech2ep.sim.protocols import (
    EXCITED,
    Protocol,
    Site,
    make_protocol,
    s2_recovery_ms,
)

DP = 1.0  # mm


def thin_slab(lx: float, ly: float, lz: float, dp: float = DP) -> NDArray[np.float64]:
    """Lattice particles filling [0, lx] × [0, ly] × [0, lz] (mm), x-major ("ij") order."""
    axes = [(np.arange(round(n / dp)) + 0.5) * dp for n in (lx, ly, lz)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def slab_sim(x: NDArray[np.float64], **overrides: Any) -> EPSimulation:
    """An EP simulation on lattice particles ``x`` with fibres along x (S1S2,
    D_iso = 0.1 mm²/ms, ratio 2.5 unless overridden)."""
    settings: dict[str, Any] = {"protocol": "S1S2", "d_iso": 0.1, "d_ratio": 2.5, **overrides}
    config = EPConfig(**settings)
    n = len(x)
    return EPSimulation(x, np.full(n, DP**3), np.tile([1.0, 0.0, 0.0], (n, 1)), DP, config)


@dataclass
class Activations:
    """Observer: every upward crossing of v = ½ per particle (ms), and the voltage trace
    of chosen particles; resets when time restarts at 0."""

    n: int
    watch: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    plane: NDArray[np.int64] | None = None  # indices of a 2-D layer, kept every frame
    starts: int = 0
    times: list[list[float]] = field(default_factory=list)
    trace_t: list[float] = field(default_factory=list)
    trace_v: list[NDArray[np.float64]] = field(default_factory=list)
    layers: list[NDArray[np.float64]] = field(default_factory=list)
    last_excited: float = -1.0
    _prev: NDArray[np.float64] | None = None
    _t: float = 0.0

    def __call__(self, t: float, v: NDArray[np.float64]) -> None:
        if t == 0.0:
            self.starts += 1
            self.times = [[] for _ in range(self.n)]
            self.trace_t, self.trace_v, self.layers = [], [], []
            self.last_excited, self._prev = -1.0, None
        if self._prev is not None:
            up = np.flatnonzero((self._prev < EXCITED) & (v >= EXCITED))
            frac = (EXCITED - self._prev[up]) / (v[up] - self._prev[up])
            for i, f in zip(up, frac, strict=True):
                self.times[i].append(self._t + f * (t - self._t))
        if v.max() > EXCITED:
            self.last_excited = t
        self.trace_t.append(t)
        self.trace_v.append(v[self.watch].copy())
        if self.plane is not None:
            self.layers.append(v[self.plane].copy())
        self._prev, self._t = v.copy(), t

    def counts_after(self, t0: float) -> NDArray[np.int64]:
        """Activations per particle after time t0, ms."""
        return np.array([sum(1 for s in ts if s > t0) for ts in self.times])

    def cycle_lengths(self, t0: float) -> NDArray[np.float64]:
        """Intervals between successive activations after t0 at every particle, ms."""
        gaps = [np.diff([s for s in ts if s > t0]) for ts in self.times]
        kept = [g for g in gaps if len(g)]
        return np.concatenate(kept) if kept else np.zeros(0)


def phase_singularities(now: NDArray[np.float64], then: NDArray[np.float64]) -> int:
    """Phase singularities of a 2-D voltage field (nx, ny), from a time-delay embedding.

    Phase θ = atan2(v(t − τ) − ½, v(t) − ½) (Gray et al. 1998); a lattice plaquette around
    which θ winds by ±2π holds a singularity — the tip of a rotating wave.
    """
    theta = np.arctan2(then - EXCITED, now - EXCITED)

    def wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
        return (a + np.pi) % (2 * np.pi) - np.pi

    loop = (
        wrap(theta[1:, :-1] - theta[:-1, :-1])
        + wrap(theta[1:, 1:] - theta[1:, :-1])
        + wrap(theta[:-1, 1:] - theta[1:, 1:])
        + wrap(theta[:-1, :-1] - theta[:-1, 1:])
    )
    return int(np.abs(np.rint(loop / (2 * np.pi))).sum())


def test_phase_singularity_finds_a_rotating_tip_and_not_a_plane_wave() -> None:
    """The reentry check's detector: a rigidly rotating wave has one tip, a plane wave none."""
    yy, xx = np.meshgrid(np.arange(40.0), np.arange(40.0))
    angle = np.arctan2(yy - 20.3, xx - 19.6)

    def rotor(t: float) -> NDArray[np.float64]:
        return 0.5 + 0.5 * np.cos(angle - 2 * np.pi * t / 200.0)

    def plane(t: float) -> NDArray[np.float64]:
        return 0.5 + 0.5 * np.cos(2 * np.pi * (xx / 30.0 - t / 200.0))

    assert phase_singularities(rotor(100.0), rotor(60.0)) == 1
    assert phase_singularities(plane(100.0), plane(60.0)) == 0


# --- the rule on synthetic voltages -------------------------------------------------------


def _sweep(site_n: int, recovery: float, fraction: float, dt: float = 0.5) -> Protocol:
    """Drive a one-site S1S2 protocol with a synthetic S1 wave: the S1 particle is excited
    from 0 to 100 ms, particle k of the S2 site from 10 + 2k to 110 + 2k ms (v = 1)."""
    sites = [Site("S1", np.array([site_n]), start=0.0), Site("S2", np.arange(site_n))]
    protocol = Protocol("S1S2", 1.0, sites, s2_recovery=recovery, s2_fraction=fraction)
    k = np.arange(site_n)
    for t in np.arange(0.0, 400.0, dt):
        v = np.zeros(site_n + 1)
        v[:site_n] = ((t >= 10 + 2 * k) & (t < 110 + 2 * k)).astype(float)
        v[site_n] = float(t < 100)  # the S1 site, excited first
        protocol.active(float(t), v)
        if protocol.sites[1].start is not None:
            break
    return protocol


def test_s2_fires_recovery_ms_after_the_site_quantile_has_repolarised() -> None:
    """Synthetic wave: particle k repolarises at 110 + 2k ms; with 20 particles, ½ of them
    have repolarised by 128 ms, so the S2 fires at 128 + recovery (to the step)."""
    for recovery, fraction, expected in ((0.0, 0.5, 128.0), (40.0, 0.5, 168.0), (40.0, 1.0, 188.0)):
        protocol = _sweep(20, recovery, fraction)
        start = protocol.sites[1].start
        assert start is not None and abs(start - expected) <= 0.5, (recovery, fraction, start)
        assert protocol.sites[1].recovered >= fraction
        assert not protocol.pending()


def test_s2_gives_up_when_the_tissue_falls_silent_before_reaching_it() -> None:
    sites = [Site("S1", np.array([0]), start=0.0), Site("S2", np.array([1, 2, 3]))]
    protocol = Protocol("S1S2", 1.0, sites)
    v = np.zeros(4)
    v[0] = 1.0
    protocol.active(1.0, v)  # S1 excited, S2 site never reached
    assert protocol.pending()
    protocol.active(300.0, np.zeros(4))  # silence
    assert not protocol.pending() and protocol.sites[1].given_up
    assert protocol.firing_times()["S2#1"] is None


def test_recovery_time_per_model_and_bad_input() -> None:
    assert s2_recovery_ms("ap") > s2_recovery_ms("MS") > 0
    assert s2_recovery_ms("unknown") == s2_recovery_ms(None)
    x = thin_slab(10, 10, 2)
    p = make_protocol("S1S2", x, np.random.default_rng(0), 1.0, model="AP", n_s2=2)
    assert p.s2_recovery == s2_recovery_ms("AP")
    assert [s.label for s in p.sites] == ["S1", "S2", "S2"]
    with pytest.raises(Mech2epError, match="fraction"):
        make_protocol("S1S2", x, np.random.default_rng(0), 1.0, s2_fraction=0.0)
    with pytest.raises(Mech2epError, match="recovery"):
        make_protocol("S1S2", x, np.random.default_rng(0), 1.0, s2_recovery=-5.0)


# --- the rule in tissue: vulnerable window, timing follows the S1 wave --------------------


STRIP = (80.0, 24.0, 3.0)  # mm
S2_CENTRE, S2_RADIUS = np.array([50.0, 12.0, 1.5]), 10.0  # mm


def _strip_run(d_iso: float) -> tuple[float, Activations, NDArray[np.float64]]:
    """MS strip 80 × 24 × 3 mm, fibres along x: a planar S1 at x < 2 mm, an S2 ball of 10 mm
    at x = 50 mm. Returns the S2 firing time (ms), the observer (every step) and positions."""
    x = thin_slab(*STRIP)
    site = np.flatnonzero(np.linalg.norm(x - S2_CENTRE, axis=1) <= S2_RADIUS)
    sim = slab_sim(x, model="MS", d_iso=d_iso, duration=620.0, dt_save=0.4)
    sites = [Site("S1", np.flatnonzero(x[:, 0] < 2.0), start=0.0), Site("S2", site)]
    sim.setup.fixed_protocol = Protocol(
        "S1S2", sim.setup.pulse_ms, sites, s2_recovery=s2_recovery_ms("MS")
    )
    obs = Activations(len(x), watch=site)
    result = sim.run([obs])
    start = result.protocol["S2#1"]
    assert start is not None, "the S2 never fired"
    return float(start), obs, x


def _next_activation(
    obs: Activations, x: NDArray[np.float64], where: NDArray[np.float64], after: float
) -> float:
    """First activation (ms) after ``after`` of the particle nearest ``where`` (inf: none)."""
    probe = int(np.argmin(np.linalg.norm(x - where, axis=1)))
    later = [s for s in obs.times[probe] if s > after]
    return later[0] if later else np.inf


def test_s2_fires_in_the_vulnerable_window_after_the_s1_wave_has_passed() -> None:
    """The S2 comes when half its site has recovered and the rest is still refractory, so its
    wave leaves backwards (towards the S1 side) before it can go on forwards; with slower
    conduction the S1 wave arrives later and the S2 follows it by the same delay."""
    fired = {}
    recovery = s2_recovery_ms("MS")
    for d_iso in (0.1, 0.03):
        t2, obs, x = _strip_run(d_iso)
        site = np.flatnonzero(np.linalg.norm(x - S2_CENTRE, axis=1) <= S2_RADIUS)
        s1_act = np.array([obs.times[i][0] for i in site])  # the S1 wave's arrival
        assert np.all(s1_act < t2 - 100.0), "S2 before the S1 wave had passed"
        # Recovery state at the firing time, recomputed from the observed voltage.
        tt = np.array(obs.trace_t)
        vv = np.stack(obs.trace_v)  # (frames, site particles)
        rep = np.array([tt[(tt > a) & (vv[:, j] < 0.2)][0] for j, a in enumerate(s1_act)])
        recovered = rep <= t2 - recovery + 1e-9  # repolarised ≥ recovery ms before the S2
        assert 0.5 <= recovered.mean() < 0.75, recovered.mean()  # part of it, not all
        # The recovered part is the side the S1 wave left first (smaller x).
        assert x[site[recovered], 0].mean() < S2_CENTRE[0] < x[site[~recovered], 0].mean()

        # Unidirectional block: the S2 wave reaches tissue 15 mm behind the site's centre
        # well before tissue 15 mm ahead of it (equal distances from the S2 site).
        behind, ahead = (
            _next_activation(obs, x, S2_CENTRE + np.array([dx, 0.0, 0.0]), t2) for dx in (-15, 15)
        )
        assert np.isfinite(behind) and ahead - behind > 10.0, (behind, ahead)
        fired[d_iso] = (t2, float(np.median(s1_act)))
    (fast, arrive_fast), (slow, arrive_slow) = fired[0.1], fired[0.03]
    assert arrive_slow - arrive_fast > 30.0  # slower conduction: the S1 wave arrives later
    # ... and the S2 follows it, by the arrival delay (within the APD's own small change).
    assert abs((slow - fast) - (arrive_slow - arrive_fast)) < 15.0, fired


# --- restarts -----------------------------------------------------------------------------


def test_restart_when_excitation_dies_and_error_after_max_restarts() -> None:
    """A 6 mm slab cannot hold reentry: every attempt dies, fresh sites each time."""
    x = thin_slab(6, 6, 3)
    sim = slab_sim(x, model="MS", duration=2000.0, dt_save=10.0, max_restarts=2, s2_radius=2.0)
    obs = Activations(len(x), watch=np.arange(len(x)))
    first_frames: list[NDArray[np.float64]] = []

    def first(t: float, v: NDArray[np.float64]) -> None:
        if t == 10.0:
            first_frames.append(v.copy())

    with pytest.raises(Mech2epError, match=r"ceased before 2000 ms in 3 attempts"):
        sim.run([obs, first])
    assert obs.starts == 3  # the first attempt and two restarts
    assert not all(np.array_equal(first_frames[0], f) for f in first_frames[1:])  # fresh draws


def test_restarts_counted_when_a_later_attempt_survives() -> None:
    """Two disconnected blocks (AP): an attempt whose S2 site lies in the block the S1 wave
    cannot reach gives up once the S1 block falls silent (≈ 0.3 s), and the run restarts with
    fresh sites; an attempt with both sites in one block is still waiting for its S2 (which
    comes 100 ms after repolarisation) or still excited at 340 ms, and runs to the end."""
    a = thin_slab(8, 8, 3)
    b = thin_slab(12, 12, 3) + np.array([40.0, 0.0, 0.0])
    x = np.concatenate([a, b])
    restarted = []
    for seed in range(8):
        sim = slab_sim(
            x,
            model="AP",
            duration=340.0,
            dt_save=10.0,
            seed=seed,
            max_restarts=20,
            s2_radius=2.0,
            n_s2=1,
            stimulus_radius=1.5,
        )
        obs = Activations(len(x))
        result = sim.run([obs])
        assert obs.starts == result.restarts + 1  # each restart begins again at t = 0
        if result.restarts > 0:
            restarted.append(seed)
    assert restarted, "no seed needed a restart"


# --- sustained reentry per model (slow) ---------------------------------------------------

#: Model → slab side (mm; it must hold the model's rotors), S2 radius (mm), seed, and the
#: activations after the S2 that some particle must reach by 2 s (AP's rotor turns in
#: ≈ 0.7 s, so two; MS's and BOCF's in ≈ 0.25 s). FK has no case: no S1–S2 run in slabs up
#: to 150 mm stayed alive (see mech2ep.sim.protocols); BOCF holds reentry in about one
#: attempt in three at 100 mm (seed 0 does).
REENTRY_CASES = {
    "AP": (60.0, 10.0, 0, 2),
    "MS": (80.0, 20.0, 0, 3),
    "BOCF": (100.0, 20.0, 0, 3),
}


@pytest.mark.slow
@pytest.mark.parametrize("model", sorted(REENTRY_CASES))
def test_s1s2_induces_sustained_reentry(model: str, record_property: Any) -> None:
    side, s2_radius, seed, min_activations = REENTRY_CASES[model]
    x = thin_slab(side, side, 3)
    nx = round(side / DP)
    sim = slab_sim(x, model=model, duration=2000.0, dt_save=2.0, seed=seed, max_restarts=0)
    sim.setup.fixed_protocol = make_protocol(
        "S1S2",
        x,
        np.random.default_rng(seed),
        sim.setup.pulse_ms,
        s2_radius=s2_radius,
        n_s2=1,
        model=model,
    )
    mid = np.flatnonzero(np.isclose(x[:, 2], 1.5))  # the middle layer, x-major order
    obs = Activations(len(x), plane=mid)
    begin = time.perf_counter()
    result = sim.run([obs])
    wall = time.perf_counter() - begin
    t2 = result.protocol["S2#1"]
    assert t2 is not None and result.restarts == 0
    # Alive: excitation in the last 200 ms, more than 1 s after the last stimulus.
    assert obs.last_excited >= 1800.0
    # Re-entrant: one S1 beat and one S2 wave activate each particle once each after the S2
    # at most; here the excitation keeps coming back to the same tissue ...
    counts = obs.counts_after(t2)
    cycles = obs.cycle_lengths(t2 + 200.0)
    assert counts.max() >= min_activations and len(cycles), counts.max()
    # ... carried by a rotating wave: a tip (phase singularity) in most of the last 500 ms.
    tau = 20  # frames of 2 ms: a 40 ms delay
    layers = np.stack(obs.layers).reshape(-1, nx, nx)
    late = range(len(layers) - 250, len(layers))  # the last 500 ms
    with_tip = np.mean([phase_singularities(layers[k], layers[k - tau]) > 0 for k in late])
    assert with_tip > 0.5, with_tip
    record_property("wall_s", round(wall, 1))
    record_property("s2_ms", round(t2, 1))
    print(
        f"\n{model}: slab {side:.0f}x{side:.0f}x3 mm, S2 at {t2:.1f} ms, last excited "
        f"{obs.last_excited:.0f} ms, max activations after S2 {counts.max()}, cycle length "
        f"{np.median(cycles):.0f} ms, tip in {with_tip:.0%} of the last 500 ms, wall {wall:.1f} s"
    )


# --- repeated S2: several scroll waves -----------------------------------------------------


def test_a_repeated_s2_site_fires_once_per_window_and_not_on_its_own_pulse() -> None:
    """Synthetic: two waves cross a 20-particle S2 site (particle k excited 10 + 2k … 110 + 2k
    ms, then 300 + 2k … 400 + 2k ms). With two pulses the site fires at the back of each
    (128 and 418 ms, recovery 0); the first pulse's own bump of the site (v = 0.9 for 6 ms, no
    action potential) does not open a window of its own (it would fire at ≈ 134 ms)."""
    n = 20
    sites = [Site("S1", np.array([n]), start=0.0), Site("S2", np.arange(n))]
    protocol = Protocol("S1S2", 1.0, sites, s2_recovery=0.0, s2_fraction=0.5, s2_repeats=2)
    k = np.arange(n)
    stimulated = []
    for t in np.arange(0.0, 600.0, 0.5):
        v = np.zeros(n + 1)
        first = (t >= 10 + 2 * k) & (t < 110 + 2 * k)
        second = (t >= 300 + 2 * k) & (t < 400 + 2 * k)
        v[:n] = (first | second).astype(float)
        fired = protocol.sites[1].fired
        if fired and 0.0 <= t - fired[-1] < 6.0:
            v[:n] = np.maximum(v[:n], 0.9)  # the pulse (1 ms) raises the site; it decays in 5
        v[n] = 1.0  # excitation elsewhere goes on (silent tissue would end the protocol)
        if len(protocol.active(float(t), v)):
            stimulated.append(float(t))
    assert protocol.sites[1].fired == pytest.approx([128.0, 418.0], abs=0.5)
    assert protocol.firing_times()["S2#1.2"] == pytest.approx(418.0, abs=0.5)
    assert not protocol.pending()
    assert any(abs(t - 418.0) < 1.0 for t in stimulated)  # the second pulse is delivered
    with pytest.raises(Mech2epError, match="repeats"):
        make_protocol("S1S2", thin_slab(10, 10, 3), np.random.default_rng(0), 1.0, s2_repeats=0)


def _repeated_s2_run(repeats: int, duration: float) -> tuple[float, list[float], float]:
    """MS slab 80 × 80 × 3 mm with the S2 site firing in ``repeats`` windows: (mean phase
    singularities in the middle layer over the last 500 ms, S2 firing times, last excitation)."""
    side, s2_radius, seed, _ = REENTRY_CASES["MS"]
    x = thin_slab(side, side, 3)
    nx = round(side / DP)
    mid = np.flatnonzero(np.isclose(x[:, 2], 1.5))
    sim = slab_sim(x, model="MS", duration=duration, dt_save=2.0, seed=seed, max_restarts=0)
    sim.setup.fixed_protocol = make_protocol(
        "S1S2", x, np.random.default_rng(seed), sim.setup.pulse_ms, s2_radius=s2_radius,
        n_s2=1, model="MS", s2_repeats=repeats,
    )  # fmt: skip
    obs = Activations(len(x), plane=mid)
    result = sim.run([obs])
    layers = np.stack(obs.layers).reshape(-1, nx, nx)
    late = range(len(layers) - 250, len(layers))
    tips = float(np.mean([phase_singularities(layers[k], layers[k - 20]) for k in late]))
    fired = [v for key, v in result.protocol.items() if key.startswith("S2#1")]
    return tips, fired, obs.last_excited


def test_a_repeated_s2_fires_once_in_each_of_its_windows() -> None:
    """Three windows (docs/electrophysiology.md: 487.6, 1123.2, 1274.8 ms in this slab): three
    firings more than 100 ms apart, none from the pulse's own bump; the tissue still excited."""
    _, fired, last = _repeated_s2_run(3, duration=1400.0)
    assert len(fired) == 3 and np.all(np.diff(fired) > 100.0), fired
    assert last >= 1300.0


@pytest.mark.slow
def test_repeating_the_s2_makes_several_scroll_waves_in_a_slab() -> None:
    """MS slab 80 × 80 × 3 mm (the sustained-reentry case): one S2 pulse leaves one rotor (one
    phase singularity in the middle layer through the last 500 ms of 2 s); the same site firing
    in three windows leaves more than one on average (docs/electrophysiology.md)."""
    tips, fired = {}, {}
    for repeats in (1, 3):
        tips[repeats], fired[repeats], last = _repeated_s2_run(repeats, duration=2000.0)
        assert last >= 1800.0  # alive either way
    assert len(fired[1]) == 1 and len(fired[3]) == 3, fired
    assert tips[1] == pytest.approx(1.0, abs=0.2) and tips[3] > 1.5, tips


# --- reentry in a heart ---------------------------------------------------------------------


def test_s1s2_sustains_reentry_in_a_coarse_heart(tmp_path) -> None:
    """Template 1, seed 3, dp 3 mm (5,915 particles), MS, electrophysiology only, 2 s: one S1
    beat and one S2 pulse, yet the tissue is still excited at 2 s and nearly every particle is
    activated ≥ 3 times after the S2: a scroll wave in the ventricles, not only in slabs
    (measured values: docs/electrophysiology.md)."""
    from cli_run import mech2ep
    from mech2ep.data import open_store

    out = tmp_path / "reentry.zarr"
    done = mech2ep(
        "simulate", "--no-mechanics", "--template", "1", "--seed", "3", "--dp", "3",
        "--model", "MS", "--protocol", "S1S2", "--duration", "2000", "--dt-save", "10",
        "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    store = open_store(out)
    stimuli = store.attrs["stimuli"]
    last_stimulus = max(t for t in stimuli.values() if t is not None)
    assert set(stimuli) == {"S1#0", "S2#1"} and last_stimulus < 1000.0, stimuli
    v = store.voltage().astype(np.float64)
    t = store.time
    assert (v[t >= 1900.0] > 0.5).any()  # alive > 0.9 s after the last stimulus
    upstrokes = (v[1:] > 0.5) & (v[:-1] <= 0.5)
    after = upstrokes[t[1:] > last_stimulus + 50.0].sum(axis=0)
    assert np.mean(after >= 3) > 0.9 and np.median(after) >= 4, np.median(after)


def _heart_outcome(config: Any) -> str:
    """Run a dataset draw's electrophysiology in its heart: "alive" at the end, else the error."""
    from mech2ep.data.simulation import build_heart

    heart = build_heart(config)
    ep, dp = config.ep_config(), config.geometry.dp
    diffusivity = simulated_diffusivity(ep, dp)
    sim = EPSimulation(heart.positions, heart.volume, heart.fiber, dp, ep, diffusivity=diffusivity)
    try:
        sim.run()
    except Mech2epError as exc:
        return str(exc)
    return "alive"


@pytest.mark.slow
def test_ap_reentry_takes_in_a_heart_with_calibration_and_40_mm_s2_sites(tmp_path, monkeypatch):
    """A Table 3 S1–S2 draw of AP at dp 3 mm (dataset seed 40, draw 7: template 2, 4,056
    particles), electrophysiology only, 3,900 ms, at most 3 restarts: alive at the end with the
    reentry specs' settings (calibrated diffusivity, 40 mm S2 sites; 10 of 10 such draws were,
    docs/electrophysiology.md), and never with the raw diffusivity (0 of 10)."""
    from mech2ep.data.build import simulation_config
    from mech2ep.data.spec import parse_spec

    monkeypatch.setenv("MECH2EP_CACHE", str(tmp_path))
    outcomes = {}
    for calibrate in (True, False):
        spec = parse_spec(
            {
                "n": 8,
                "scar": False,
                "dp": 3.0,
                "dt_save": [13.0, 32.0],
                "duration": {"S1": 2600.0, "S1S2": 3900.0},
                "geometry": {"templates": list(range(1, 11))},
                "electrophysiology": {"models": ["AP"], "protocols": ["S1S2"]},
                "mechanics": {"enabled": False},
                "fixed": {
                    "electrophysiology.max_restarts": 3,
                    "electrophysiology.calibrate_cv": calibrate,
                    "electrophysiology.s2_radius": 40.0,
                },
            },
            source="test",
        )
        outcomes[calibrate] = _heart_outcome(simulation_config(spec, 40, 7))
    assert outcomes[True] == "alive", outcomes
    assert "excitation ceased" in outcomes[False], outcomes


@pytest.mark.slow
def test_bocf_reentry_takes_in_a_heart_with_the_spec_defaults(tmp_path, monkeypatch):
    """A Table 3 S1–S2 draw of BOCF at dp 3 mm (dataset seed 40, draw 2: template 3, 7,826
    particles), electrophysiology only, 3,900 ms, at most one restart: alive at the end with
    the dataset spec's defaults (35 % of the continuum speed, 40 mm S2 sites; 5 of 5 such
    draws were, docs/electrophysiology.md), and not at the full continuum speed (1 of 10)."""
    from mech2ep.data.build import simulation_config
    from mech2ep.data.spec import parse_spec

    monkeypatch.setenv("MECH2EP_CACHE", str(tmp_path))
    outcomes = {}
    for fraction in (None, 1.0):  # None: the spec's default for BOCF
        ep: dict[str, Any] = {"models": ["BOCF"], "protocols": ["S1S2"]}
        if fraction is not None:
            ep["calibrate_cv"] = {"S1S2": {"BOCF": fraction}}
        spec = parse_spec(
            {
                "n": 3,
                "dp": 3.0,
                "electrophysiology": ep,
                "mechanics": {"enabled": False},
                "fixed": {"electrophysiology.max_restarts": 1},
            },
            source="test",
        )
        config = simulation_config(spec, 40, 2)
        assert config.electrophysiology.cv_fraction == (fraction or 0.35)
        outcomes[fraction] = _heart_outcome(config)
    assert outcomes[None] == "alive", outcomes
    assert "excitation ceased" in outcomes[1.0], outcomes

"""Stimulation protocols: S1 focal pacing and S1–S2 reentry induction.

A protocol is consulted once per time step with the current time and normalised voltage and
answers which particles receive the stimulus current now. It keeps its own state (when the
S2 sites fire), drawn from the rng it is given, so a seed fixes the whole protocol.

- **S1 (focal)**: pulses at a random site (all particles within ``radius`` of a random
  non-scar particle) every ``interval`` ms, interval drawn from [500, 1300] ms (paper).
- **S1–S2 (reentry)**: one S1 pulse at a random site at t = 0, then one or two S2 sites (balls
  of ``s2_radius`` mm around other random particles) that each fire once, inside their own
  *vulnerable window*, as described below.

S2 timing: probing the tail of the S1 wave
------------------------------------------
Reentry needs unidirectional block: when the S2 pulse comes, part of its site must be
excitable again while the rest is still refractory, so the S2 wave can only leave towards the
recovered tissue behind the S1 wave, and its two free ends curl into the refractory part as
that recovers (wavebreak, a pair of counter-rotating rotors or scroll waves). The normalised
voltage alone cannot tell when tissue is excitable again: after repolarisation the models stay
refractory for very different times (measured in a cable with D = 0.1 mm²/ms, a 6 mm S2 after a
single S1 from rest, until a wave propagates back from the S2 site: about 70 ms after the
voltage falls below 0.2 for AP, 10 ms for MS, 30 ms for BOCF, and already 20 ms *before* for
FK), so a rule "fire when half the site has repolarised" fires too early for AP (nothing
captures) and a fixed delay after repolarisation fires too late for MS (the whole site has
recovered: no block). Instead each S2 site asks the tissue itself:

1. **Wait** until the S1 wave has excited the site (v > ``EXCITED``) and some of it has
   repolarised again (v < ``REPOLARISED``): the back of the S1 wave is crossing the site.
2. **Probe**: apply a test pulse (the ordinary stimulus, ``pulse_ms`` long) to the whole site
   every ``pulse_ms + s2_settle`` ms. ``s2_settle`` ms after each test pulse ends, the pulse
   has *captured* the particles that were repolarised (v < ``REPOLARISED``) when it began and
   are excited (v > ``EXCITED``) now: there the tissue was excitable and fired an action
   potential, while in refractory tissue the pulse's depolarisation has decayed again.
3. **Fire**: the first test pulse that captures at least ``s2_capture`` of the site (a
   fraction) is the S2 stimulus; its start is the site's firing time and probing stops. The
   uncaptured rest of the site was refractory at that moment, so the S2 stimulus fell inside
   the vulnerable window by construction: the recovered part is the earliest-activated side of
   the site, the S2 wave leaves through it and is blocked on the other side.

Earlier test pulses captured less than ``s2_capture`` of the site (mostly nothing: refractory
tissue), which is why the S2 needs no per-model recovery time and no fixed coupling interval:
slower conduction, a longer action potential or a longer post-repolarisation refractory period
all delay the firing time by just that much. Probing gives up, and the site never fires, only
if the tissue falls silent (all v < ``QUIET``) before the S1 wave's back reached the site (a
site the S1 wave cannot reach, e.g. behind scar); the simulator then restarts with fresh
sites. Everything random (sites, the number of S2 sites) comes from the rng; the timing is
deterministic given the voltage.

Sustained reentry additionally needs tissue larger than the wavelength (conduction velocity ×
refractory period) of the re-entering wave; with D_iso = 0.1 mm²/ms that is a few cm for AP
and about 10 cm for MS along fibres (see tests/test_reentry.py for measured slab runs).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from mech2ep.errors import Mech2epError

#: Paper: focal stimulation interval drawn uniformly from 0.5 to 1.3 s.
S1_INTERVAL_RANGE = (500.0, 1300.0)
#: Normalised voltage above which a particle counts as excited, below which as repolarised.
EXCITED, REPOLARISED = 0.5, 0.2
#: Below this normalised voltage everywhere, the tissue is silent (as the simulator's CEASED).
QUIET = 0.05
#: Defaults of the S2 rule: delay from the end of a test pulse to its evaluation (ms), and
#: the fraction of the site a test pulse must capture to count as the S2 stimulus.
S2_SETTLE_MS, S2_CAPTURE = 8.0, 0.1


@dataclass
class Site:
    """Particles of one stimulus site and when it fires.

    Attributes
    ----------
    label : "S1" or "S2"
    particles : indices of the stimulated particles
    start : start of the site's (first) pulse, ms; None until decided
    excited : (len(particles),) which particles the S1 wave has excited so far (S2 sites)
    probes : start times of the S2 site's test pulses so far, ms (the last one fired it)
    down : (len(particles),) particles repolarised when the latest test pulse began
    captured : fraction of the site the firing test pulse captured (NaN before)
    given_up : True if the site will never fire (the tissue fell silent first)
    """

    label: str
    particles: NDArray[np.int64]
    start: float | None = None
    excited: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))
    probes: list[float] = field(default_factory=list)
    down: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))
    captured: float = float("nan")
    given_up: bool = False
    t_rep: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))


@dataclass
class Protocol:
    """A stimulation protocol over particles (see the module docstring).

    Attributes
    ----------
    kind : "S1" or "S1S2"
    pulse_ms : duration of each pulse (and of each S2 test pulse), ms
    sites : the stimulus sites; S1 sites fire every ``interval`` ms from ``start``
    interval : S1 pacing interval, ms (inf for a single S1)
    s2_settle : delay from the end of an S2 test pulse to its evaluation, ms
    s2_capture : fraction of an S2 site a test pulse must capture to fire the site
    """

    kind: str
    pulse_ms: float
    sites: list[Site]
    interval: float = float("inf")
    s2_settle: float = S2_SETTLE_MS
    s2_capture: float = S2_CAPTURE
    s2_recovery: float = 0.0
    s2_fraction: float = 0.5

    def active(self, t: float, voltage: NDArray[np.float64]) -> NDArray[np.int64]:
        """Particles stimulated at time t (ms), given the normalised voltage now."""
        on: list[NDArray[np.int64]] = []
        for site in self.sites:
            if site.label == "S2":
                if self._s2_on(site, t, voltage):
                    on.append(site.particles)
                continue
            if site.start is None or t < site.start:
                continue
            since = t - site.start
            if site.label == "S1" and np.isfinite(self.interval):
                since = since % self.interval
            if since < self.pulse_ms:
                on.append(site.particles)
        return np.unique(np.concatenate(on)) if on else np.zeros(0, np.int64)

    def pending(self) -> bool:
        """Whether a pulse is still to come (an S2 site not fired yet, or S1 pacing goes on)."""
        return np.isfinite(self.interval) or any(
            s.start is None and not s.given_up for s in self.sites
        )

    def firing_times(self) -> dict[str, float | None]:
        """Start time of each site's first pulse, ms (None: never fired)."""
        return {f"{s.label}#{k}": s.start for k, s in enumerate(self.sites)}

    def s2_report(self) -> list[dict[str, float | int | bool | None]]:
        """Per S2 site: firing time (ms), test pulses applied, fraction captured, gave up."""
        return [
            {
                "start": s.start,
                "probes": len(s.probes),
                "captured": s.captured,
                "given_up": s.given_up,
                "particles": len(s.particles),
            }
            for s in self.sites
            if s.label == "S2"
        ]

    def _s2_on(self, site: Site, t: float, voltage: NDArray[np.float64]) -> bool:
        """Advance an S2 site's rule to time t; whether the site is stimulated now."""
        if site.given_up:
            return False
        if site.start is not None:
            return t - site.start < self.pulse_ms
        v = voltage[site.particles]
        if site.excited.size != v.size:
            site.excited = np.zeros(v.size, dtype=bool)
            site.t_rep = np.full(v.size, np.inf)
        if len(v) == 0 or (t > 2 * self.pulse_ms and voltage.max() < QUIET):
            site.given_up = True
            return False
        site.excited |= v > EXCITED
        new = site.excited & (v < REPOLARISED) & np.isinf(site.t_rep)
        site.t_rep[new] = t
        recovered = site.t_rep <= t - self.s2_recovery
        if recovered.mean() >= self.s2_fraction:
            site.start, site.captured = t, float(recovered.mean())
            return True
        return False


def make_protocol(
    kind: str,
    positions: NDArray[np.float64],
    rng: np.random.Generator,
    pulse_ms: float,
    *,
    excitable: NDArray[np.bool_] | None = None,
    radius: float = 3.0,
    s2_radius: float = 10.0,
    interval: float | None = None,
    n_s2: int | None = None,
    s2_settle: float = S2_SETTLE_MS,
    s2_capture: float = S2_CAPTURE,
    s2_recovery: float = 0.0,
    s2_fraction: float = 0.5,
) -> Protocol:
    """Draw a protocol's sites and timing from ``rng``.

    Parameters
    ----------
    kind : "S1" (focal pacing) or "S1S2" (reentry induction)
    positions : (N, 3) particle positions, mm
    pulse_ms : pulse duration, ms (the ionic model's default stimulus duration)
    excitable : (N,) particles that may be stimulated (not scar); default all
    radius : S1 site radius, mm
    s2_radius : S2 site radius, mm: large enough to straddle the S1 wave's back
    interval : S1 pacing interval, ms (default: drawn from [500, 1300]; S1S2 uses one S1)
    n_s2 : number of S2 sites (default: 1 or 2, drawn)
    s2_settle : delay from the end of an S2 test pulse to its evaluation, ms
    s2_capture : fraction (0, 1) of an S2 site a test pulse must capture to fire the site

    Returns
    -------
    Protocol
        For S1S2, the S1 site fires at t = 0; each S2 site's centre is a random excitable
        particle more than ``2 s2_radius`` from the S1 site (any if none is that far).
    """
    kind = kind.upper().replace("-", "").replace("_", "")
    if kind not in ("S1", "S1S2"):
        raise Mech2epError(f"--protocol {kind}: use S1 (focal) or S1S2 (reentry)")
    if not (radius > 0 and s2_radius > 0 and pulse_ms > 0):
        raise Mech2epError("stimulus radius and pulse duration must be positive (mm, ms)")
    if not (s2_settle >= 0 and 0 < s2_capture < 1):
        raise Mech2epError(
            f"S2 settle {s2_settle} ms and capture {s2_capture}: need settle >= 0, 0 < capture < 1"
        )
    n = len(positions)
    candidates = np.flatnonzero(np.ones(n, bool) if excitable is None else excitable)
    if len(candidates) == 0:
        raise Mech2epError("no excitable particles to stimulate (is everything scar?)")
    tree = cKDTree(positions)

    def site_at(label: str, centre: int, r: float) -> Site:
        idx = np.asarray(tree.query_ball_point(positions[centre], r), dtype=np.int64)
        if excitable is not None:
            idx = idx[excitable[idx]]
        return Site(label, np.sort(idx))

    drawn_interval = float(rng.uniform(*S1_INTERVAL_RANGE))
    s1 = site_at("S1", int(rng.choice(candidates)), radius)
    s1.start = 0.0
    if kind == "S1":
        period = drawn_interval if interval is None else float(interval)
        if period <= pulse_ms:
            raise Mech2epError(f"S1 interval {period} ms: must exceed the pulse ({pulse_ms} ms)")
        return Protocol("S1", pulse_ms, [s1], period)
    count = int(rng.integers(1, 3)) if n_s2 is None else int(n_s2)
    gap = np.linalg.norm(positions[candidates] - positions[s1.particles].mean(axis=0), axis=1)
    far = candidates[gap > 2 * s2_radius]
    pool = far if len(far) else candidates
    sites = [s1] + [site_at("S2", int(rng.choice(pool)), s2_radius) for _ in range(count)]
    return Protocol(
        "S1S2",
        pulse_ms,
        sites,
        s2_settle=s2_settle,
        s2_capture=s2_capture,
        s2_recovery=s2_recovery,
        s2_fraction=s2_fraction,
    )

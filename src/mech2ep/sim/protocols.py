"""Stimulation protocols: S1 focal pacing and S1–S2 reentry induction.

A protocol is consulted once per time step with the current time and normalised voltage and
answers which particles receive the stimulus current now. It keeps its own state (when the
S2 sites fire), drawn from the rng it is given, so a seed fixes the whole protocol.

- **S1 (focal)**: pulses at a random site (all particles within ``radius`` of a random
  non-scar particle) every ``interval`` ms, interval drawn from [500, 1300] ms (paper).
- **S1–S2 (reentry)**: one S1 pulse at a random site at t = 0, then one or two S2 sites (balls
  of ``s2_radius`` mm around other random particles, more than ``2 s2_radius`` from the S1
  site) that each fire one pulse inside their own *vulnerable window*, as below; with
  ``s2_repeats`` = k > 1 each site fires again in each of the next k − 1 vulnerable windows it
  sees (the back of whichever wave passes it next — often its own S2 wave or the rotor it
  started), each firing breaking another wave: several scroll waves.

S2 timing: the site straddles the back of the S1 wave
-----------------------------------------------------
Reentry needs unidirectional block: when the S2 pulse comes, part of its site must be
excitable again while the rest is still refractory. The S2 wave then leaves only through the
recovered part (the side the S1 wave came from), is blocked on the other, and its two free ends
curl into the refractory part as that recovers: wavebreak and a pair of counter-rotating
rotors (figure-of-eight reentry; scroll waves in 3-D). Each S2 site therefore follows its own
particles' voltage, and fires at the first step at which

    at least ``s2_fraction`` of the site has been *recovered*,

where a particle is recovered once ``s2_recovery`` ms have passed since its voltage fell below
``REPOLARISED`` = 0.2 after its latest excitation (v > ``EXCITED`` = 0.5). So the S2 comes
``s2_recovery`` ms after the ``s2_fraction``-quantile of the site's repolarisation times: it
follows the S1 wave wherever and whenever that arrives (slower conduction, a longer action
potential, a site reached late all move it by just that much), never a fixed delay after S1.
With ``s2_fraction`` = ½ the boundary between the recovered and the refractory part runs
through the site's middle, so the blocked wave's free ends lie a whole site diameter apart.

*Why a per-model recovery time.* The normalised voltage does not show when tissue can conduct
again: after repolarisation the models stay refractory for very different times while their
voltage is already back at rest. ``S2_RECOVERY_MS`` holds each model's measured lag plus a
margin, chosen by whether S1–S2 runs in slabs were still reentrant at 2 s; FK's entry is 0 (it
recovers before its voltage reaches ``REPOLARISED``, and the rule cannot fire earlier than
"half repolarised"). ``DEFAULT_S2_RECOVERY_MS`` is used for a model not in the table (pass
``model`` to :func:`make_protocol`). The measurements behind each value, and what was tried
for FK and BOCF, are in docs/electrophysiology.md ("S2 timing and size, measured").

An S2 site the S1 wave never reaches (e.g. walled off by scar) gives up once all tissue is
silent (v < ``QUIET``) with less than ``s2_fraction`` of it ever excited: the protocol then has
nothing pending and the simulator restarts with fresh sites.

*Size.* The two free ends must be far enough apart not to meet and annihilate, and sustained
reentry needs tissue larger than the rotor: in slabs 20 mm sites suffice, in hearts the broken
front must also be longer than the wavelength across the fibres, hence the default
``s2_radius`` of 40 mm (:data:`mech2ep.registry.S2_RADIUS_MM`; the success rates per radius,
slab and heart are in docs/electrophysiology.md).

When every attempt stopped early, :func:`restart_advice` names what to change: for an S1–S2
run whose excitation ceased, the model's measured reentry setting at its spacing
(:func:`mech2ep.registry.calibration`, 40 mm sites) where the run used another.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from mech2ep.config import canonical_name
from mech2ep.errors import Mech2epError
from mech2ep.registry import PROTOCOLS, S2_RADIUS_MM, calibration, choices

#: Paper: focal stimulation interval drawn uniformly from 0.5 to 1.3 s.
S1_INTERVAL_RANGE = (500.0, 1300.0)
#: Normalised voltage above which a particle counts as excited, below which as repolarised.
EXCITED, REPOLARISED = 0.5, 0.2
#: Below this normalised voltage everywhere the tissue is silent: an S2 site the S1 wave never
#: reached gives up, an uncaptured S1 site is reported, and (the loop's ``CEASED``) an S1–S2
#: attempt with no pulse pending has ceased.
QUIET = 0.05
#: After an S2 pulse, the site watches for its next window from this long after the pulse's
#: end, ms: tissue the pulse raised without an action potential (still refractory) has decayed
#: below EXCITED by then, so only real action potentials count towards the next window.
REARM_MS = 10.0
#: Time after repolarisation (v < REPOLARISED) from which tissue counts as recovered, per
#: ionic model, ms (docs/electrophysiology.md for the measurements behind each value).
S2_RECOVERY_MS: dict[str, float] = {"AP": 100.0, "MS": 20.0, "FK": 0.0, "BOCF": 40.0}
#: Recovery time for a model without an entry, ms.
DEFAULT_S2_RECOVERY_MS = 50.0
#: Fraction of an S2 site that must have recovered when it fires.
S2_FRACTION = 0.5
#: Stimulus sites are at least this many particle spacings in radius: smaller ones hold a
#: handful of particles, which diffusion drains before they excite their neighbours
#: (docs/electrophysiology.md, "Stimulus capture").
MIN_SITE_RADIUS_DP = 2.0
#: An S1 site has captured once a particle this many spacings beyond its radius is excited.
CAPTURE_MARGIN_DP = 2.0


def s2_recovery_ms(model: str | None) -> float:
    """The S2 recovery time (ms) of an ionic model name (AP, FK, MS, BOCF; else the default)."""
    if model is None:
        return DEFAULT_S2_RECOVERY_MS
    return S2_RECOVERY_MS.get(model.upper(), DEFAULT_S2_RECOVERY_MS)


@dataclass
class Site:
    """Particles of one stimulus site and when it fires.

    Attributes
    ----------
    label : "S1" or "S2"
    particles : indices of the stimulated particles
    start : start of the site's (first) pulse, ms; None until decided
    fired : start of every pulse of the site so far, ms (S2 sites may fire repeatedly)
    armed : an S2 site watches for its window; after a pulse it re-arms ``REARM_MS`` after
        the pulse's end
    excited : (len(particles),) S2 bookkeeping: which particles have been excited
    repolarised_at : (len(particles),) S2 bookkeeping: when each particle last fell below
        ``REPOLARISED`` after an excitation, ms (inf: not since its latest excitation)
    recovered : fraction of the site recovered when it fired (NaN before)
    given_up : True if the site will never fire (the tissue fell silent before the S1 wave
        had excited enough of it)
    centre : index of the particle at the site's centre (-1: a site built by hand)
    near : particles within the site's capture reach of its centre (None: capture is not
        checked, e.g. a plane stimulus built by hand); the site has *captured* once a particle
        outside them has been excited
    captured : whether the site's wave has left it (see :meth:`Protocol.observe_capture`)
    """

    label: str
    particles: NDArray[np.int64]
    start: float | None = None
    fired: list[float] = field(default_factory=list)
    armed: bool = True
    excited: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))
    repolarised_at: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    recovered: float = float("nan")
    given_up: bool = False
    centre: int = -1
    near: NDArray[np.int64] | None = None
    captured: bool = False


@dataclass
class Protocol:
    """A stimulation protocol over particles (see the module docstring).

    Attributes
    ----------
    kind : "S1" or "S1S2"
    pulse_ms : duration of each pulse, ms
    sites : the stimulus sites; S1 sites fire every ``interval`` ms from ``start``, S2 sites
        (label "S2", ``start`` None) when their vulnerable window opens, ``s2_repeats`` times
    interval : S1 pacing interval, ms (inf for a single S1)
    s2_recovery : time after repolarisation from which a particle counts as recovered, ms
    s2_fraction : fraction of an S2 site that must have recovered when it fires, in (0, 1]
    s2_repeats : pulses per S2 site, each in its own vulnerable window (≥ 1)
    """

    kind: str
    pulse_ms: float
    sites: list[Site]
    interval: float = float("inf")
    s2_recovery: float = DEFAULT_S2_RECOVERY_MS
    s2_fraction: float = S2_FRACTION
    s2_repeats: int = 1

    def active(self, t: float, voltage: NDArray[np.float64]) -> NDArray[np.int64]:
        """Particles stimulated at time t (ms), given the normalised voltage now."""
        on: list[NDArray[np.int64]] = []
        for site in self.sites:
            if self._waiting(site):
                self._update_s2(site, t, voltage)
            if site.label == "S1":
                if site.start is None or t < site.start:
                    continue
                since = t - site.start
                if np.isfinite(self.interval):
                    since = since % self.interval
                if since < self.pulse_ms:
                    on.append(site.particles)
            elif any(0.0 <= t - f < self.pulse_ms for f in site.fired):
                on.append(site.particles)
        return np.unique(np.concatenate(on)) if on else np.zeros(0, np.int64)

    def observe_capture(self, voltage: NDArray[np.float64]) -> None:
        """Mark the S1 sites whose wave has left them: a particle outside the site's reach
        (its radius plus ``CAPTURE_MARGIN_DP`` particle spacings) is excited (v > EXCITED)."""
        for site in self.sites:
            if site.label != "S1" or site.near is None or site.captured:
                continue
            outside = voltage.copy()
            outside[site.near] = 0.0
            site.captured = bool(outside.max() > EXCITED)

    def uncaptured(self, t: float, voltage: NDArray[np.float64]) -> Site | None:
        """The S1 site whose stimulus did not take by time t (ms), if any: its pulse is over
        and its wave never left it, while the tissue has fallen silent (v < QUIET everywhere)
        or its next pulse is due. Call :meth:`observe_capture` with the same voltage first."""
        for site in self.sites:
            if site.label != "S1" or site.near is None or site.captured or site.start is None:
                continue
            since = t - site.start
            if since < self.pulse_ms:
                continue
            if voltage.max() < QUIET or since >= self.interval:
                return site
        return None

    def _waiting(self, site: Site) -> bool:
        """An S2 site that has pulses to come and still watches the tissue for its window."""
        return site.label == "S2" and len(site.fired) < self.s2_repeats and not site.given_up

    def watching(self) -> bool:
        """Whether ``active`` reads the voltage: an S2 site still waits for a window (S1
        pacing and fired sites follow the clock alone)."""
        return any(self._waiting(s) for s in self.sites)

    def pending(self) -> bool:
        """Whether a pulse is still to come (an S2 site to fire, or S1 pacing goes on)."""
        return np.isfinite(self.interval) or self.watching()

    def firing_times(self) -> dict[str, float | None]:
        """Start time of each site's first pulse, ms (None: never fired); a repeated S2 site's
        later pulses as ``S2#k.2``, ``S2#k.3``, …"""
        times: dict[str, float | None] = {}
        for k, site in enumerate(self.sites):
            times[f"{site.label}#{k}"] = site.start
            for j, t in enumerate(site.fired[1:], 2):
                times[f"{site.label}#{k}.{j}"] = t
        return times

    def s2_report(self) -> list[dict[str, Any]]:
        """Per S2 site: first and every firing time (ms), particles, fraction recovered at the
        first firing, gave up."""
        return [
            {
                "start": s.start,
                "fired": list(s.fired),
                "particles": len(s.particles),
                "recovered": s.recovered,
                "given_up": s.given_up,
            }
            for s in self.sites
            if s.label == "S2"
        ]

    def _update_s2(self, site: Site, t: float, voltage: NDArray[np.float64]) -> None:
        """Follow a waiting S2 site's recovery to time t; record a firing when its window
        opens (and start watching for the next window)."""
        v = voltage[site.particles]
        if not site.armed:
            if t - site.fired[-1] < self.pulse_ms + REARM_MS:
                return
            site.armed = True
            site.excited = np.zeros(v.size, dtype=bool)
            site.repolarised_at = np.full(v.size, np.inf)
        if site.excited.size != v.size:
            site.excited = np.zeros(v.size, dtype=bool)
            site.repolarised_at = np.full(v.size, np.inf)
        up = v > EXCITED
        site.excited |= up
        site.repolarised_at[up] = np.inf  # (re-)excited: refractory again
        down = site.excited & (v < REPOLARISED) & np.isinf(site.repolarised_at)
        site.repolarised_at[down] = t
        if v.size == 0 or (
            t > 2 * self.pulse_ms
            and voltage.max() < QUIET
            and site.excited.mean() < self.s2_fraction
        ):
            site.given_up = True  # nothing to stimulate, or the S1 wave never reached it
            return
        recovered = float(np.mean(site.repolarised_at <= t - self.s2_recovery))
        if recovered >= self.s2_fraction:
            if site.start is None:
                site.start, site.recovered = t, recovered
            site.fired.append(t)
            site.armed = False  # the next window: a new wave's back, after this pulse


def make_protocol(
    kind: str,
    positions: NDArray[np.float64],
    rng: np.random.Generator,
    pulse_ms: float,
    *,
    excitable: NDArray[np.bool_] | None = None,
    radius: float = 3.0,
    s2_radius: float = S2_RADIUS_MM,
    interval: float | None = None,
    n_s2: int | None = None,
    model: str | None = None,
    s2_recovery: float | None = None,
    s2_fraction: float = S2_FRACTION,
    s2_repeats: int = 1,
    dp: float | None = None,
) -> Protocol:
    """Draw a protocol's sites and timing from ``rng``.

    Parameters
    ----------
    kind : "S1" (focal pacing) or "S1S2" (reentry induction)
    positions : (N, 3) particle positions, mm
    pulse_ms : pulse duration, ms (the ionic model's default stimulus duration)
    excitable : (N,) particles that may be stimulated (not scar); default all
    radius : S1 site radius, mm
    s2_radius : S2 site radius, mm: large enough to straddle the S1 wave's back with the
        blocked wave's free ends far enough apart (see the module docstring)
    interval : S1 pacing interval, ms (default: drawn from [500, 1300]; S1S2 uses one S1)
    n_s2 : number of S2 sites (default: 1 or 2, drawn)
    model : ionic model name, for its S2 recovery time (``S2_RECOVERY_MS``)
    s2_recovery : time after repolarisation from which tissue counts as recovered, ms
        (default: the model's entry in ``S2_RECOVERY_MS``)
    s2_fraction : fraction of an S2 site recovered when it fires, in (0, 1]
    s2_repeats : pulses per S2 site, each in its own vulnerable window
    dp : particle spacing, mm: when given, both radii are at least ``MIN_SITE_RADIUS_DP`` · dp
        and S1 sites are checked for capture (``Site.near``); None: radii as given, unchecked

    Returns
    -------
    Protocol
        For S1S2 the S1 site fires at t = 0; each S2 site's centre is a random excitable
        particle more than ``2 s2_radius`` from the S1 site's centre (if none is that far,
        one of those at least ¾ of the largest distance).
    """
    kind = canonical_name(kind).replace("_", "")
    if kind not in PROTOCOLS:
        raise Mech2epError(f"--protocol {kind}: use {choices(PROTOCOLS)} (focal or reentry)")
    if not (radius > 0 and s2_radius > 0 and pulse_ms > 0):
        raise Mech2epError("stimulus radius and pulse duration must be positive (mm, ms)")
    recovery = s2_recovery_ms(model) if s2_recovery is None else float(s2_recovery)
    if not (recovery >= 0 and 0 < s2_fraction <= 1):
        raise Mech2epError(
            f"S2 recovery {recovery} ms and fraction {s2_fraction}:"
            " need recovery >= 0 and 0 < fraction <= 1"
        )
    if s2_repeats < 1:
        raise Mech2epError(f"S2 repeats {s2_repeats}: need at least 1 pulse per S2 site")
    n = len(positions)
    candidates = np.flatnonzero(np.ones(n, bool) if excitable is None else excitable)
    if len(candidates) == 0:
        raise Mech2epError("no excitable particles to stimulate (is everything scar?)")
    tree = cKDTree(positions)
    if dp is not None:
        radius = max(radius, MIN_SITE_RADIUS_DP * dp)
        s2_radius = max(s2_radius, MIN_SITE_RADIUS_DP * dp)

    def site_at(label: str, centre: int, r: float) -> Site:
        idx = np.asarray(tree.query_ball_point(positions[centre], r), dtype=np.int64)
        if excitable is not None:
            idx = idx[excitable[idx]]
        site = Site(label, np.sort(idx), centre=centre)
        if dp is not None and label == "S1":
            reach = r + CAPTURE_MARGIN_DP * dp
            near = np.asarray(tree.query_ball_point(positions[centre], reach), np.int64)
            site.near = near if len(near) < n else None  # nothing outside: nothing to check
        return site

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
    pool = far if len(far) else candidates[gap >= 0.75 * gap.max()]
    sites = [s1] + [site_at("S2", int(rng.choice(pool)), s2_radius) for _ in range(count)]
    return Protocol(
        "S1S2",
        pulse_ms,
        sites,
        s2_recovery=recovery,
        s2_fraction=s2_fraction,
        s2_repeats=int(s2_repeats),
    )


def restart_advice(
    cause: str,
    *,
    model: str,
    dp: float,
    calibrate_cv: bool,
    cv_fraction: float,
    s2_radius: float,
) -> str:
    """What to change when every attempt of a run stopped early for ``cause`` (the last
    attempt's stop cause): for a stimulus that did not capture, a larger or stronger site; for
    S1–S2 excitation that ceased, the model's measured reentry setting at spacing ``dp`` (mm)
    where the run used another, else another seed."""
    if "capture" in cause:
        return "raise electrophysiology.stimulus_radius or stimulus_scale, or try another seed"
    calibrate, fraction = calibration(model, "S1S2", dp)
    change = []
    if (calibrate, fraction) != (calibrate_cv, cv_fraction):
        change.append(
            f"waves at {100 * fraction:g} % of the continuum speed (--calibrate-cv "
            f"--cv-fraction {fraction:g})"
            if calibrate
            else "the raw diffusivity (--no-calibrate-cv)"
        )
    if s2_radius < S2_RADIUS_MM:
        change.append(f"{S2_RADIUS_MM:g} mm S2 sites (electrophysiology.s2_radius)")
    if change:
        return (
            f"{model} reentry at dp {dp:g} mm takes {' and '.join(change)}: the defaults, "
            'measured in hearts (docs/electrophysiology.md, "Reentry in hearts")'
        )
    return (
        f"this is {model}'s measured reentry setting at dp {dp:g} mm: try another seed or "
        "raise electrophysiology.max_restarts"
    )

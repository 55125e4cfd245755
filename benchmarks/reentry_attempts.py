"""Why S1–S2 attempts die in hearts (issue 14.3): one line per attempt of Table 3 draws.

For each draw (the same configuration ``dataset build`` would simulate, electrophysiology only)
every attempt is followed frame by frame: when the S2 site(s) fired and how much of each site
had recovered then, the largest excited fraction of the heart after the last S2, and when the
excitation ceased (or "alive" at the end). This tells a protocol that never makes a rotor (the
S2 wave dies or merges with the S1 back) from one whose rotor dies later (it runs into the
base or the apex, or is too long for the heart).

    python benchmarks/reentry_attempts.py --model AP [--calibrated | --cv-fraction F] [--draws 3]
        [--seed 40] [--dp 3] [--attempts 4] [--duration 3900] [--set s2_radius=40 ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from mech2ep.data.build import simulation_config
from mech2ep.data.simulation import build_heart
from mech2ep.errors import Mech2epError
from mech2ep.sim.config import simulated_diffusivity
from mech2ep.sim.ep import EPSimulation

sys.path.insert(0, str(Path(__file__).parent))
from reentry_stats import spec_for

EXCITED = 0.5


class Trace:
    """Observer (t ms, voltage): per attempt, frame times and excited fractions; and the S2
    report of each attempt's protocol as of its last saved frame (a restart replaces the
    protocol before the next attempt's first frame, so it cannot be read then)."""

    def __init__(self, sim: EPSimulation) -> None:
        self.sim = sim
        self.frames: list[list[tuple[float, float]]] = []
        self.s2: list[list[dict[str, Any]]] = []
        self.latest: list[dict[str, Any]] = []  # the S2 report at the latest saved frame

    def __call__(self, t: float, voltage: np.ndarray) -> None:
        if t == 0.0:
            if self.frames:  # a restart: the protocol is already the new attempt's
                self.s2.append(self.latest)
            self.frames.append([])
        self.frames[-1].append((t, float(np.mean(voltage > EXCITED))))
        self.latest = self.sim.protocol.s2_report()


def describe(trace: list[tuple[float, float]], s2: list[dict[str, Any]]) -> str:
    t = np.array([p[0] for p in trace])
    f = np.array([p[1] for p in trace])
    fired = [time for site in s2 for time in site["fired"]]
    after = t > (max(fired) if fired else 0.0)
    alive = f > 0
    sites = "; ".join(
        f"fired {[round(x) for x in site['fired']]} ms, {site['particles']} particles, "
        f"recovered {site['recovered']}" + (", gave up" if site["given_up"] else "")
        for site in s2
    )
    return (
        f"S2: {sites or 'none'} | last excitation {t[alive].max() if alive.any() else 0:.0f} ms"
        f" of {t[-1]:.0f}; after the last S2 peak {f[after].max() if after.any() else 0:.2f}, "
        f"mean {f[after].mean() if after.any() else 0:.2f} of the heart excited"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", required=True)
    parser.add_argument("--calibrated", action="store_true")
    parser.add_argument("--draws", type=int, default=3)
    parser.add_argument("--seed", type=int, default=40)
    parser.add_argument("--dp", type=float, default=3.0)
    parser.add_argument("--attempts", type=int, default=4)
    parser.add_argument("--duration", type=float, default=3900.0)
    parser.add_argument(
        "--set", nargs="*", default=[], help="electrophysiology KEY=VALUE (numbers) to override"
    )
    parser.add_argument(
        "--cv-fraction",
        type=float,
        default=None,
        help="scale the diffusivities so that plane waves run at this fraction of the continuum "
        "speed along and across (the continuum speed at fraction² × D: the cable's speed "
        "scales as √D), instead of --calibrated",
    )
    args = parser.parse_args()
    if args.cv_fraction is not None and args.calibrated:
        parser.error("--cv-fraction replaces --calibrated; give one")

    spec = spec_for(args.model, "calibrated" if args.calibrated else "raw", args.draws, args.dp)
    overrides = {k: float(v) for k, v in (item.split("=", 1) for item in args.set)}
    for index in range(args.draws):
        config = simulation_config(spec, args.seed, index, duration=args.duration)
        update: dict[str, Any] = {"max_restarts": args.attempts - 1, **overrides}
        if args.cv_fraction is not None:  # calibrated to f × the continuum speed
            update.update(calibrate_cv=True, cv_fraction=args.cv_fraction)
        ep_config = config.ep_config().model_copy(update=update)
        heart = build_heart(config)
        dp = config.geometry.dp
        sim = EPSimulation(
            heart.positions, heart.volume, heart.fiber, dp, ep_config,
            diffusivity=simulated_diffusivity(ep_config, dp),
        )  # fmt: skip
        trace = Trace(sim)
        began = time.perf_counter()
        try:
            sim.run([trace])
            outcome = "alive at the end"
        except Mech2epError as exc:
            outcome = str(exc).split(";")[0]
        trace.s2.append(sim.protocol.s2_report())
        d_iso, ratio = sim.setup.diffusivity
        print(
            f"draw {index}: template {config.geometry.template}, {sim.setup.n} particles, D_iso "
            f"{ep_config.d_iso:.3f} (as run {d_iso:.3f}), D_ratio {ratio:.2f}, "
            f"{time.perf_counter() - began:.0f} s: {outcome}",
            flush=True,
        )
        for k, (frames, s2) in enumerate(zip(trace.frames, trace.s2, strict=True)):
            print(f"  attempt {k + 1}: {describe(frames, s2)}", flush=True)


if __name__ == "__main__":
    main()

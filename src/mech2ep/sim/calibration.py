"""Diffusivities calibrated so that plane waves run at the continuum model's speed (issue 14.2).

At the spacings datasets use (dp 2–3 mm) a wave front spans a particle or two, and its speed
falls far below the continuum model's, or the wave blocks altogether (docs/electrophysiology.md,
"Conduction at the spacings datasets run"). As cardiac simulators do (openCARP's tuneCV), the
diffusivity D of each direction is scaled by a factor s(model, dp, D) such that the speed of a
plane wave in a particle slab at that spacing, with the simulator's own time step, equals the
front speed of a fine 1-D cable of the same model with the unscaled D (dx 0.05 mm: the
continuum). Along and across the fibres the same function applies (a plane wave along an axis
sees only the diffusivity along it), with D_iso × D_ratio and D_iso.

Each factor costs a few slab runs (bisection and secant steps on log s; 10–60 s at dp 3 mm).
For the spacings datasets use, the package ships a table of factors at log-spaced D per
(model, dp) (``calibration_table.json``, built by ``benchmarks/calibration_table.py``);
between its nodes s is interpolated linearly in (log D, log s), where s(D) is smooth, so a
Table-3 draw needs no slab run. Other (model, dp, D) are searched and cached on disk by
(model, dp, D), in ``$MECH2EP_CACHE/calibration.json`` (default ``~/.cache/mech2ep``), so a
dataset pays once per distinct value.
"""

from __future__ import annotations

import functools
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from mech2ep._atomic import atomic_path
from mech2ep.errors import Mech2epError
from mech2ep.sim.conduction import cable_speed, planar_wave_speed

__all__ = [
    "SPEED_TOLERANCE",
    "TABLE_PATH",
    "cache_path",
    "calibrated_diffusivity",
    "interpolated_factor",
    "searched_factor",
    "speed_factor",
    "table_factor",
    "table_spacings",
]

#: Calibrated speeds are within this fraction of the target (the tests check 5 %).
SPEED_TOLERANCE = 0.01
#: Bracket of the factor searched, and the most slab runs per factor.
FACTOR_RANGE, MAX_RUNS = (0.25, 64.0), 14
#: The slab and fit window of the calibration runs, mm (as benchmarks/cv_by_spacing.py).
LENGTH, WINDOW = 60.0, (20.0, 45.0)
#: Cache format; bumped when the EP discretisation or this procedure changes.
CACHE_VERSION = 1
#: The shipped table of factors (package data; its ``version`` is the cache format's).
TABLE_PATH = Path(__file__).with_name("calibration_table.json")


def cache_path() -> Path:
    """The calibration cache file (``$MECH2EP_CACHE`` or ``~/.cache/mech2ep``)."""
    root = os.environ.get("MECH2EP_CACHE") or Path.home() / ".cache" / "mech2ep"
    return Path(root) / "calibration.json"


def _key(model: str, dp: float, diffusivity: float) -> str:
    return f"v{CACHE_VERSION}:{model.upper()}:dp={dp:.6g}:D={diffusivity:.6g}"


def _read_cache() -> dict[str, float]:
    path = cache_path()
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return {}
    except (OSError, json.JSONDecodeError):
        return {}  # an unreadable cache is rebuilt, not trusted
    return {k: float(v) for k, v in data.items() if isinstance(v, int | float)}


def _write_cache(key: str, factor: float) -> None:
    cache = _read_cache()
    cache[key] = factor
    try:
        with atomic_path(cache_path()) as temp:
            temp.write_text(json.dumps(cache, indent=1, sort_keys=True) + "\n")
    except Mech2epError:
        pass  # a read-only home: calibrate again next time rather than fail the run


def _slab_speed(model: str, dp: float, diffusivity: float) -> float:
    """Plane-wave speed (mm/ms) at spacing dp with isotropic ``diffusivity``; 0 if it blocks."""
    speed = planar_wave_speed(
        model, dp, diffusivity, 1.0, (1.0, 0.0, 0.0), length=LENGTH, window=WINDOW,
        dt_max=None, dt_save=1.0, duration=1.3 * WINDOW[1] / 0.05,
    )  # fmt: skip
    return speed if math.isfinite(speed) else 0.0


@functools.cache
def _table() -> dict[str, Any]:
    try:
        table: dict[str, Any] = json.loads(TABLE_PATH.read_text())
    except FileNotFoundError:
        return {}
    return table if table.get("version") == CACHE_VERSION else {}


def table_factor(model: str, dp: float, diffusivity: float) -> float | None:
    """The shipped table's factor for (model, dp, D), interpolated linearly in (log D, log s);
    None where the table has no row for (model, dp) or D lies outside its nodes."""
    row = _table().get("factors", {}).get(model.upper(), {}).get(f"{dp:g}")
    if not row:
        return None
    nodes, factors = row["D"], row["s"]
    if not nodes[0] * (1 - 1e-9) <= diffusivity <= nodes[-1] * (1 + 1e-9):
        return None
    return interpolated_factor(nodes, factors, diffusivity)


def table_spacings(model: str) -> list[float]:
    """The spacings (mm) at which the shipped table holds factors of ``model``."""
    return sorted(float(dp) for dp in _table().get("factors", {}).get(model.upper(), {}))


def interpolated_factor(nodes: list[float], factors: list[float], diffusivity: float) -> float:
    """s at ``diffusivity`` from factors at increasing ``nodes`` (mm²/ms), linear in
    (log D, log s); constant beyond the end nodes."""
    log_s = np.interp(math.log(diffusivity), np.log(nodes), np.log(factors))
    return float(np.exp(log_s))


def speed_factor(model: str, dp: float, diffusivity: float) -> float:
    """The factor s with which a slab at spacing ``dp`` (mm) and diffusivity s·D runs at the
    cable's speed for D (mm²/ms): from the shipped table where it covers (model, dp, D), else
    searched (:func:`searched_factor`).
    """
    factor = table_factor(model, dp, diffusivity)
    return factor if factor is not None else searched_factor(model, dp, diffusivity)


def searched_factor(model: str, dp: float, diffusivity: float) -> float:
    """The factor of :func:`speed_factor` found by slab runs (bisection and secant steps on
    log s, to :data:`SPEED_TOLERANCE`); cached on disk.

    Raises
    ------
    Mech2epError
        if no factor in :data:`FACTOR_RANGE` reaches the target speed (a search that
        failed is cached too, as factor 0, and fails again at once).
    """
    key = _key(model, dp, diffusivity)
    cached = _read_cache().get(key)
    if cached is not None and cached > 0:
        return cached
    target = cable_speed(model, diffusivity)
    if cached is not None:
        raise _unreachable(model, dp, diffusivity, target)
    low, high = math.log(FACTOR_RANGE[0]), math.log(FACTOR_RANGE[1])
    speeds: dict[float, float] = {}

    def error(log_s: float) -> float:
        if log_s not in speeds:
            speeds[log_s] = _slab_speed(model, dp, diffusivity * math.exp(log_s)) / target - 1
        return speeds[log_s]

    guess = 0.0  # s = 1
    while len(speeds) < MAX_RUNS:
        e = error(guess)
        if abs(e) <= SPEED_TOLERANCE:
            _write_cache(key, math.exp(guess))
            return math.exp(guess)
        if e < 0:
            low = guess
        else:
            high = guess
        # secant through the two closest finite points across the target, else bisect
        below = [(x, y) for x, y in speeds.items() if -1 < y < 0 and low - 1e-12 <= x]
        above = [(x, y) for x, y in speeds.items() if y > 0 and x <= high + 1e-12]
        guess = (low + high) / 2
        if below and above:
            (x0, y0), (x1, y1) = max(below), min(above)
            secant = x0 - y0 * (x1 - x0) / (y1 - y0)
            if low < secant < high:
                guess = secant
    _write_cache(key, 0.0)  # the same search fails the same way: not again
    raise _unreachable(model, dp, diffusivity, target)


def _unreachable(model: str, dp: float, diffusivity: float, target: float) -> Mech2epError:
    """The error of a search that found no factor."""
    return Mech2epError(
        f"speed calibration of {model} at dp {dp:g} mm, D {diffusivity:g} mm²/ms: no factor in "
        f"{FACTOR_RANGE} reached the continuum speed {target:.3g} mm/ms within "
        f"{SPEED_TOLERANCE:.0%} in {MAX_RUNS} runs"
    )


def calibrated_diffusivity(
    model: str, dp: float, d_iso: float, d_ratio: float
) -> tuple[float, float]:
    """(D_iso, D_ratio) whose discrete speeds at ``dp`` match the continuum's for the given
    ones, across and along the fibres."""
    across = d_iso * speed_factor(model, dp, d_iso)
    along = d_iso * d_ratio * speed_factor(model, dp, d_iso * d_ratio)
    return across, along / across

"""Checks users run to trust the electrophysiology solver (``mech2ep verify ep``).

- single cell, per model: resting state, peak and APD90 of one beat from rest;
- conduction velocity of a planar wave along and across fibres in a particle slab at several
  spacings, extrapolated to dp → 0 and compared with a fine 1-D finite-difference cable of
  the same model and, for AP and MS, with the analytic front speed;
- scar fraction and heterogeneity statistics against their targets on a heart;
- sustained S1–S2 reentry in a slab.

Each comparison is judged against :data:`TOLERANCES` (their reasons are in
:class:`~mech2ep.verify.results.EPTolerances`); a speed whose spacings are not in the asymptotic
range is reported at the finest spacing without a verdict, so it fails nothing.

Units: mm, ms, mm²/ms; voltage normalised to [0, 1]. Results are the typed records of
:mod:`mech2ep.verify.results`; the settings and figures are in docs/electrophysiology.md.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.registry import MODELS
from mech2ep.sim.conduction import (
    analytic_speed,
    cable_speed,
    ep_config,
    planar_wave_speed,
)
from mech2ep.sim.ep import EPSimulation
from mech2ep.sim.heterogeneity import make_heterogeneity
from mech2ep.sim.ionic import get_model
from mech2ep.verify.results import (
    EPReport,
    EPTolerances,
    ExtrapolatedCV,
    ModelEP,
    PlanarCV,
    Reentry,
    ReferenceCV,
    SingleCell,
    TissueStatistics,
)

#: Pass/fail tolerances, stated in the JSON document (each one's reason: EPTolerances).
TOLERANCES = EPTolerances()

#: Slabs in which S1–S2 sustains reentry (docs/electrophysiology.md): size (mm), S2 radius (mm).
REENTRY_SLABS = {"AP": (60.0, 10.0), "MS": (80.0, 20.0)}


def conduction_velocity(model: str, dp: float, d_iso: float, d_ratio: float) -> PlanarCV:
    """Along- and cross-fibre planar conduction velocity (mm/ms) at spacing dp (mm)."""
    along = planar_wave_speed(model, dp, d_iso, d_ratio, (1.0, 0.0, 0.0))
    across = planar_wave_speed(model, dp, d_iso, d_ratio, (0.0, 1.0, 0.0))
    return PlanarCV(model, dp, d_iso, d_ratio, along, across)


def extrapolate(dps: NDArray[np.float64], values: NDArray[np.float64]) -> tuple[float, float]:
    """Richardson extrapolation of v(dp) = v₀ + C dp^p.

    Returns (v₀, p). With three spacings the order is fitted (clamped to [0.5, 4]); with two,
    p = 2 is assumed: the moment-corrected operator is second order on the lattice, and the
    fitted orders of the planar-wave speeds are 2.0 (AP) and 1.6 (MS).
    """
    dps = np.asarray(dps, float)
    values = np.asarray(values, float)
    order = np.argsort(dps)
    dps, values = dps[order], values[order]
    if len(dps) >= 3:
        d1, d2 = values[1] - values[0], values[2] - values[1]
        ratio = dps[1] / dps[0]
        if d1 != 0 and d2 / d1 > 0:
            p = math.log(abs(d2 / d1)) / math.log(ratio)
            p = min(max(p, 0.5), 4.0)
        else:
            p = 2.0
    else:
        p = 2.0
    # Fit v = v0 + C dp^p by least squares.
    a = np.stack([np.ones_like(dps), dps**p], axis=1)
    v0, _ = np.linalg.lstsq(a, values, rcond=None)[0]
    return float(v0), float(p)


def single_cell(model: str, duration: float = 1000.0) -> SingleCell:
    """One beat from rest over ``duration`` ms: the model's default stimulus at t = 0, step =
    its ``max_dt``.

    Returns the resting u, the peak of the normalised voltage, and APD90 (ms): the time the
    normalised voltage spends above 10 % of its peak.
    """
    m = get_model(model)
    state = m.initial_state(1)
    amplitude, pulse = m.stimulus
    dt = m.max_dt
    times = np.arange(0.0, duration + dt / 2, dt)
    trace = np.empty(len(times))
    one = np.ones(1)
    for k, t in enumerate(times):
        trace[k] = m.voltage(state)[0]
        stim = np.full(1, amplitude if t < pulse else 0.0)
        m.react(state, dt, stim, one)
    peak = float(trace.max())
    above = np.flatnonzero(trace > 0.1 * peak)
    apd = float(times[above[-1]] - times[above[0]]) if len(above) else 0.0
    return SingleCell(rest_u=float(m.rest_state()[0]), peak=peak, apd90_ms=apd, dt_ms=dt)


def tissue_statistics(seed: int = 0, xi_h: float = 0.3, p_scar: float = 0.1) -> TissueStatistics:
    """Scar fraction and heterogeneity moments (mean, range, std of the particles' scales) on
    template 1 at dp = 3 mm vs their targets."""
    from mech2ep.geometry import make_heart

    heart = make_heart(1, seed=seed, dp=3.0)
    het = make_heterogeneity(heart.positions, xi_h, p_scar, seed, volume=heart.volume)
    scar = float(heart.volume[het.scar].sum() / heart.volume.sum())
    return TissueStatistics(
        particles=heart.n_particles,
        p_scar_target=p_scar,
        p_scar=scar,
        one_particle=float(heart.volume.max() / heart.volume.sum()),
        xi_h=xi_h,
        diffusion_scale_mean=float(het.diffusion_scale.mean()),
        diffusion_scale_min=float(het.diffusion_scale.min()),
        diffusion_scale_max=float(het.diffusion_scale.max()),
        gate_scale_mean=float(het.gate_scale.mean()),
        diffusion_scale_std=float(het.diffusion_scale.std()),
    )


def sustained_reentry(model: str, duration: float = 2000.0, seed: int = 0) -> Reentry:
    """S1–S2 in a thin slab (size × size × 3 mm, dp 1 mm, fibres along x, D_iso 0.1 mm²/ms,
    ratio 2.5) for ``duration`` ms: is excitation alive in the last 200 ms, and re-entrant —
    some particle activated at least twice after the last stimulus (one stimulated wave
    activates each particle once, so a second activation with no further pulse means the wave
    came back)?"""
    size, s2_radius = REENTRY_SLABS[model.upper()]
    axes = [(np.arange(round(n)) + 0.5) for n in (size, size, 3.0)]
    x = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    n = len(x)
    config = ep_config(
        model=model,
        protocol="S1S2",
        d_iso=0.1,
        d_ratio=2.5,
        duration=duration,
        dt_save=2.0,
        seed=seed,
        s2_radius=s2_radius,
    )
    sim = EPSimulation(x, np.ones(n), np.tile([1.0, 0.0, 0.0], (n, 1)), 1.0, config)
    onsets: list[list[float]] = [[] for _ in range(n)]
    state: dict[str, Any] = {"prev": None, "last": -1.0}

    def watch(t: float, v: NDArray[np.float64]) -> None:
        if t == 0.0:  # a restart begins again
            for row in onsets:
                row.clear()
            state["prev"], state["last"] = None, -1.0
        if state["prev"] is not None:
            for i in np.flatnonzero((state["prev"] < 0.5) & (v >= 0.5)):
                onsets[i].append(t)
        if v.max() > 0.5:
            state["last"] = t
        state["prev"] = v.copy()

    started = time.perf_counter()
    result = sim.run([watch])
    s2_times = [t for k, t in result.protocol.items() if k.startswith("S2") and t is not None]
    after = max(s2_times) if s2_times else 0.0
    counts = np.array([sum(1 for t in row if t > after) for row in onsets])
    gaps = [np.diff([t for t in row if t > after]) for row in onsets]
    kept = [g for g in gaps if len(g)]
    cycles: NDArray[np.float64] = np.concatenate(kept) if kept else np.zeros(0)
    return Reentry(
        model=model.upper(),
        slab_mm=size,
        s2_radius_mm=s2_radius,
        duration_ms=duration,
        s2_ms=tuple(s2_times),
        restarts=result.restarts,
        alive_at_end=bool(state["last"] >= duration - 200.0),
        reentrant=bool(counts.max(initial=0) >= 2),
        cycle_length_ms=float(np.median(cycles)) if len(cycles) else None,
        wall_s=round(time.perf_counter() - started, 2),
    )


#: The scheme's formal order in dp (the moment-corrected SPH Laplacian on a lattice).
FORMAL_ORDER = 2.0
#: Observed orders within this of the formal one count as the asymptotic range.
ORDER_MARGIN = 1.0


def asymptotic_range(dps: NDArray[np.float64], values: NDArray[np.float64]) -> bool | None:
    """Whether the three finest of ``dps`` (mm) lie in the asymptotic range for ``values``:
    successive differences of one sign whose ratio gives an observed order within
    :data:`ORDER_MARGIN` of :data:`FORMAL_ORDER` (Roache's test before trusting a Richardson
    extrapolation). None with fewer than three spacings (nothing to test)."""
    order = np.argsort(dps)
    h, v = np.asarray(dps, float)[order][:3], np.asarray(values, float)[order][:3]
    if len(h) < 3:
        return None
    fine, coarse = v[1] - v[0], v[2] - v[1]
    if fine == 0 or coarse / fine <= 0:
        return False
    observed = math.log(coarse / fine) / math.log(h[1] / h[0])
    return abs(observed - FORMAL_ORDER) <= ORDER_MARGIN


def verify_ep(
    quick: bool = False,
    models: tuple[str, ...] = MODELS,
    d_iso: float = 0.1,
    d_ratio: float = 3.0,
    progress: Callable[[str], None] | None = None,
) -> EPReport:
    """Run the electrophysiology checks (D_iso in mm²/ms, ``d_ratio`` the fibre/cross-fibre
    ratio), judged against :data:`TOLERANCES`; :meth:`EPReport.as_dict` is the JSON document
    of ``verify ep``.

    ``quick`` uses spacings 1 and 0.5 mm (the extrapolation then assumes second order) and
    one reentry case (AP); the full run adds 0.25 mm and MS's reentry. ``progress`` is called
    with a line before each step.
    """
    dps = (1.0, 0.5) if quick else (1.0, 0.5, 0.25)
    entries = []
    for name in models:
        if progress:
            progress(f"{name}: single cell")
        cell = single_cell(name)
        rows = []
        for dp in dps:
            if progress:
                progress(f"{name}: planar waves at dp = {dp} mm")
            rows.append(conduction_velocity(name, dp, d_iso, d_ratio))
        along = np.array([r.along_mm_per_ms for r in rows])
        across = np.array([r.across_mm_per_ms for r in rows])
        along_0, order_along = extrapolate(np.array(dps), along)
        across_0, order_across = extrapolate(np.array(dps), across)
        extrapolated = ExtrapolatedCV(
            along_mm_per_ms=along_0,
            across_mm_per_ms=across_0,
            order_along=order_along,
            order_across=order_across,
            converged_along=asymptotic_range(np.array(dps), along),
            converged_across=asymptotic_range(np.array(dps), across),
        )
        if progress:
            progress(f"{name}: 1-D cable reference")
        cable_along = cable_speed(name, d_iso * d_ratio)
        cable_across = cable_speed(name, d_iso)
        exact_along = analytic_speed(name, d_iso * d_ratio)
        reference = ReferenceCV(
            cable_along_mm_per_ms=cable_along,
            cable_across_mm_per_ms=cable_across,
            analytic_along_mm_per_ms=exact_along,
            analytic_across_mm_per_ms=(
                analytic_speed(name, d_iso) if exact_along is not None else None
            ),
        )
        entries.append(ModelEP(name, cell, tuple(rows), extrapolated, reference))
    if progress:
        progress("scar and heterogeneity statistics")
    tissue = tissue_statistics()
    reentry = []
    for name in [m for m in ("AP", "MS") if m in models][: 1 if quick else 2]:
        if progress:
            progress(f"{name}: S1-S2 reentry in a slab, 2 s")
        reentry.append(sustained_reentry(name))
    return EPReport(
        quick=quick,
        dp_mm=dps,
        d_iso=d_iso,
        d_ratio=d_ratio,
        models=tuple(entries),
        tissue=tissue,
        reentry=tuple(reentry),
        tolerances=TOLERANCES,
    )

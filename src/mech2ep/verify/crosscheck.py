"""The SPH simulator against the FEM simulator on the same problems (``mech2ep verify fem``).

The two share no numerics (tests/test_fem_independence.py), so agreement on a problem is
evidence for both. Two cases:

- **slab**: a thin Aliev–Panfilov slab with fibres at an angle to its edges and a ball
  stimulus at its centre: the elliptical activation-time maps of the particle solver and of
  the P1 monodomain, compared where both have points (SPH times linearly interpolated from
  the particle lattice to the FEM nodes inside it): correlation, and mean |difference| as a
  fraction of the total activation time;
- **bar**: a free bar along its fibres under a uniform active tension: the shortening of the
  SPH bar (dynamic relaxation, :func:`mech2ep.verify.mechanics.active_bar`; from its mean
  fibre stretch over the middle third) against the FEM bar (Newton,
  :func:`mech2ep.fem.mechanics.active_bar`, held by the minimal supports at one end: its free
  end's mean displacement), the same material and bulk modulus.

Units: mm, ms, mm²/ms, kPa.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mech2ep.activation import ActivationTimes
from mech2ep.verify.results import Record

__all__ = [
    "BarComparison",
    "SlabComparison",
    "compare_bar",
    "compare_slab",
    "fem_slab_times",
    "sph_slab_times",
]

#: The slab, mm: square, thin (a 2-D wave), fibres at FIBRE_ANGLE degrees to x in the plane.
SLAB_SIZE, SLAB_THICKNESS, FIBRE_ANGLE, STIMULUS_RADIUS = 24.0, 2.0, 30.0, 4.0
#: Diffusivities of the slab (the focal default of the registry and its ratio), mm²/ms.
SLAB_D_ISO, SLAB_D_RATIO = 0.3, 3.0
#: Time step of both EP solvers in the slab, ms.
SLAB_DT = 0.05


@dataclass(frozen=True)
class SlabComparison(Record):
    """Activation maps of the SPH and FEM slabs at spacing ``dp_mm`` (both)."""

    dp_mm: float
    sph_points: int
    fem_nodes: int
    compared: int
    correlation: float
    mean_abs_difference_ms: float
    total_activation_ms: float
    relative_difference: float
    sph_wall_s: float
    fem_wall_s: float


@dataclass(frozen=True)
class BarComparison(Record):
    """End displacements of the SPH and FEM bars under the same active tension."""

    tension_kPa: float
    material: str
    length_mm: float
    sph_end_displacement_mm: float
    fem_end_displacement_mm: float
    relative_difference: float
    sph_stretch: float
    fem_stretch: float
    fem_volume_change: float


def _fibre() -> NDArray[np.float64]:
    angle = math.radians(FIBRE_ANGLE)
    return np.array([math.cos(angle), math.sin(angle), 0.0])


def _duration() -> float:
    """Long enough for the slowest (cross-fibre) front to reach the slab's corners, ms."""
    from mech2ep.fem.ep import analytic_speed

    slowest = analytic_speed(SLAB_D_ISO)
    return 1.3 * (SLAB_SIZE / math.sqrt(2.0)) / slowest + 20.0


def sph_slab_times(dp: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(particle positions (N, 3), activation times (N,))`` of the SPH slab, mm and ms."""
    from mech2ep.sim.conduction import ep_config
    from mech2ep.sim.ep import EPSimulation
    from mech2ep.sim.protocols import Protocol, Site

    along = (np.arange(round(SLAB_SIZE / dp)) + 0.5) * dp
    across = (np.arange(max(round(SLAB_THICKNESS / dp), 2)) + 0.5) * dp
    x = np.stack(np.meshgrid(along, along, across, indexing="ij"), -1).reshape(-1, 3)
    config = ep_config(
        model="AP",
        protocol="S1",
        d_iso=SLAB_D_ISO,
        d_ratio=SLAB_D_RATIO,
        duration=_duration(),
        dt_save=0.25,
        seed=0,
        dt_max=SLAB_DT,
    )
    centre = np.array([SLAB_SIZE / 2, SLAB_SIZE / 2, 0.0])
    inside = np.linalg.norm((x - centre)[:, :2], axis=1) <= STIMULUS_RADIUS
    sim = EPSimulation(x, np.full(len(x), dp**3), np.tile(_fibre(), (len(x), 1)), dp, config)
    sim.setup.fixed_protocol = Protocol(
        "S1", sim.setup.pulse_ms, [Site("S1", np.flatnonzero(inside), start=0.0)]
    )
    times = ActivationTimes(len(x))
    sim.run([times])
    return x, times.times


def fem_slab_times(h: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(node positions (N, 3), activation times (N,))`` of the FEM slab, mm and ms."""
    from mech2ep.fem.box import box_mesh
    from mech2ep.fem.ep import Monodomain, Stimulus

    cells = round(SLAB_SIZE / h), round(SLAB_SIZE / h), max(1, round(SLAB_THICKNESS / h))
    nodes, tets = box_mesh((SLAB_SIZE, SLAB_SIZE, SLAB_THICKNESS), cells)
    centre = np.array([SLAB_SIZE / 2, SLAB_SIZE / 2, SLAB_THICKNESS / 2])
    inside = np.linalg.norm((nodes - centre)[:, :2], axis=1) <= STIMULUS_RADIUS
    stimulus = Stimulus(centre=tuple(centre), radius_mm=STIMULUS_RADIUS)
    fibres = np.tile(_fibre(), (len(nodes), 1))
    ep = Monodomain(
        nodes,
        tets,
        fibres,
        SLAB_D_ISO,
        SLAB_D_RATIO,
        SLAB_DT,
        stimulus,
        stimulus_nodes=np.flatnonzero(inside),
    )
    times = ActivationTimes(len(nodes))
    times(0.0, ep.u)
    for _ in range(math.ceil(_duration() / SLAB_DT)):
        ep.step()
        times(ep.t, ep.u)
    return nodes, times.times


def compare_slab(dp: float) -> SlabComparison:
    """Both slabs at spacing ``dp`` (mm): SPH particles dp apart, FEM cubes of edge dp."""
    from scipy.interpolate import RegularGridInterpolator

    started = time.perf_counter()
    x, t_sph = sph_slab_times(dp)
    sph_wall = time.perf_counter() - started
    started = time.perf_counter()
    nodes, t_fem = fem_slab_times(dp)
    fem_wall = time.perf_counter() - started
    axes = [np.unique(x[:, k]) for k in range(3)]
    grid = t_sph.reshape(len(axes[0]), len(axes[1]), len(axes[2]))
    # the lattice's planar average through the thickness: the wave is 2-D
    planar = np.nanmean(grid, axis=2)
    interpolate = RegularGridInterpolator(axes[:2], planar, bounds_error=False)
    t_at_nodes = interpolate(nodes[:, :2])
    ok = np.isfinite(t_at_nodes) & np.isfinite(t_fem)
    a, b = t_at_nodes[ok], t_fem[ok]
    correlation = float(np.corrcoef(a, b)[0, 1]) if ok.sum() > 2 else float("nan")
    total = float(max(a.max(), b.max()) - min(a.min(), b.min())) if ok.any() else float("nan")
    mean_abs = float(np.abs(a - b).mean()) if ok.any() else float("nan")
    return SlabComparison(
        dp_mm=dp,
        sph_points=len(x),
        fem_nodes=len(nodes),
        compared=int(ok.sum()),
        correlation=correlation,
        mean_abs_difference_ms=mean_abs,
        total_activation_ms=total,
        relative_difference=mean_abs / total if total > 0 else float("nan"),
        sph_wall_s=round(sph_wall, 2),
        fem_wall_s=round(fem_wall, 2),
    )


def compare_bar(tension: float = 1.0, material: str = "goktepe", dp: float = 1.0) -> BarComparison:
    """The free fibre-aligned bar (16 × 4 × 4 mm) of both simulators under ``tension`` kPa."""
    from mech2ep.fem.mechanics import MechanicsOptions
    from mech2ep.fem.mechanics import active_bar as fem_bar
    from mech2ep.verify.mechanics import BAR_LENGTH, BAR_WIDTH
    from mech2ep.verify.mechanics import active_bar as sph_bar

    sph = sph_bar(tension=tension, dp=dp, material=material)
    options = MechanicsOptions(material=material)  # E 10 kPa, ν 0.4995: K 3333 kPa as SPH's
    fem = fem_bar(dp, tension, "minimal", length=BAR_LENGTH, width=BAR_WIDTH, options=options)
    sph_end = BAR_LENGTH * (sph.stretch - 1.0)
    fem_end = float(fem["end_ux"])
    return BarComparison(
        tension_kPa=tension,
        material=material,
        length_mm=BAR_LENGTH,
        sph_end_displacement_mm=sph_end,
        fem_end_displacement_mm=fem_end,
        relative_difference=(fem_end - sph_end) / abs(sph_end),
        sph_stretch=sph.stretch,
        fem_stretch=1.0 + fem_end / BAR_LENGTH,
        fem_volume_change=float(fem["volume_change"]),
    )

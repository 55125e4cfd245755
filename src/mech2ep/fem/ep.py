"""Aliev–Panfilov monodomain on linear tetrahedra (P1), and its conduction checks.

    du/dt = ∇·(D∇u) + R(u, v)/12.9 + I_stim,   dv/dt = G(u, v)/12.9      (t in ms)

with R, G the Aliev–Panfilov terms per model time unit (:mod:`mech2ep.fem.ionic`), D in
mm²/ms acting per ms, I_stim in u per ms (the same conventions as ``mech2ep.sim``: the same D
and the same pulse give the same physics in both simulators). No-flux boundaries.

Conductivity: D = d_iso I + (d_fibre − d_iso) f⊗f, d_fibre = d_ratio · d_iso (the paper's
D_ratio read as the fibre/cross-fibre ratio), one tensor per element from the average of its
four nodal fibres (sign-aligned: fibres are axes). Scar nodes do not conduct: elements that
touch a scar node are left out of the diffusion operator and scar stays at rest (u = v = 0).

Scheme (one step of dt, Strang splitting):

1. reaction over dt/2 at the nodes (Heun sub-steps ≤ 0.1 ms, stimulus current included);
2. diffusion over dt: (M/dt + θK) uⁿ⁺¹ = (M/dt − (1 − θ)K) uⁿ, θ = ½ (Crank–Nicolson) by
   default; M the mass matrix (``mass``: "consistent" by default, or "lumped"), K the P1
   stiffness. The system is assembled once (own vectorised P1 assembly from
   :func:`mech2ep.fem.p1.gradients`) and solved by conjugate gradients with a Jacobi
   preconditioner started from the current u, relative residual ``cg_rtol`` = 10⁻⁶ (M/dt
   dominates K at these steps: ≈ 5 iterations; 10⁻⁶ moves planar speeds by < 10⁻⁴), or by a
   sparse LU factorised once (``solver="direct"``, 9× slower per step on a 9k-node box);
3. reaction over dt/2.

Why consistent mass by default: at the coarse heart resolutions the Aliev–Panfilov front
(≈ 1 mm wide along the fibres at d_iso 0.3, ratio 3, less across) is unresolved, and lumped-mass
P1 slows it (−7 % along, −21 % across at 3 mm) or blocks it (across at 6 mm), while consistent
mass propagates everywhere (+4/+7 % at 3 mm, +5/−11 % at 6 mm); both converge to the cable
at second order as h → 0 (docs/fem.md, "Electrophysiology"; :func:`verify_conduction`).
Why Strang + Crank–Nicolson: the time error is then negligible (planar speed at dt 0.2 and
0.025 ms agree to 10⁻⁵), backward Euler at dt 0.1 ms is 0.35 % slow.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import brentq
from scipy.sparse.linalg import cg, factorized

from mech2ep.errors import Mech2epError
from mech2ep.fem import p1
from mech2ep.fem.box import cube_mesh
from mech2ep.fem.ionic import TIME_SCALE_MS, AlievPanfilovParams, ap_reaction

__all__ = [
    "CAPTURE_MARGIN_H",
    "DEFAULT_DT_MS",
    "EXCITED",
    "QUIET",
    "Monodomain",
    "Stimulus",
    "analytic_speed",
    "cable_speed",
    "observed_order",
    "planar_wave_speed",
    "verify_conduction",
]

#: Default time step, ms.
DEFAULT_DT_MS = 0.1
#: Voltage above which a node counts as excited; below which everywhere the tissue is quiet.
EXCITED, QUIET = 0.5, 0.05
#: An S1 site has captured once a node this many element sizes beyond its radius is excited.
CAPTURE_MARGIN_H = 2.0
#: A stimulus ball has at least this many element sizes (median edges) in radius: at 6 mm a
#: 5 mm ball may hold one interior node, which diffusion drains before it excites (measured).
MIN_SITE_RADIUS_H = 1.0
#: After the pulse ends, capture is not judged for this long, ms.
CAPTURE_GRACE_MS = 5.0
#: The S1 pulse of ``mech2ep.sim``: the Aliev–Panfilov threshold pulse (0.5 u/ms for 1 ms)
#: with amplitude and duration each × √3 (its default ``stimulus_scale`` 3).
STIM_AMPLITUDE = 0.5 * math.sqrt(3.0)
STIM_DURATION_MS = 1.0 * math.sqrt(3.0)

Mass = Literal["lumped", "consistent"]
Solver = Literal["cg", "direct"]


@dataclass(frozen=True)
class Stimulus:
    """A stimulus ball: every non-scar node within ``radius_mm`` of ``centre`` (mm) receives
    ``amplitude`` (u per ms, added to du/dt) for ``duration_ms`` from ``start_ms``, repeated
    every ``period_ms`` if given. The pulse is ``mech2ep.sim``'s S1 (0.87 u/ms for 1.73 ms); the
    radius (5 mm) is larger than sim's nominal 3 mm, which is below the critical nucleus of the
    continuum at d_iso 0.3, ratio 3 (measured: a 3.5 mm ball dies out at h = 1 mm, 3.75 mm
    captures). :class:`Monodomain` uses at least one element size (the median edge)."""

    centre: tuple[float, float, float]
    radius_mm: float = 5.0
    start_ms: float = 0.0
    duration_ms: float = STIM_DURATION_MS
    amplitude: float = STIM_AMPLITUDE
    period_ms: float | None = None

    def __post_init__(self) -> None:
        centre = np.asarray(self.centre, dtype=float)
        if centre.shape != (3,) or not np.all(np.isfinite(centre)):
            raise Mech2epError(f"stimulus centre {self.centre}: need three finite numbers (mm)")
        object.__setattr__(self, "centre", (float(centre[0]), float(centre[1]), float(centre[2])))
        for name in ("radius_mm", "duration_ms", "amplitude"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise Mech2epError(f"stimulus {name} = {value}: must be positive")
        if not math.isfinite(self.start_ms):
            raise Mech2epError(f"stimulus start_ms = {self.start_ms}: must be finite")
        if self.period_ms is not None and not (
            math.isfinite(self.period_ms) and self.period_ms > self.duration_ms
        ):
            raise Mech2epError(
                f"stimulus period_ms = {self.period_ms}: must exceed duration_ms "
                f"({self.duration_ms:g})"
            )

    def on_time(self, t0: float, t1: float) -> float:
        """How long, ms, the pulse is on within [t0, t1]."""
        starts: list[float]
        if self.period_ms is None:
            starts = [self.start_ms]
        else:
            n0 = max(0, math.floor((t0 - self.start_ms) / self.period_ms))
            n1 = max(0, math.floor((t1 - self.start_ms) / self.period_ms))
            starts = [self.start_ms + n * self.period_ms for n in range(n0, n1 + 1)]
        return sum(max(0.0, min(t1, s + self.duration_ms) - max(t0, s)) for s in starts)


def _fail(condition: bool, message: str) -> None:
    if condition:
        raise Mech2epError(message)


def element_tensors(
    fibre: NDArray[np.float64], tets: NDArray[np.int64], d_iso: float, d_ratio: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per element: the unit fibre (M, 3), from the sign-aligned mean of its nodal fibres, and
    D = d_iso I + (d_ratio − 1) d_iso f⊗f (M, 3, 3), mm²/ms."""
    f = fibre[tets]  # (M, 4, 3)
    sign = np.sign(np.einsum("mai,mi->ma", f, f[:, 0]))
    sign[sign == 0] = 1.0
    mean = (f * sign[..., None]).sum(axis=1)
    norm = np.linalg.norm(mean, axis=1)
    weak = norm < 1e-6
    mean[weak], norm[weak] = f[weak, 0], 1.0  # opposing fibres: keep the first node's
    e = mean / norm[:, None]
    tensor = d_iso * (np.eye(3) + (d_ratio - 1.0) * np.einsum("mi,mj->mij", e, e))
    return e, tensor


def _assemble(
    nodes: NDArray[np.float64],
    tets: NDArray[np.int64],
    tensor: NDArray[np.float64],
    keep: NDArray[np.bool_],
) -> tuple[sp.csr_matrix, sp.csr_matrix, NDArray[np.float64]]:
    """(K, consistent M, lumped mass) of the elements ``keep``; P1, one-point quadrature
    (exact for K; M by its closed form V/20 (1 + δ_ab))."""
    n = len(nodes)
    grad, vol = p1.gradients(nodes, tets)
    grad, vol, t = grad[keep], vol[keep], tets[keep]
    flux = np.einsum("mij,maj->mai", tensor[keep], grad)
    ke = vol[:, None, None] * np.einsum("mai,mbi->mab", flux, grad)
    rows = np.repeat(t, 4, axis=1).ravel()
    cols = np.tile(t, (1, 4)).ravel()
    stiffness = sp.csr_matrix((ke.ravel(), (rows, cols)), shape=(n, n))
    me = (vol / 20.0)[:, None, None] * (np.ones((4, 4)) + np.eye(4))
    mass = sp.csr_matrix((me.ravel(), (rows, cols)), shape=(n, n))
    lumped = p1.nodal_volumes(n, t, vol)
    return stiffness, mass, lumped


def element_size(nodes: NDArray[np.float64], tets: NDArray[np.int64]) -> float:
    """Median edge length of the mesh, mm."""
    pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    x = nodes[tets]
    lengths = np.concatenate([np.linalg.norm(x[:, i] - x[:, j], axis=1) for i, j in pairs])
    return float(np.median(lengths))


class Monodomain:
    """Aliev–Panfilov monodomain on a P1 tetrahedral mesh (see the module docstring).

    Parameters
    ----------
    nodes : (N, 3) mm;  tets : (M, 4) node indices (either orientation)
    fiber : (N, 3) nodal unit fibre directions
    d_iso : cross-fibre diffusivity, mm²/ms (> 0);  d_ratio : fibre/cross-fibre ratio (≥ 1)
    dt_ms : time step, ms (> 0)
    stimulus : the S1 ball (None: no stimulus); its nodes are those within ``radius_mm`` of
        ``centre`` unless ``stimulus_nodes`` names them (then the capture check is off)
    scar : (N,) bool, non-conducting nodes (None: none)
    params : Aliev–Panfilov parameters
    mass : "consistent" (default) or "lumped";  theta : θ of the diffusion step in [½, 1]
    solver : "cg" (Jacobi-preconditioned CG, default) or "direct" (sparse LU, factorised once)

    Attributes
    ----------
    t : time, ms;  u, v : (N,) state (u the normalised voltage)
    timings : seconds spent in assembly, factorisation, reaction and diffusion, and counts
    """

    def __init__(
        self,
        nodes: NDArray[np.floating[Any]],
        tets: NDArray[np.integer[Any]],
        fiber: NDArray[np.floating[Any]],
        d_iso: float,
        d_ratio: float,
        dt_ms: float = DEFAULT_DT_MS,
        stimulus: Stimulus | None = None,
        scar: NDArray[np.bool_] | None = None,
        params: AlievPanfilovParams = AlievPanfilovParams(),  # noqa: B008 (frozen)
        *,
        mass: Mass = "consistent",
        theta: float = 0.5,
        solver: Solver = "cg",
        stimulus_nodes: NDArray[np.integer[Any]] | None = None,
        cg_rtol: float = 1e-6,
    ) -> None:
        started = time.perf_counter()
        _fail(
            not (isinstance(d_iso, int | float) and math.isfinite(d_iso) and d_iso > 0),
            f"d_iso = {d_iso}: the cross-fibre diffusivity must be positive (mm²/ms)",
        )
        _fail(
            not (isinstance(d_ratio, int | float) and math.isfinite(d_ratio) and d_ratio >= 1),
            f"d_ratio = {d_ratio}: the fibre/cross-fibre ratio must be >= 1",
        )
        _fail(
            not (isinstance(dt_ms, int | float) and math.isfinite(dt_ms) and dt_ms > 0),
            f"dt_ms = {dt_ms}: the time step must be positive (ms)",
        )
        _fail(not 0.5 <= theta <= 1.0, f"theta = {theta}: must lie in [0.5, 1]")
        _fail(mass not in ("lumped", "consistent"), f"mass = {mass!r}: use lumped or consistent")
        _fail(solver not in ("cg", "direct"), f"solver = {solver!r}: use cg or direct")
        x = np.asarray(nodes, dtype=np.float64)
        _fail(x.ndim != 2 or x.shape[1] != 3, f"nodes: need shape (N, 3), got {x.shape}")
        _fail(not np.all(np.isfinite(x)), "nodes: coordinates must be finite (mm)")
        n = len(x)
        t = np.asarray(tets, dtype=np.int64)
        _fail(t.ndim != 2 or t.shape[1] != 4 or len(t) == 0, f"tets: need (M, 4), got {t.shape}")
        _fail(t.min() < 0 or t.max() >= n, "tets: node index out of range")
        f = np.asarray(fiber, dtype=np.float64)
        _fail(f.shape != (n, 3), f"fiber: need shape ({n}, 3), got {f.shape}")
        fnorm = np.linalg.norm(f, axis=1)
        _fail(
            not np.all(np.isfinite(fnorm)) or np.abs(fnorm - 1).max() > 1e-3,
            "fiber: nodal fibre directions must be finite unit vectors",
        )
        if scar is None:
            scar_mask = np.zeros(n, dtype=bool)
        else:
            scar_mask = np.asarray(scar)
            _fail(
                scar_mask.shape != (n,) or scar_mask.dtype != np.bool_,
                f"scar: need a boolean mask of shape ({n},)",
            )
        self.nodes, self.tets = x, p1.oriented(x, t)
        self.params, self.dt, self.theta = params, float(dt_ms), float(theta)
        self.d_iso, self.d_ratio, self.mass, self.solver = (
            float(d_iso),
            float(d_ratio),
            mass,
            solver,
        )
        self.scar = scar_mask.copy()
        self.h = element_size(x, self.tets)
        self.stimulus = stimulus
        self.stimulus_radius = float("nan") if stimulus is None else stimulus.radius_mm

        # stimulus sites
        self._near: NDArray[np.bool_] | None = None
        if stimulus_nodes is not None:
            sites = np.unique(np.asarray(stimulus_nodes, dtype=np.int64))
            _fail(
                len(sites) == 0 or sites.min() < 0 or sites.max() >= n,
                "stimulus_nodes: need node indices in range",
            )
            self._sites = sites[~self.scar[sites]]
        elif stimulus is not None:
            distance = np.linalg.norm(x - np.asarray(stimulus.centre, float), axis=1)
            self.stimulus_radius = max(stimulus.radius_mm, MIN_SITE_RADIUS_H * self.h)
            self._sites = np.flatnonzero((distance <= self.stimulus_radius) & ~self.scar)
            _fail(
                len(self._sites) == 0,
                f"stimulus radius_mm = {stimulus.radius_mm:g}: the ball around "
                f"{_point(stimulus.centre)} contains no (non-scar) node",
            )
            near = distance <= self.stimulus_radius + CAPTURE_MARGIN_H * self.h
            self._near = near if not np.all(near | self.scar) else None
        else:
            self._sites = np.zeros(0, dtype=np.int64)
        if len(self._sites) and stimulus is None:
            stimulus = self.stimulus = Stimulus(centre=(0.0, 0.0, 0.0))

        # operators
        keep: NDArray[np.bool_] = ~np.any(self.scar[self.tets], axis=1)
        self.element_fibre, tensor = element_tensors(f, self.tets, self.d_iso, self.d_ratio)
        stiffness, consistent, lumped = _assemble(x, self.tets, tensor, keep)
        isolated = lumped <= 0  # scar, or healthy nodes whose every element touches scar
        fallback = p1.nodal_volumes(n, self.tets, p1.gradients(x, self.tets)[1])
        if mass == "lumped":
            self.M = sp.diags(np.where(isolated, fallback, lumped)).tocsr()
        else:
            self.M = (consistent + sp.diags(np.where(isolated, fallback, 0.0))).tocsr()
        self.K = stiffness.tocsr()
        self._isolated = isolated
        self.timings: dict[str, float] = {
            "assembly_s": time.perf_counter() - started,
            "factor_s": 0.0,
            "reaction_s": 0.0,
            "diffusion_s": 0.0,
            "steps": 0,
            "cg_iterations": 0,
        }
        self._cg_rtol = cg_rtol
        self._prepare(self.dt)

        self.steps = 0
        self.t = 0.0
        self.u = np.zeros(n)
        self.v = np.zeros(n)
        self._captured = self._near is None
        self._current = np.zeros(n)

    # -- setup -----------------------------------------------------------------------------
    def _prepare(self, dt: float) -> None:
        """(Re)build the diffusion system for step dt (once per dt)."""
        started = time.perf_counter()
        self.dt = dt
        self._lhs = (self.M / dt + self.theta * self.K).tocsr()
        self._rhs_op = (self.M / dt - (1.0 - self.theta) * self.K).tocsr()
        self._jacobi = sp.diags(1.0 / self._lhs.diagonal()).tocsr()
        self._solve: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None
        if self.solver == "direct":
            self._solve = factorized(self._lhs.tocsc())
        self.timings["factor_s"] += time.perf_counter() - started

    def set_dt(self, dt_ms: float) -> None:
        """Change the time step (rebuilds, and for the direct solver refactorises, the system)."""
        _fail(
            not (math.isfinite(dt_ms) and dt_ms > 0),
            f"dt_ms = {dt_ms}: the time step must be positive (ms)",
        )
        if dt_ms != self.dt:
            self._prepare(float(dt_ms))

    # -- stepping --------------------------------------------------------------------------
    def _react(self, t0: float, t1: float) -> None:
        started = time.perf_counter()
        span = t1 - t0
        current: NDArray[np.float64] | None = None
        if len(self._sites) and self.stimulus is not None:
            on = self.stimulus.on_time(t0, t1)
            if on > 0:
                current = self._current
                current[self._sites] = self.stimulus.amplitude * on / span
        self.u, self.v = ap_reaction(self.u, self.v, span, self.params, current)
        if current is not None:
            current[self._sites] = 0.0
        self.timings["reaction_s"] += time.perf_counter() - started

    def _diffuse(self) -> None:
        started = time.perf_counter()
        rhs = self._rhs_op @ self.u
        if self._solve is not None:
            self.u = self._solve(rhs)
        else:
            count = [0]

            def tally(_: NDArray[np.float64]) -> None:
                count[0] += 1

            solution, info = cg(
                self._lhs,
                rhs,
                x0=self.u,
                rtol=self._cg_rtol,
                atol=0.0,
                M=self._jacobi,
                maxiter=500,
                callback=tally,
            )
            if info != 0:
                raise Mech2epError(
                    f"monodomain: CG did not converge at t = {self.t:g} ms (dt_ms {self.dt:g})"
                )
            self.u = solution
            self.timings["cg_iterations"] += count[0]
        self.timings["diffusion_s"] += time.perf_counter() - started

    def step(self) -> None:
        """One step of dt: reaction dt/2, diffusion dt, reaction dt/2 (Strang)."""
        t0 = self.t
        mid, t1 = t0 + 0.5 * self.dt, t0 + self.dt
        self._react(t0, mid)
        self._diffuse()
        self._react(mid, t1)
        if self.scar.any():
            self.u[self.scar] = 0.0
            self.v[self.scar] = 0.0
        self.steps += 1
        self.timings["steps"] += 1
        self.t = t1
        if not self._captured and self._near is not None:
            self._captured = bool(self.u[~self._near].max() > EXCITED)

    def advance_to(self, t_ms: float) -> None:
        """Step (whole steps of dt) until t ≥ t_ms (to within 10⁻⁶ dt)."""
        while self.t < t_ms - 1e-6 * self.dt:
            self.step()

    def voltage(self) -> NDArray[np.float32]:
        """Normalised voltage in [0, 1], float32."""
        return np.clip(self.u, 0.0, 1.0).astype(np.float32)

    @property
    def captured(self) -> bool:
        """Whether the S1 wave has left its site (always True when not checked)."""
        return self._captured

    def check_capture(self) -> None:
        """Raise if the S1 pulse is over (plus a grace time), its wave never left the site (no
        node beyond radius + 2 element sizes excited), and the tissue is quiet (u < 0.05
        everywhere) or the next pulse is due."""
        stim = self.stimulus
        if self._captured or stim is None or self._near is None:
            return
        since = self.t - stim.start_ms
        if since < stim.duration_ms + CAPTURE_GRACE_MS:
            return
        due = stim.period_ms is not None and since >= stim.period_ms
        if float(self.u.max()) < QUIET or due:
            raise Mech2epError(
                f"S1: the stimulus at {_point(stim.centre)} did not capture (its wave never "
                f"left the {self.stimulus_radius:.3g} mm site of {len(self._sites)} nodes at "
                f"element size {self.h:.3g} mm; raise radius_mm or amplitude)"
            )

    @property
    def stats(self) -> dict[str, float]:
        """Timings (s), counts and per-step costs (ms) of reaction and diffusion."""
        out = dict(self.timings)
        steps = max(1, int(out["steps"]))
        out["nodes"] = len(self.nodes)
        out["elements"] = len(self.tets)
        out["reaction_ms_per_step"] = 1e3 * out["reaction_s"] / steps
        out["diffusion_ms_per_step"] = 1e3 * out["diffusion_s"] / steps
        out["cg_iterations_per_step"] = out["cg_iterations"] / steps
        return out


def _point(centre: Sequence[float] | NDArray[np.float64]) -> str:
    return "(" + ", ".join(f"{float(c):.3g}" for c in centre) + ") mm"


# -- structured meshes and conduction checks -----------------------------------------------


def analytic_speed(d: float, params: AlievPanfilovParams = AlievPanfilovParams()) -> float:  # noqa: B008
    """Aliev–Panfilov front speed, mm/ms, for diffusivity d (mm²/ms): c = √(k D_m/2)(1 − 2a)
    in model units with D_m = 12.9 d (v ≈ 0 ahead of the front), divided by 12.9 ms."""
    d_model = TIME_SCALE_MS * d
    return math.sqrt(params.k * d_model / 2.0) * (1.0 - 2.0 * params.a) / TIME_SCALE_MS


def _arrival(times: NDArray[np.float64]) -> float:
    return float(times.mean()) if np.all(np.isfinite(times)) else float("nan")


def _front_speed(
    advance: Callable[[], tuple[float, NDArray[np.float64], NDArray[np.float64]]],
    x: NDArray[np.float64],
    planes: tuple[float, float],
    dt: float,
    t_max: float,
    pulse_end: float,
) -> float:
    """Speed between two planes (mm/ms): mean crossing time of u = ½ over each plane's nodes,
    interpolated linearly within steps. ``advance`` steps once and returns (t, u_before, u)."""
    on = [np.flatnonzero(np.isclose(x, p, atol=1e-9)) for p in planes]
    watch = np.concatenate(on)
    crossed = np.full(len(watch), np.nan)
    t = 0.0
    while t < t_max:
        t, before, after = advance()
        b, a = before[watch], after[watch]
        new = np.isnan(crossed) & (b < EXCITED) & (a >= EXCITED)
        if new.any():
            crossed[new] = t - dt + dt * (EXCITED - b[new]) / (a[new] - b[new])
        if np.all(np.isfinite(crossed)):
            break
        if t > pulse_end + 5.0 and after.max() < QUIET:
            break  # the wave died out
    first, second = crossed[: len(on[0])], crossed[len(on[0]) :]
    t1, t2 = _arrival(first), _arrival(second)
    if not (math.isfinite(t1) and math.isfinite(t2)) or t2 <= t1:
        return float("nan")
    return (planes[1] - planes[0]) / (t2 - t1)


def planar_wave_speed(
    element_size_mm: float,
    d_iso: float,
    d_ratio: float,
    direction: Literal["along", "across"] = "along",
    *,
    length_mm: float = 40.0,
    dt_ms: float = 0.05,
    mass: Mass = "consistent",
    theta: float = 0.5,
    params: AlievPanfilovParams = AlievPanfilovParams(),  # noqa: B008
    cg_rtol: float = 1e-9,
) -> float:
    """Speed (mm/ms) of a plane wave along x in a slab of cubes of edge ``element_size_mm``
    (six tetrahedra each; ≥ 8 cubes long, 2 across), fibres along x ("along") or y
    ("across"); nodes with x < max(2 mm, h) are stimulated at t = 0 with the S1 pulse; the
    speed is the distance over the arrival-time difference between the node planes nearest
    x = L/4 and 3L/4. NaN if the front does not reach the second plane (block)."""
    h = float(element_size_mm)
    _fail(direction not in ("along", "across"), f"direction = {direction!r}: along or across")
    nx = max(8, round(length_mm / h))
    nodes, tets = cube_mesh((nx, 2, 2), h)
    fibre = np.zeros_like(nodes)
    fibre[:, 0 if direction == "along" else 1] = 1.0
    x: NDArray[np.float64] = nodes[:, 0]
    length = nx * h
    planes = (h * round(0.25 * length / h), h * round(0.75 * length / h))
    stim = Stimulus(centre=(0.0, 0.0, 0.0))
    model = Monodomain(
        nodes,
        tets,
        fibre,
        d_iso,
        d_ratio,
        dt_ms,
        stim,
        params=params,
        mass=mass,
        theta=theta,
        stimulus_nodes=np.flatnonzero(x < max(2.0, 1.01 * h)),
        cg_rtol=cg_rtol,
    )
    d_along = d_iso * (d_ratio if direction == "along" else 1.0)
    t_max = 3.0 * length / analytic_speed(d_along, params) + 50.0

    def advance() -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
        before = model.u
        model.step()
        return model.t, before, model.u

    return _front_speed(advance, x, planes, dt_ms, t_max, stim.duration_ms)


def cable_speed(
    d: float,
    dx: float = 0.025,
    *,
    dt_ms: float = 0.01,
    length_mm: float = 30.0,
    params: AlievPanfilovParams = AlievPanfilovParams(),  # noqa: B008
) -> float:
    """Reference front speed (mm/ms) in a 1-D cable, diffusivity d mm²/ms: second-order finite
    differences on nodes dx apart (no-flux ends), Strang splitting with Crank–Nicolson
    diffusion (tridiagonal LU) and the Heun reaction; stimulated where x < 1 mm; the speed
    between x = L/3 and 2L/3 (mean crossing times of u = ½)."""
    _fail(not (d > 0 and dx > 0 and dt_ms > 0), "cable_speed: need d, dx and dt_ms > 0")
    n = round(length_mm / dx) + 1
    x: NDArray[np.float64] = dx * np.arange(n, dtype=np.float64)
    main = np.full(n, -2.0)
    main[[0, -1]] = -1.0
    laplace = sp.diags([np.ones(n - 1), main, np.ones(n - 1)], [-1, 0, 1]) * (d / dx**2)
    eye = sp.identity(n)
    solve = factorized((eye - 0.5 * dt_ms * laplace).tocsc())
    explicit = (eye + 0.5 * dt_ms * laplace).tocsr()
    stim = Stimulus(centre=(0.0, 0.0, 0.0))
    sites = x < 1.0
    u, v, t = np.zeros(n), np.zeros(n), 0.0

    def react(t0: float, t1: float) -> None:
        nonlocal u, v
        on = stim.on_time(t0, t1)
        current = np.where(sites, stim.amplitude * on / (t1 - t0), 0.0) if on > 0 else None
        u, v = ap_reaction(u, v, t1 - t0, params, current)

    def advance() -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
        nonlocal u, t
        before = u
        react(t, t + 0.5 * dt_ms)
        u = solve(explicit @ u)
        react(t + 0.5 * dt_ms, t + dt_ms)
        t += dt_ms
        return t, before, u

    span = float(x[-1])
    planes = (dx * round(span / 3 / dx), dx * round(2 * span / 3 / dx))
    t_max = 3.0 * span / analytic_speed(d, params) + 50.0
    return _front_speed(advance, x, planes, dt_ms, t_max, stim.duration_ms)


def observed_order(
    sizes: Sequence[float], values: Sequence[float]
) -> dict[str, float | bool | None]:
    """Richardson from three sizes: v(h) = v0 + C h^p. Returns order p, extrapolated v0 and
    ``converged`` (False, with p and v0 None, when the differences do not shrink
    monotonically with h or a value is NaN)."""
    pairs = sorted(zip(sizes, values, strict=True), reverse=True)
    (h1, v1), (h2, v2), (h3, v3) = pairs[0], pairs[1], pairs[2]
    d12, d23 = v1 - v2, v2 - v3
    failed: dict[str, float | bool | None] = {
        "order": None,
        "extrapolated": None,
        "converged": False,
    }
    if not all(map(math.isfinite, (v1, v2, v3))) or d23 == 0 or d12 * d23 <= 0:
        return failed
    if abs(d23) >= abs(d12):
        return failed
    ratio = d12 / d23

    def mismatch(p: float) -> float:
        return (h1**p - h2**p) / (h2**p - h3**p) - ratio

    try:
        p = float(brentq(mismatch, 0.05, 12.0))
    except ValueError:
        return failed
    c = d23 / (h2**p - h3**p)
    return {"order": p, "extrapolated": v3 - c * h3**p, "converged": True}


#: Relative tolerance of the extrapolated planar speed against the cable and the analytic speed.
CV_TOLERANCE = 0.03


def verify_conduction(quick: bool = True) -> dict[str, Any]:
    """Planar conduction along and across fibres (d_iso 0.3, ratio 3) at three element sizes,
    their observed order and extrapolated speed against the 1-D cable and the analytic speed
    (tolerance :data:`CV_TOLERANCE`), the anisotropy ratio, and (not ``quick``) a fourth size,
    the coarse heart resolutions 3 and 6 mm with both mass matrices, and the time-step effect."""
    started = time.perf_counter()
    d_iso, d_ratio = 0.3, 3.0
    sizes = (1.0, 0.5, 0.25) if quick else (1.0, 0.5, 0.25, 0.125)
    out: dict[str, Any] = {"d_iso": d_iso, "d_ratio": d_ratio, "tolerance": CV_TOLERANCE}
    passed = True
    for direction, d in (("along", d_iso * d_ratio), ("across", d_iso)):
        speeds = [planar_wave_speed(h, d_iso, d_ratio, direction) for h in sizes]  # type: ignore[arg-type]
        fit = observed_order(sizes[-3:], speeds[-3:])
        cable = cable_speed(d, 0.05 if quick else 0.025)
        analytic = analytic_speed(d)
        row: dict[str, Any] = {
            "sizes": list(sizes),
            "speeds": speeds,
            **fit,
            "cable": cable,
            "analytic": analytic,
        }
        best = fit["extrapolated"] if fit["converged"] else speeds[-1]
        assert isinstance(best, float)
        row["error_vs_cable"] = best / cable - 1.0
        row["error_vs_analytic"] = best / analytic - 1.0
        row["ok"] = bool(
            fit["converged"]
            and abs(row["error_vs_cable"]) <= CV_TOLERANCE
            and abs(row["error_vs_analytic"]) <= CV_TOLERANCE
        )
        passed &= row["ok"]
        out[direction] = row
    along, across = out["along"]["speeds"][-1], out["across"]["speeds"][-1]
    out["anisotropy"] = {"ratio": along / across, "expected": math.sqrt(d_ratio)}
    if not quick:
        coarse: dict[str, Any] = {}
        for mass in ("consistent", "lumped"):
            for h in (3.0, 6.0):
                for direction in ("along", "across"):
                    speed = planar_wave_speed(h, d_iso, d_ratio, direction, mass=mass, dt_ms=0.1)  # type: ignore[arg-type]
                    coarse[f"{mass} h={h:g} {direction}"] = speed
        out["coarse"] = coarse
        out["dt"] = {
            f"h=0.5 along dt={dt:g}": planar_wave_speed(0.5, d_iso, d_ratio, "along", dt_ms=dt)
            for dt in (0.2, 0.1, 0.05, 0.025)
        }
    out["passed"] = bool(passed)
    out["seconds"] = time.perf_counter() - started
    return out

"""The finite-element monodomain (mech2ep.fem.ionic, mech2ep.fem.ep): single cell against a
tight-tolerance ODE reference, planar conduction against the 1-D cable and the analytic
Aliev–Panfilov speed, anisotropy, scar, capture and input errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mech2ep.errors import Mech2epError
from mech2ep.fem.box import cube_mesh
from mech2ep.fem.ep import (
    Monodomain,
    Stimulus,
    analytic_speed,
    cable_speed,
    observed_order,
    planar_wave_speed,
    verify_conduction,
)
from mech2ep.fem.ionic import TIME_SCALE_MS, AlievPanfilovParams, ap_reaction, ap_rhs

#: Planar speeds at 1 and 0.5 mm against the cable (measured: ≤ 0.6 % along, ≤ 1.7 % across).
CV_TOLERANCE = 0.03
D_ISO, D_RATIO = 0.3, 3.0


def _apd90(t: np.ndarray, u: np.ndarray) -> float:
    """Time from the upstroke through 0.1 peak to the fall below it, ms."""
    level = 0.1 * u.max()
    above = np.flatnonzero(u > level)
    return float(t[above[-1]] - t[above[0]])


def test_single_cell_beat_matches_a_tight_ode_reference() -> None:
    params = AlievPanfilovParams()
    amplitude, pulse, dt, end = 0.5, 1.0, 0.1, 600.0  # the threshold pulse: u → 0.5
    times = dt * np.arange(round(end / dt) + 1)
    u, v = np.zeros(1), np.zeros(1)
    trace = [0.0]
    for t0 in times[:-1]:
        current = amplitude if t0 < pulse - 1e-12 else None
        u, v = ap_reaction(u, v, dt, params, current)
        trace.append(float(u[0]))
    ours = np.array(trace)

    def rhs(t: float, y: np.ndarray, drive: float) -> list[float]:
        du, dv = ap_rhs(np.array([y[0]]), np.array([y[1]]), params)
        return [float(du[0]) / TIME_SCALE_MS + drive, float(dv[0]) / TIME_SCALE_MS]

    first = solve_ivp(rhs, (0, pulse), [0, 0], args=(amplitude,), rtol=1e-11, atol=1e-13)
    rest = solve_ivp(
        rhs,
        (pulse, end),
        first.y[:, -1],
        args=(0.0,),
        method="LSODA",
        rtol=1e-11,
        atol=1e-13,
        t_eval=times[times >= pulse],
    )
    reference = np.concatenate([np.interp(times[times < pulse], first.t, first.y[0]), rest.y[0]])
    assert abs(ours - reference).max() < 1e-3  # measured 1.5e-4
    assert 0.97 < ours.max() < 1.03 and abs(ours.max() / reference.max() - 1) < 1e-3
    apd, apd_ref = _apd90(times, ours), _apd90(times, reference)
    assert abs(apd / apd_ref - 1) < 2e-3
    assert 150 < apd < 450  # plausible for AP at 12.9 ms per unit (measured 259 ms)
    assert abs(ours[-1]) < 0.05  # back to rest


def test_a_resting_cell_stays_at_rest() -> None:
    u, v = ap_reaction(np.zeros(4), np.zeros(4), 50.0)
    assert np.all(u == 0) and np.all(v == 0)
    small, _ = ap_reaction(np.full(1, 0.15), np.zeros(1), 100.0)
    assert abs(small[0]) < 1e-3  # below threshold a = 0.2: decays


def test_cable_matches_the_analytic_front_speed() -> None:
    cable = cable_speed(0.9, 0.05)
    assert abs(cable / analytic_speed(0.9) - 1) < 0.01  # measured −0.45 %
    assert analytic_speed(0.9) == pytest.approx(0.31696, rel=1e-4)


@pytest.mark.parametrize("h", [1.0, 0.5])
def test_planar_speed_along_and_across_matches_the_cable(h: float) -> None:
    for direction, d in (("along", D_ISO * D_RATIO), ("across", D_ISO)):
        speed = planar_wave_speed(h, D_ISO, D_RATIO, direction)  # type: ignore[arg-type]
        cable = cable_speed(d, 0.05)
        assert abs(speed / cable - 1) < CV_TOLERANCE, (direction, speed, cable)


def test_anisotropy_ratio_is_the_square_root_of_d_ratio() -> None:
    along = planar_wave_speed(0.5, D_ISO, 4.0, "along")
    across = planar_wave_speed(0.5, D_ISO, 4.0, "across")
    assert along / across == pytest.approx(2.0, rel=0.03)


def test_consistent_mass_propagates_at_coarse_heart_resolutions() -> None:
    for h in (3.0, 6.0):
        for direction in ("along", "across"):
            speed = planar_wave_speed(h, D_ISO, D_RATIO, direction, dt_ms=0.1)  # type: ignore[arg-type]
            assert math.isfinite(speed) and speed > 0.1, (h, direction, speed)
    # lumped mass blocks across the fibres at 6 mm (the reason for the default)
    assert math.isnan(planar_wave_speed(6.0, D_ISO, D_RATIO, "across", dt_ms=0.1, mass="lumped"))


def _slab(h: float = 1.0, cells: tuple[int, int, int] = (12, 6, 6)) -> tuple:
    nodes, tets = cube_mesh(cells, h)
    fibre = np.zeros_like(nodes)
    fibre[:, 0] = 1.0
    return nodes, tets, fibre


def test_focal_wave_captures_and_direct_solver_agrees() -> None:
    nodes, tets, fibre = _slab()
    stim = Stimulus(centre=(0.0, 0.0, 0.0))
    runs = []
    for solver in ("cg", "direct"):
        model = Monodomain(
            nodes,
            tets,
            fibre,
            D_ISO,
            D_RATIO,
            0.1,
            stim,
            solver=solver,  # type: ignore[arg-type]
            cg_rtol=1e-10,
        )
        for t in range(5, 45, 5):
            model.advance_to(float(t))
            model.check_capture()
        assert model.t == pytest.approx(40.0)
        assert model.captured
        runs.append(model.u.copy())
        out = model.voltage()
        assert out.dtype == np.float32 and out.min() >= 0 and out.max() <= 1
        stats = model.stats
        assert stats["steps"] == 400 and stats["reaction_s"] > 0 and stats["diffusion_s"] > 0
    assert abs(runs[0] - runs[1]).max() < 1e-6


def test_a_weak_stimulus_that_does_not_capture_raises() -> None:
    nodes, tets, fibre = _slab(cells=(24, 6, 6))
    weak = Stimulus(centre=(4.0, 3.0, 3.0), amplitude=0.05)
    model = Monodomain(nodes, tets, fibre, D_ISO, D_RATIO, 0.2, weak)
    with pytest.raises(Mech2epError, match=r"^S1: the stimulus at \(4, 3, 3\) mm did not capture"):
        for t in range(10, 400, 10):
            model.advance_to(float(t))
            model.check_capture()


def test_a_stimulus_ball_without_nodes_raises_naming_the_radius() -> None:
    nodes, tets, fibre = _slab()
    far = Stimulus(centre=(100.0, 100.0, 100.0), radius_mm=2.0)
    with pytest.raises(Mech2epError, match="radius_mm = 2") as info:
        Monodomain(nodes, tets, fibre, D_ISO, D_RATIO, 0.1, far)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("change", "name"),
    [
        ({"d_iso": -0.1}, "d_iso"),
        ({"d_iso": 0.0}, "d_iso"),
        ({"d_ratio": 0.5}, "d_ratio"),
        ({"dt_ms": 0.0}, "dt_ms"),
        ({"dt_ms": -1.0}, "dt_ms"),
    ],
)
def test_bad_parameters_raise_one_line_naming_them(change: dict, name: str) -> None:
    nodes, tets, fibre = _slab(cells=(3, 3, 3))
    settings = {"d_iso": D_ISO, "d_ratio": D_RATIO, "dt_ms": 0.1, **change}
    with pytest.raises(Mech2epError, match=name) as info:
        Monodomain(nodes, tets, fibre, stimulus=Stimulus(centre=(0, 0, 0)), **settings)
    assert "\n" not in str(info.value)


def test_bad_stimulus_settings_raise() -> None:
    with pytest.raises(Mech2epError, match="radius_mm"):
        Stimulus(centre=(0, 0, 0), radius_mm=-1.0)
    with pytest.raises(Mech2epError, match="period_ms"):
        Stimulus(centre=(0, 0, 0), period_ms=1.0)


def test_periodic_stimulus_on_time() -> None:
    stim = Stimulus(centre=(0, 0, 0), duration_ms=2.0, period_ms=10.0)
    assert stim.on_time(0.0, 1.0) == pytest.approx(1.0)
    assert stim.on_time(1.5, 2.5) == pytest.approx(0.5)
    assert stim.on_time(5.0, 6.0) == 0.0
    assert stim.on_time(19.5, 20.5) == pytest.approx(0.5)
    assert stim.on_time(-3.0, -1.0) == 0.0


def test_a_scar_wall_blocks_conduction() -> None:
    nodes, tets, fibre = _slab(cells=(20, 4, 4))
    scar = (nodes[:, 0] >= 9.5) & (nodes[:, 0] <= 11.5)
    stim = Stimulus(centre=(0.0, 2.0, 2.0))
    model = Monodomain(nodes, tets, fibre, D_ISO, D_RATIO, 0.2, stim, scar=scar)
    model.advance_to(60.0)
    beyond = nodes[:, 0] > 12.0
    assert model.u[nodes[:, 0] < 8.0].max() > 0.5  # excited before the wall
    assert np.all(model.u[scar] == 0.0)
    assert model.u[beyond].max() < 0.05  # nothing crosses the scar


def test_observed_order_recovers_a_known_expansion() -> None:
    sizes = [1.0, 0.5, 0.25]
    fit = observed_order(sizes, [2.0 + 0.3 * h**2 for h in sizes])
    assert fit["converged"] and fit["order"] == pytest.approx(2.0, rel=1e-6)
    assert fit["extrapolated"] == pytest.approx(2.0, rel=1e-9)
    assert not observed_order(sizes, [1.0, 1.1, 1.05])["converged"]  # not monotone
    assert not observed_order(sizes, [1.0, 1.01, 1.03])["converged"]  # growing differences


def test_fem_ionic_parameters_are_validated() -> None:
    with pytest.raises(Mech2epError, match=r"a = 0\.7"):
        AlievPanfilovParams(a=0.7)


def test_verify_conduction_quick_passes() -> None:
    report = verify_conduction(quick=True)
    assert report["passed"], report
    assert report["along"]["converged"] and report["across"]["converged"]
    assert report["anisotropy"]["ratio"] == pytest.approx(math.sqrt(3.0), rel=0.03)

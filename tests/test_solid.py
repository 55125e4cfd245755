"""The SPH solid: operators, conservation, damping, stability, boundary, failure; Warp vs NumPy.

Small lattice blocks (dp = 1 mm, ≤ 300 particles), units mm, ms, kPa.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import warp_devices
from mech2ep.errors import Mech2epError
from mech2ep.sim.material import strain_energy
from mech2ep.sim.solid import MechanicsFailure, SolidConfig, SPHSolid
from shapes import random_frames
from solid_fixtures import affine, box_solid, lattice_box

BLOCK = lattice_box((8, 6, 5), 1.0)


def smooth_field(x: np.ndarray, amplitude: float) -> np.ndarray:
    """A displacement of the block's lowest shapes (no zero-energy content), mm."""
    size = np.ptp(x, axis=0) + 1.0
    waves = [np.sin(np.pi * x[:, k] / size[k]) for k in (1, 2, 0)]
    return amplitude * np.stack(waves, axis=1)


def potential(solid: SPHSolid) -> float:
    """Σ V W(F), kPa·mm³."""
    f = solid.deformation_gradient(solid.u)
    w = strain_energy(f, solid.fiber, solid.sheet, solid.material, solid.bulk)
    return float((solid.volume * w).sum())


def energies(solid: SPHSolid, steps: int) -> np.ndarray:
    """Total energy before each of ``steps`` sub-steps, measured as symplectic Euler conserves
    it: Π(u_n) + ½ Σ m v_{n−½}·v_{n+½} (exact for linear elasticity; the product of the
    half-step velocities removes the O(ω dt) error of ½ m v²)."""
    out = np.empty(steps)
    for k in range(steps):
        pot, before = potential(solid), solid.v.copy()
        solid.substep(solid.dt)
        out[k] = pot + 0.5 * float((solid.mass[:, None] * before * solid.v).sum())
    return out


# ---- operators -----------------------------------------------------------------------------
def test_patch_test() -> None:
    """Affine motion of a 12³ block: F = A everywhere (floor 0.2), no force where the
    supports of a particle and of all its neighbours are full (two supports from every face),
    relative to the largest force (the boundary particles carry the traction)."""
    from mech2ep.sim.neighbours import H_OVER_DP

    n = 12
    rng = np.random.default_rng(0)
    a = np.eye(3) + 0.2 * rng.standard_normal((3, 3))
    while np.linalg.det(a) <= 0.2:
        a = np.eye(3) + 0.2 * rng.standard_normal((3, 3))
    x = lattice_box((n, n, n), 1.0)
    solid = box_solid(x, 1.0, SolidConfig(correction_floor=0.2))
    f = solid.deformation_gradient(affine(x, a))
    force = np.linalg.norm(solid.internal_force(solid.stress(f)), axis=1)
    margin = 2 * 2.0 * H_OVER_DP
    inner = np.all((x >= margin) & (x <= n - margin), axis=1)
    assert inner.sum() == 8
    assert (np.linalg.norm(f - a, axis=(1, 2)) / np.linalg.norm(a)).max() < 1e-13
    assert force[inner].max() / force.max() < 1e-12


def test_patch_test_with_the_default_floor_is_exact_where_unclamped() -> None:
    from mech2ep.sim.neighbours import moment_matrices

    x = lattice_box((10, 10, 10), 1.0)
    solid = box_solid(x, 1.0, SolidConfig())
    a = np.array([[1.1, 0.05, 0.0], [-0.02, 0.95, 0.1], [0.03, 0.0, 1.02]])
    error = np.linalg.norm(solid.deformation_gradient(affine(x, a)) - a, axis=(1, 2))
    eig = np.linalg.eigvalsh(moment_matrices(solid.neighbours, solid.volume)).min(axis=1)
    unclamped = eig >= solid.config.correction_floor
    assert 0 < (~unclamped).sum() < 0.2 * solid.n  # edges and corners of the box only
    assert error[unclamped].max() < 1e-13
    assert error[~unclamped].max() > 1e-4  # the clamped ones are not exact: the floor acts


def test_rigid_rotation_is_stress_free() -> None:
    """Large rigid rotation: F is the rotation, P = 0 — frame indifference of the solid."""
    x = BLOCK
    solid = box_solid(x, 1.0, SolidConfig(correction_floor=0.2))
    c, s = np.cos(0.7), np.sin(0.7)
    q = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    f = solid.deformation_gradient(affine(x, q))
    assert np.abs(f - q).max() < 1e-13
    assert np.abs(solid.internal_force(solid.stress(f))).max() < 1e-9


# ---- conservation and damping --------------------------------------------------------------
def test_linear_momentum_is_conserved() -> None:
    """No springs, nothing held: Σ m v stays 0 to round-off over 100 sub-steps (viscosity and
    drag on, random fibres, active tension)."""
    rng = np.random.default_rng(4)
    n = len(BLOCK)
    fiber, sheet = random_frames(n, rng)
    solid = SPHSolid(BLOCK, np.ones(n), fiber, sheet, 1.0, SolidConfig())
    solid.u = 0.02 * rng.standard_normal((n, 3))
    solid.tension[:] = rng.uniform(0, 5, n)
    for _ in range(100):
        solid.substep(solid.dt)
    momentum = (solid.mass[:, None] * solid.v).sum(axis=0)
    scale = (solid.mass[:, None] * np.abs(solid.v)).sum()
    assert scale > 0
    assert np.abs(momentum).max() < 1e-12 * scale


def test_energy_is_conserved_without_damping() -> None:
    """Undamped, the energy stays within 1 % over 500 steps; from a random state (energy in
    every mode up to the highest) within 2 % at the stable step, and halving the step divides
    the deviation by ≥ 3 (symplectic Euler's error is O(dt²) where the force is the exact
    gradient of the energy; the measure is exact only for a linear law, Holzapfel–Ogden is
    not, and the bulk-modulus cap makes the step twice as long as with the paper's K)."""
    solid = box_solid(BLOCK, 1.0, SolidConfig(viscosity=0.0, drag=0.0))
    solid.u = smooth_field(BLOCK, 0.02)
    e = energies(solid, 500)
    assert np.abs(e / e[0] - 1).max() < 0.01
    deviation = []
    for cfl in (0.9, 0.45):
        solid = box_solid(BLOCK, 1.0, SolidConfig(viscosity=0.0, drag=0.0, cfl=cfl))
        solid.u = 1e-3 * np.random.default_rng(5).standard_normal(solid.u.shape)
        e = energies(solid, round(450 / cfl))
        deviation.append(np.abs(e / e[0] - 1).max())
    assert deviation[0] < 0.02
    assert deviation[0] > 3 * deviation[1]


def test_viscosity_never_moves_an_equilibrium() -> None:
    """At rest, or in rigid translation, the viscous force is exactly zero."""
    x = BLOCK
    a = np.array([[1.05, 0.02, 0.0], [0.0, 0.98, 0.03], [0.01, 0.0, 1.0]])
    forces = []
    for viscosity in (0.0, 10.0, 100.0):
        solid = box_solid(x, 1.0, SolidConfig(viscosity=viscosity))
        solid.u = affine(x, a)
        at_rest = solid.force()
        solid.v[:] = [0.3, -0.1, 0.2]
        forces.append((at_rest, solid.force()))
    for at_rest, moving in forces[1:]:
        assert np.array_equal(at_rest, forces[0][0])
        assert np.abs(moving - forces[0][1]).max() < 1e-12 * np.abs(forces[0][1]).max()


@pytest.mark.parametrize(("viscosity", "drag"), [(10.0, 0.0), (0.0, 0.3), (10.0, 0.3)])
def test_damping_dissipates(viscosity: float, drag: float) -> None:
    """With viscosity or drag the energy falls at every sub-step."""
    solid = box_solid(BLOCK, 1.0, SolidConfig(viscosity=viscosity, drag=drag))
    solid.u = smooth_field(BLOCK, 0.02)
    e = energies(solid, 300)
    assert (np.diff(e) <= 1e-12 * e[0]).all()
    assert e[-1] < 0.9 * e[0]


# ---- time step -----------------------------------------------------------------------------
def run_perturbed(solid: SPHSolid, dt: float, steps: int) -> float:
    """max |u| after ``steps`` sub-steps of dt from a random 1e-4 mm perturbation at rest."""
    solid.reset()
    solid.u = 1e-4 * np.random.default_rng(6).standard_normal(solid.u.shape)
    for _ in range(steps):
        solid.substep(dt)
        if np.abs(solid.u).max() > 1.0:
            break
    return float(np.abs(solid.u).max())


def test_stable_dt_is_stable_and_meaningful() -> None:
    """At the analysed step a random perturbation does not grow over 2000 sub-steps (undamped:
    the energy stays put); at 1.5× it (undamped) blows up — the limit is not just safe."""
    x = lattice_box((6, 6, 6), 1.0)
    undamped = box_solid(x, 1.0, SolidConfig(viscosity=0.0, drag=0.0))
    assert undamped.dt == pytest.approx(undamped.config.cfl * 2 / undamped.omega_max)
    start = run_perturbed(undamped, undamped.dt, 0)
    assert run_perturbed(undamped, undamped.dt, 2000) < 5 * start
    damped = box_solid(x, 1.0, SolidConfig())
    assert run_perturbed(damped, damped.dt, 2000) < start
    try:
        grown = run_perturbed(undamped, 1.5 * undamped.dt, 2000)
    except MechanicsFailure:
        grown = np.inf
    assert grown > 1e3 * start


def loaded_block(**overrides: float) -> SPHSolid:
    """A damped block pulled down by a body force from rest, one end held: a transient."""
    solid = box_solid(BLOCK, 1.0, SolidConfig(**overrides), fixed=BLOCK[:, 0] < 1.0)
    solid.external[:, 2] = -0.5
    return solid


def test_carried_steps_cover_the_clock_and_match_equal_steps() -> None:
    """advance(carry=True) over calls of 2.37 dt: ⌈total/dt⌉ steps of dt (not 3 per call),
    the state trails the clock by lag < dt, catch_up integrates exactly that lag, and the
    displacement is within 1.5 % RMS of a run of dt/10 steps (equal steps covering every call,
    the default, are within 1 %; both are first order in dt)."""
    calls = 40
    carried, exact, fine = loaded_block(), loaded_block(), loaded_block()
    call = 2.37 * carried.dt
    steps = 0
    for k in range(1, calls + 1):
        steps += carried.advance(call, carry=True)
        assert 0.0 <= carried.lag < carried.dt
        assert steps * carried.dt + carried.lag == pytest.approx(k * call, rel=1e-12)
        exact.advance(call)
    lagging, lag = carried.u.copy(), carried.lag
    assert lag > 0.1 * carried.dt
    steps += carried.catch_up()
    assert np.abs(carried.u - lagging - lag * carried.v).max() < 1e-12  # one step of the lag
    assert carried.lag == 0.0
    assert steps == math.ceil(calls * call / carried.dt)  # 95, where equal steps need 120
    assert exact.substeps == 3 * calls
    for _ in range(10 * calls):
        fine.advance(call / 10)

    def error(u: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.sum((u - fine.u) ** 2, axis=1))))

    scale = np.sqrt(np.mean(np.sum(fine.u**2, axis=1)))
    assert scale > 0.1  # mm: it moved
    assert error(carried.u) < 0.015 * scale
    assert error(exact.u) < 0.01 * scale


def test_bulk_modulus_cap() -> None:
    """K = min(E/(3(1 − 2ν)), cap): the paper's K below the cap, the cap above it, none when
    disabled; the stable step of a block (bulk waves set ω_max) grows as √(K_phys/K)."""
    assert SolidConfig(young=2.0).bulk == pytest.approx(2.0 / 0.003)  # 667 < 833: physical
    assert SolidConfig(young=15.0).bulk == 833.0
    assert SolidConfig(young=15.0, max_bulk_modulus=None).bulk == pytest.approx(5000.0)
    with pytest.raises(Mech2epError, match="max_bulk_modulus"):
        SolidConfig(max_bulk_modulus=-1.0)
    x = lattice_box((6, 6, 6), 1.0)
    capped = box_solid(x, 1.0, SolidConfig(viscosity=0.0, drag=0.0))
    paper = box_solid(x, 1.0, SolidConfig(viscosity=0.0, drag=0.0, max_bulk_modulus=None))
    assert capped.dt / paper.dt == pytest.approx(np.sqrt(paper.bulk / capped.bulk), rel=0.05)


# ---- boundary ------------------------------------------------------------------------------
def test_base_springs_act_on_base_particles_only() -> None:
    """A rigid translation of everything: the force is −k_b V u on the base, 0 elsewhere."""
    x = BLOCK
    n = len(x)
    base = x[:, 2] < 1.0
    k_b = 50.0
    solid = SPHSolid(
        x,
        np.ones(n),
        np.tile([1.0, 0, 0], (n, 1)),
        np.tile([0, 1.0, 0], (n, 1)),
        1.0,
        SolidConfig(base_stiffness=k_b),
        base=base,
    )
    shift = np.array([0.3, -0.2, 0.5])
    solid.u[:] = shift
    force = solid.force()
    expected = np.where(base[:, None], -k_b * solid.volume[:, None] * shift, 0.0)
    assert np.abs(force - expected).max() < 1e-10


def test_fixed_particles_stay_put() -> None:
    x = BLOCK
    solid = box_solid(x, 1.0, SolidConfig(), fixed=x[:, 0] < 1.0)
    solid.external[:, 2] = -1.0
    for _ in range(50):
        solid.substep(solid.dt)
    assert np.abs(solid.u[solid.fixed]).max() == 0.0
    assert np.abs(solid.u[~solid.fixed]).max() > 0.0


# ---- failure -------------------------------------------------------------------------------
def inverting_field(x: np.ndarray) -> tuple[np.ndarray, int]:
    """A displacement that inverts the particles about the block's centre, the centre one the
    most (det F ≈ −1 there); returns it and the centre particle's index."""
    centre = int(np.argmin(np.linalg.norm(x - x.mean(axis=0), axis=1)))
    r = x - x[centre]
    return -2.0 * r * np.exp(-(r**2).sum(axis=1) / 9.0)[:, None], centre


def test_inverted_particle_raises_naming_it() -> None:
    solid = box_solid(BLOCK, 1.0, SolidConfig())
    u, centre = inverting_field(BLOCK)
    det = np.linalg.det(solid.deformation_gradient(u))
    assert int(np.argmin(det)) == centre and det[centre] < 0
    solid.u = u
    with pytest.raises(MechanicsFailure, match=rf"particle {centre} inverted"):
        solid.substep(solid.dt)


# ---- Warp vs NumPy -------------------------------------------------------------------------
def random_pair(device: str, by_pair: bool | None = None):
    """The same small random body on both paths (random fibres, base, held particles, loads)."""
    from mech2ep.sim.solid_warp import WarpSolid

    rng = np.random.default_rng(7)
    x = lattice_box((6, 5, 4), 1.0)
    n = len(x)
    fiber, sheet = random_frames(n, rng)
    volume = rng.uniform(0.9, 1.1, n)
    config = SolidConfig(material="wang")
    kwargs = dict(base=x[:, 2] < 1.0, fixed=x[:, 0] < 1.0, contractile=rng.random(n) > 0.2)
    ref = SPHSolid(x, volume, fiber, sheet, 1.0, config, **kwargs)
    dev = WarpSolid(x, volume, fiber, sheet, 1.0, config, device=device, by_pair=by_pair, **kwargs)
    u = 0.03 * rng.standard_normal((n, 3))
    v = 0.01 * rng.standard_normal((n, 3))
    tension = rng.uniform(0, 10, n)
    body = rng.standard_normal((n, 3))
    ref.u, ref.v, ref.tension, ref.external = u.copy(), v.copy(), tension.copy(), body.copy()
    dev.set_state(u, v)
    dev.set_tension(tension)
    dev.set_external(body)
    return ref, dev


def test_pairs_in_fours_keeps_every_pair_and_pads_with_self() -> None:
    """Regrouped rows hold the same pairs (and values) plus self-pairs of value 0."""
    pytest.importorskip("warp")
    from mech2ep.sim.solid_warp import pairs_in_fours

    rng = np.random.default_rng(1)
    counts = np.array([0, 1, 4, 5, 7])
    offsets = np.concatenate([[0], np.cumsum(counts)])
    index = rng.integers(0, 5, offsets[-1])
    values = rng.standard_normal((offsets[-1], 3))
    offsets4, index4, values4 = pairs_in_fours(offsets, index, values)
    assert np.diff(offsets4).tolist() == [0, 1, 1, 2, 2]
    for i in range(5):
        rows = slice(offsets4[i], offsets4[i + 1])
        pairs = slice(offsets[i], offsets[i + 1])
        got, want = index4[rows].ravel(), index[pairs]
        assert sorted(got[values4[rows].reshape(-1, 3).any(axis=1)]) == sorted(want)
        assert (got[len(want) :] == i).all() and not values4[rows].reshape(-1, 3)[len(want) :].any()
        assert np.allclose(values4[rows].sum(axis=(0, 1)), values[pairs].sum(axis=0))


@pytest.mark.parametrize("by_pair", [True, False], ids=["by-pair", "by-particle"])
@pytest.mark.parametrize("device", warp_devices())
def test_warp_substep_matches_numpy(device: str, by_pair: bool) -> None:
    """Both force sums (scatter by pair, gather by particle) agree with the float64 reference
    to float32 rounding, over three steps (the by-pair path must leave its force buffer at 0)."""
    ref, dev = random_pair(device, by_pair)
    assert dev.dt == ref.dt
    v0, u0 = ref.v.copy(), ref.u.copy()
    for _ in range(3):
        ref.substep(ref.dt)
        dev.substep(ref.dt)
    dv_ref, dv_dev = ref.v - v0, dev.velocity() - v0
    assert np.abs(dv_ref).max() > 0
    assert np.abs(dv_dev - dv_ref).max() < 1e-4 * np.abs(dv_ref).max()
    du_ref, du_dev = ref.u - u0, dev.displacement() - u0
    assert np.abs(du_dev - du_ref).max() < 1e-4 * np.abs(du_ref).max()


@pytest.mark.parametrize("device", warp_devices())
def test_warp_deformation_gradient_exact_for_large_affine_motion(device: str) -> None:
    """F from Σ u_j ⊗ g_k − u_i ⊗ Σ g_k (no per-pair difference) stays exact in float32 for
    an affine motion with a 20 mm translation: det F and I₁ the kernel reduces match the
    affine map's to 1e-5 (the translation cancels in the float64 reference by construction)."""
    from mech2ep.sim.solid_warp import WarpSolid

    x = lattice_box((6, 6, 6), 1.0)
    n = len(x)
    a = np.array([[1.1, 0.05, 0.0], [0.0, 0.95, 0.02], [0.03, 0.0, 1.0]])
    u = x @ (a - np.eye(3)).T + np.array([20.0, -15.0, 10.0])
    solid = WarpSolid(
        x, np.ones(n), np.tile([1.0, 0, 0], (n, 1)), np.tile([0, 1.0, 0], (n, 1)), 1.0,
        SolidConfig(correction_floor=1e-6), device=device,
    )  # fmt: skip
    solid.set_state(u, np.zeros_like(u))
    solid.substep(1e-9)
    jac = solid._jac.numpy()
    i1 = solid._inv1.numpy()
    assert np.abs(jac - np.linalg.det(a)).max() < 1e-5
    assert np.abs(i1 - np.sum(a * a)).max() < 1e-5


@pytest.mark.parametrize("device", warp_devices())
def test_warp_inverted_particle_raises_naming_it(device: str) -> None:
    from mech2ep.sim.solid_warp import WarpSolid

    x = BLOCK
    n = len(x)
    solid = WarpSolid(
        x,
        np.ones(n),
        np.tile([1.0, 0, 0], (n, 1)),
        np.tile([0, 1.0, 0], (n, 1)),
        1.0,
        SolidConfig(),
        device=device,
    )
    u, centre = inverting_field(x)
    solid.set_state(u, np.zeros_like(u))
    with pytest.raises(MechanicsFailure, match=rf"particle {centre} inverted"):
        solid.advance(solid.dt)

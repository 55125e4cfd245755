"""Anisotropic SPH diffusion: exactness on the lattice, conservation, stability, scar, Warp."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from conftest import warp_devices
from mech2ep.errors import Mech2epError
from mech2ep.sim.diffusion import DiffusionOperator, WarpDiffusion, diffusion_tensors
from mech2ep.sim.neighbours import H_OVER_DP, build_neighbours, correction_matrices

DP = 1.0
HALF = 8  # lattice block of 17³ sites


def _block(jitter: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    g = np.arange(-HALF, HALF + 1) * DP
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3).astype(float)
    x += jitter * DP * np.random.default_rng(seed).uniform(-1, 1, x.shape)
    return x, np.full(len(x), DP**3)


def _fibres(n: int, direction) -> np.ndarray:
    f = np.asarray(direction, float)
    return np.tile(f / np.linalg.norm(f), (n, 1))


# Interior: farther than two kernel supports (2 × 2h) from the block's faces, so that neither
# a particle's own support nor its neighbours' are cut by the surface.
INTERIOR = HALF * DP - 2 * 2 * H_OVER_DP * DP


@pytest.mark.parametrize(
    ("ratio", "direction"),
    [(1.0, (1, 0, 0)), (2.0, (1, 0, 0)), (4.0, (1, 1, 0)), (3.0, (0.3, 0.5, 0.8))],
)
def test_exact_for_quadratic_fields_on_the_lattice(ratio: float, direction) -> None:
    """L(½ xᵀHx) = tr(D H) at every interior particle, for any constant D (to round-off)."""
    x, volume = _block()
    tensors = diffusion_tensors(_fibres(len(x), direction), 0.1, ratio)
    op = DiffusionOperator.build(x, volume, DP, tensors)
    h = np.array([[1.0, 0.3, 0.2], [0.3, -0.5, 0.1], [0.2, 0.1, 0.8]])
    lap = op.apply(0.5 * np.einsum("ni,ij,nj->n", x, h, x))
    interior = np.all(np.abs(x) <= INTERIOR, axis=1)
    assert interior.sum() >= 27
    exact = np.trace(tensors[0] @ h)
    assert np.abs(lap[interior] - exact).max() < 1e-9 * np.abs(tensors[0]).sum()


def test_linear_fields_have_zero_laplacian_in_the_interior() -> None:
    x, volume = _block()
    op = DiffusionOperator.build(
        x, volume, DP, diffusion_tensors(_fibres(len(x), (1, 2, 0)), 0.2, 4)
    )
    lap = op.apply(x @ np.array([0.7, -1.1, 0.4]) + 3.0)
    interior = np.all(np.abs(x) <= INTERIOR, axis=1)
    assert np.abs(lap[interior]).max() < 1e-10


@pytest.mark.parametrize("jitter", [0.0, 0.15])
def test_conservative_and_stable_with_heterogeneity(jitter: float) -> None:
    """Σ V_i L_i = 0 (no flux leaves the tissue) and the spectrum of L is ≤ 0, for fibre
    ratio 4, rotating fibres, ±30 % heterogeneity, on a lattice and a jittered cloud."""
    x, volume = _block(jitter)
    rng = np.random.default_rng(1)
    angle = 0.2 * x[:, 2]
    fibres = np.stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)], axis=1)
    scale = 1.0 + 0.3 * rng.uniform(-1, 1, len(x))
    op = DiffusionOperator.build(x, volume, DP, diffusion_tensors(fibres, 0.1, 4.0, scale))
    u = rng.uniform(0, 1, len(x))
    lap = op.apply(u)
    assert abs((volume * lap).sum()) < 1e-12 * np.abs(volume * lap).sum()
    # V L is symmetric, so its eigenvalues are real; the largest must not be positive.
    sym = op.matrix().multiply(volume[:, None]).tocsr()
    assert abs(sym - sym.T).max() < 1e-14
    top = spla.eigsh(sym, k=1, which="LA", return_eigenvectors=False)[0]
    assert top < 1e-10
    # Explicit Euler at the stability-derived step does not amplify anything.
    dt = op.stable_dt()
    energy = [float(volume @ u**2)]
    for _ in range(100):
        u = u + dt * op.apply(u)
        energy.append(float(volume @ u**2))
    assert np.all(np.diff(energy) <= 1e-12)


def test_scar_receives_no_flux() -> None:
    x, volume = _block()
    scar = np.linalg.norm(x - [2.0, 0.0, 0.0], axis=1) < 3.0
    op = DiffusionOperator.build(
        x, volume, DP, diffusion_tensors(_fibres(len(x), (1, 0, 0)), 0.1, 2), ~scar
    )
    u = np.zeros(len(x))
    u[scar] = 1.0  # a scar "at the plateau" must not excite its neighbours
    assert np.all(op.apply(u) == 0.0)
    nb = op.neighbours
    assert not scar[nb.index].any() and not scar[nb.row].any()


def test_correction_matrices_make_gradients_exact_at_the_surface() -> None:
    x, volume = _block()
    nb = build_neighbours(x, DP)
    b = correction_matrices(nb, volume)
    slope = np.array([0.5, -2.0, 1.5])
    u = x @ slope
    contrib = (u[nb.index] - u[nb.row])[:, None] * np.einsum(
        "pab,pb->pa", b[nb.row], nb.gradient_of_kernel()
    )
    grad = np.zeros_like(x)
    np.add.at(grad, nb.row, contrib * volume[nb.index][:, None])
    assert np.allclose(grad, slope, atol=1e-10)  # surface and corner particles included


@pytest.mark.parametrize("device", warp_devices())
def test_warp_kernel_matches_numpy(device: str) -> None:
    from mech2ep.sim._warp import warp

    wp = warp()
    x, volume = _block(0.1)
    rng = np.random.default_rng(2)
    fibres = rng.normal(size=x.shape)
    fibres /= np.linalg.norm(fibres, axis=1, keepdims=True)
    op = DiffusionOperator.build(x, volume, DP, diffusion_tensors(fibres, 0.3, 3.0))
    u = rng.uniform(0, 1, len(x))
    kernel = WarpDiffusion(op, device)
    out = wp.zeros(len(x), dtype=wp.float32, device=device)
    kernel.apply(wp.array(u.astype(np.float32), device=device), out)
    ref = op.apply(u)
    assert np.allclose(out.numpy(), ref, rtol=1e-4, atol=1e-5 * np.abs(ref).max())


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"d_iso": -0.1}, "D_iso"),
        ({"d_iso": 0.0}, "D_iso"),
        ({"d_ratio": 0.5}, "D_ratio"),
        ({"fiber": np.full((4, 3), np.nan)}, "fibres"),
        ({"fiber": np.zeros((4, 2))}, "fibres"),
    ],
)
def test_bad_diffusion_parameters_are_refused(kwargs, message) -> None:
    args = {"fiber": _fibres(4, (1, 0, 0)), "d_iso": 0.1, "d_ratio": 2.0, **kwargs}
    with pytest.raises(Mech2epError, match=message):
        diffusion_tensors(**args)


def test_csr_application_equals_the_pair_sum() -> None:
    x, volume = _block(0.1)
    rng = np.random.default_rng(4)
    op = DiffusionOperator.build(
        x, volume, DP, diffusion_tensors(_fibres(len(x), (1, 1, 1)), 0.2, 3)
    )
    u = rng.uniform(0, 1, len(x))
    assert np.allclose(op.apply(u), op.apply_pairs(u), rtol=1e-12, atol=1e-14)


def _top_eigenvalue(op: DiffusionOperator, volume: np.ndarray) -> float:
    """Largest eigenvalue of the symmetrised operator V^½ L V^−½ (1/ms)."""
    import scipy.sparse as sp

    root = np.sqrt(volume)
    sym = sp.diags(root) @ op.matrix() @ sp.diags(1.0 / root)
    return float(spla.eigsh(0.5 * (sym + sym.T), k=1, which="LA", return_eigenvectors=False)[0])


@pytest.mark.parametrize("ratio", [2.0, 4.0])
def test_no_growing_mode_in_a_thin_walled_heart(heart3, ratio: float, monkeypatch) -> None:
    """On the dp = 3 mm heart (walls 3-4 particles thick):

    - fitted at every particle and unguarded, the operator has a growing mode (largest
      eigenvalue > 0.1/ms), so this heart is a case that needs the guard;
    - as built, its largest eigenvalue is ≤ STABLE_RATE;
    - against the reference of the same operator with ``_stabilise`` bypassed (the fitted
      weights), the guard only sets negative weights to zero, on at most 1 % of the pairs, and
      leaves every pair between two well-supported particles (the bulk, > 80 % of the pairs,
      some of them negative) at its fitted weight.

    Measured values: docs/electrophysiology.md ("Thin walls")."""
    from mech2ep.sim import diffusion
    from mech2ep.sim.diffusion import FIT_FLOOR, STABLE_RATE
    from mech2ep.sim.neighbours import moment_matrices

    x, volume, dp = heart3.positions, heart3.volume, heart3.dp
    tensors = diffusion_tensors(heart3.fiber, 0.2, ratio)
    op = DiffusionOperator.build(x, volume, dp, tensors)
    fit_everywhere = diffusion._angular_tensors
    with monkeypatch.context() as patch:
        patch.setattr(diffusion, "_stabilise", lambda nb, volume, weights, clip: weights)
        fitted = DiffusionOperator.build(x, volume, dp, tensors)
        patch.setattr(
            diffusion, "_angular_tensors", lambda nb, r, t, fit=None: fit_everywhere(nb, r, t)
        )
        unguarded = DiffusionOperator.build(x, volume, dp, tensors)

    assert _top_eigenvalue(unguarded, volume) > 0.1
    assert _top_eigenvalue(op, volume) <= STABLE_RATE

    nb = op.neighbours
    assert np.array_equal(nb.index, fitted.neighbours.index)
    changed = op.weights != fitted.weights
    assert np.all(fitted.weights[changed] < 0) and np.all(op.weights[changed] == 0)
    assert changed.mean() <= 0.01
    supported = np.linalg.eigvalsh(moment_matrices(nb, volume))[:, 0] >= FIT_FLOOR
    bulk = supported[nb.row] & supported[nb.index]
    assert bulk.mean() > 0.8
    assert (fitted.weights[bulk] < 0).any()  # so a guard clipping every negative weight fails
    assert not changed[bulk].any()

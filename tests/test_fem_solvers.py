"""How the FEM mechanics solves, not what: the sparse direct solvers (mech2ep.fem.direct:
SuperLU always, PARDISO where MKL is installed) against SciPy's own sparse solve, and the same
equilibrium whichever factorises and whichever Newton iteration (mixed or energy) gets there."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from mech2ep.errors import Mech2epError
from mech2ep.fem import direct
from mech2ep.fem.box import box_mesh
from mech2ep.fem.direct import DirectSolver, resolve_solver
from mech2ep.fem.mechanics import MechanicsOptions, QuasiStaticSolid

needs_mkl = pytest.mark.skipif(
    direct.mkl_library() is None, reason="Intel MKL (the optional 'pardiso' extra) not installed"
)


def _quasi_definite(seed: int, n: int = 300, m: int = 100) -> sp.csc_matrix:
    """[[K, Bᵀ], [B, −D]], K SPD, D > 0 diagonal: symmetric indefinite, as the tangent."""
    rng = np.random.default_rng(seed)
    a = sp.random(n, n, density=0.02, random_state=rng)
    k = a @ a.T + sp.eye(n) * 2.0
    b = sp.random(m, n, density=0.03, random_state=rng)
    d = sp.diags(rng.uniform(0.5, 2.0, m))
    return sp.bmat([[k, b.T], [b, -d]], format="csc")


@pytest.mark.parametrize("name", ["superlu", pytest.param("pardiso", marks=needs_mkl)])
def test_solves_match_scipy(name: str) -> None:
    """A symmetric indefinite system, factorised twice on one pattern (new values the second
    time): the solution equals scipy.sparse.linalg.spsolve's to 1e-10 relative."""
    first = _quasi_definite(1)
    second = first.copy()
    second.data = second.data * 1.5  # same pattern, new values (still symmetric)
    solver = DirectSolver(name, first)
    rhs = np.random.default_rng(2).standard_normal(first.shape[0])
    for matrix in (first, second):
        solver.factorize(matrix)
        got = solver.solve(rhs)
        want = spla.spsolve(matrix, rhs)
        assert np.linalg.norm(got - want) <= 1e-10 * np.linalg.norm(want)
    solver.discard()
    assert not solver.ready


def test_unknown_solver_and_missing_mkl(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(Mech2epError, match="linear_solver 'umfpack': unknown"):
        resolve_solver("umfpack")
    monkeypatch.setattr(direct, "mkl_library", lambda: None)
    assert resolve_solver("auto") == "superlu"
    with pytest.raises(Mech2epError, match="Intel MKL is not installed"):
        resolve_solver("pardiso")
    with pytest.raises(Mech2epError, match="Intel MKL is not installed"):
        MechanicsOptions(linear_solver="pardiso")


@needs_mkl
def test_equilibrium_independent_of_solver() -> None:
    """A contracting block with the horizontal base: the same node positions to 1e-9 mm from
    SuperLU and PARDISO (the solver changes only how the Newton steps are solved)."""
    nodes, tets = box_mesh((12.0, 6.0, 6.0), (6, 3, 3))
    n = len(nodes)
    c = np.sqrt(0.5)
    fibre, sheet = np.tile([c, c, 0.0], (n, 1)), np.tile([-c, c, 0.0], (n, 1))
    base = np.isclose(nodes[:, 2], 0.0)
    positions = []
    for name in ("superlu", "pardiso"):
        solid = QuasiStaticSolid(
            nodes, tets, fibre, sheet, base, MechanicsOptions(linear_solver=name)
        )
        for t in (2.0, 4.0):
            x = solid.solve(np.full(n, t))
        positions.append(x)
    assert np.abs(positions[0] - nodes).max() > 0.05  # it moved
    assert np.abs(positions[0] - positions[1]).max() < 1e-9


def test_mixed_newton_reaches_the_energy_newtons_equilibrium(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The nodal form's Newton on displacements and pressures (the default) and the energy
    line-search Newton on displacements alone (its fall-back) stop at the same equilibrium of Π:
    a twisting, contracting block (fibres rotating through the wall, base horizontal), node
    positions equal to 1e-6 mm (the Newton tolerance's increment bound is √tol·h = 2e-4 mm),
    and the mixed path needs fewer iterations."""
    nodes, tets = box_mesh((10.0, 10.0, 16.0), (4, 4, 6))
    n = len(nodes)
    angle = np.deg2rad(60.0) * (2.0 * nodes[:, 0] / 10.0 - 1.0)  # helix through the wall
    fibre = np.stack([np.zeros(n), np.cos(angle), np.sin(angle)], axis=1)
    sheet = np.tile([1.0, 0.0, 0.0], (n, 1))
    base = np.isclose(nodes[:, 2], 0.0)

    def run() -> tuple[np.ndarray, int]:
        solid = QuasiStaticSolid(nodes, tets, fibre, sheet, base, MechanicsOptions())
        for t in (3.0, 6.0, 9.0):
            x = solid.solve(np.full(n, t))
        return x, int(solid.stats["total_newton_iterations"])

    mixed, mixed_its = run()
    monkeypatch.setattr(QuasiStaticSolid, "_newton_mixed", lambda self, *a: None)
    energy, energy_its = run()
    assert np.abs(mixed - nodes).max() > 0.3  # it moved
    assert np.abs(mixed - energy).max() < 1e-6
    assert mixed_its < energy_its  # 44 against 232 when written


def test_replay_benchmark_runs_and_variants_agree(tmp_path) -> None:
    """benchmarks/fem_mechanics_replay.py on a tiny case: two variants of the GMRES refresh
    rule replay the same frames to the same positions (1e-6 mm)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "fem_mechanics_replay.py"
    out = tmp_path / "replay.json"
    args = ["--resolution", "very-low", "--duration", "40", "--variants", "superlu,superlu-k40"]
    subprocess.run([sys.executable, str(script), *args, "--json", str(out)], check=True)
    rows = json.loads(out.read_text())["variants"]
    assert [r["variant"] for r in rows] == ["superlu", "superlu-k40"]
    assert all(r["newton_iterations"] > 0 for r in rows)
    assert rows[1]["max_position_difference_mm"] < 1e-6

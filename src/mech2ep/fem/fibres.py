"""Laplace–Dirichlet rule-based fibres (Bayer et al. 2012) on a labelled tetrahedral mesh.

Three P1 Laplace solves (scikit-fem), each with zero flux on the other boundaries, give four
potentials:

- φ_epi = 1 on EPI, 0 on the endocardia; φ_rv = 1 on RV_ENDO, 0 on EPI and LV_ENDO;
  φ_lv = 1 − φ_epi − φ_rv (the three share one operator and sum to one);
- ψ = 0 at the apex (the nodes within a quarter element of the lowest, farthest from the
  base plane), 1 on BASE (apex → base).

Their nodal gradients (volume-weighted averages of the element gradients) give, at every
node, orthonormal frames Q = [ê_c ê_l ê_t] (``axis``: ê_l along ∇ψ, ê_t the transmural
gradient made orthogonal to it, ê_c = ê_l × ê_t) for the LV (−∇φ_lv), the RV (∇φ_rv) and the
epicardium (∇φ_epi). With d = φ_rv / (φ_lv + φ_rv), each frame is turned by its helix angle α
about ê_t and its sheet angle β about the new ê_c (``orient``):

    septum   α_s(d) = α_endo (1 − d) − α_endo d         (the same form for β)
    wall     α_w(φ_epi) = α_endo (1 − φ_epi) + α_epi φ_epi
    Q_endo = bislerp(orient(Q_lv, α_s), orient(Q_rv, α_s), d)
    Q      = bislerp(Q_endo, orient(Q_epi, α_w), φ_epi)

``bislerp`` is the quaternion slerp of Bayer et al.: of the frames equivalent to the second
(its axes flipped in pairs: the quaternion times 1, i, j, k) the one nearest to the first is
interpolated. The fibre is Q's first column, the sheet its third (transmural when β = 0, the
SPH convention of mech2ep.geometry.fibres), the normal fibre × sheet. On a free wall the
helix angle goes from α_endo at the endocardium to α_epi at the epicardium, monotone (for
±60°: about 60° − 120° φ_epi², Bayer's blend is not linear in depth).

Without RV_ENDO the LV rule alone (Q_endo = orient(Q_lv)); an ENDO face counts as LV
endocardium (an RV_ENDO alone too); without BASE faces ê_l follows the long axis +z.

Reference: Bayer, J. D., Blake, R. C., Plank, G., Trayanova, N. A. (2012). A novel rule-based
algorithm for assigning myocardial fiber orientation to computational heart models. Ann.
Biomed. Eng. 40, 2243–2254.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError
from mech2ep.fem import p1
from mech2ep.fem.mesh import TetMesh, element_size
from mech2ep.geometry.labels import SurfaceLabel

__all__ = ["Fibres", "bislerp", "laplace_dirichlet", "ldrb_fibres", "nodal_gradient"]

# The apex: nodes within this many elements of the lowest one (a whole flat bottom counts).
_APEX = 0.25
# Below this |v − (v·ê_l) ê_l| / |v| a transmural direction is taken ⟂ to ê_l (apex, base rim).
_DEGENERATE = 1e-6


@dataclass(frozen=True, eq=False)
class Fibres:
    """Unit, orthonormal fibre, sheet and sheet-normal directions at every node, and the
    transmural depth φ_epi in [0, 1] (0 endocardium, 1 epicardium)."""

    fiber: NDArray[np.float64]
    sheet: NDArray[np.float64]
    normal: NDArray[np.float64]
    transmural: NDArray[np.float64]


# ----------------------------------------------------------------------------- Laplace


def laplace_dirichlet(
    mesh: TetMesh, fixed: NDArray[np.bool_], values: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(N,) P1 solution of ∇²u = 0 with u = values at the ``fixed`` nodes and zero flux
    elsewhere; ``values`` may be (N,) or (N, k) for k right-hand sides with the same nodes."""
    from scipy.sparse.linalg import splu
    from skfem import Basis, ElementTetP1, MeshTet
    from skfem.models.poisson import laplace

    skmesh = MeshTet(np.ascontiguousarray(mesh.nodes.T), np.ascontiguousarray(mesh.tets.T))
    basis = Basis(skmesh, ElementTetP1())
    stiffness = laplace.assemble(basis).tocsr()
    free = np.flatnonzero(~fixed)
    values = np.asarray(values, dtype=np.float64)
    u = np.array(values, copy=True)
    columns = u.reshape(len(u), -1)
    if len(free):
        rhs = -stiffness[free][:, fixed] @ columns[fixed]
        solved = splu(stiffness[free][:, free].tocsc()).solve(np.asarray(rhs))
        columns[free] = solved.reshape(len(free), -1)
    return u


def nodal_gradient(mesh: TetMesh, u: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 3) gradient of a P1 field at the nodes: the element gradients averaged with the
    element volumes as weights, units of u per mm."""
    grad, volume = p1.gradients(mesh.nodes, mesh.tets)
    element = np.einsum("mai,ma->mi", grad, u[mesh.tets])
    out = np.zeros((mesh.n_nodes, 3))
    weight = np.zeros(mesh.n_nodes)
    for a in range(4):
        np.add.at(out, mesh.tets[:, a], element * volume[:, None])
        np.add.at(weight, mesh.tets[:, a], volume)
    return out / np.maximum(weight, 1e-300)[:, None]


# ----------------------------------------------------------------------------- frames


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rows of v at unit length (zero rows stay zero)."""
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(norm > 0, norm, 1.0)


def _axis(e_l: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 3, 3) frames [ê_c ê_l ê_t] as columns: ê_l = unit(e_l), ê_t = v made orthogonal
    to it, ê_c = ê_l × ê_t (where v is parallel to ê_l or zero, any ê_t ⟂ ê_l)."""
    e1 = _unit(e_l)
    e2 = v - np.einsum("ij,ij->i", v, e1)[:, None] * e1
    norm = np.linalg.norm(e2, axis=1)
    bad = norm <= _DEGENERATE * np.maximum(np.linalg.norm(v, axis=1), 1e-300)
    if bad.any():
        helper = np.where(np.abs(e1[bad, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        e2[bad] = helper - np.einsum("ij,ij->i", helper, e1[bad])[:, None] * e1[bad]
    e2 = _unit(e2)
    return np.stack([np.cross(e1, e2), e1, e2], axis=2)


def _orient(
    q: NDArray[np.float64], alpha: NDArray[np.float64], beta: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Frames turned by α (rad) about their third axis, then by β (rad) about the new first."""
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    zero, one = np.zeros_like(ca), np.ones_like(ca)
    ra = np.stack([np.stack([ca, -sa, zero], -1), np.stack([sa, ca, zero], -1),
                   np.stack([zero, zero, one], -1)], axis=1)  # fmt: skip
    rb = np.stack([np.stack([one, zero, zero], -1), np.stack([zero, cb, sb], -1),
                   np.stack([zero, -sb, cb], -1)], axis=1)  # fmt: skip
    return np.einsum("nij,njk,nkl->nil", q, ra, rb)


def _quaternion(r: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 4) unit quaternions (w, x, y, z) of rotation matrices (N, 3, 3)."""
    trace = np.trace(r, axis1=1, axis2=2)
    diag = np.diagonal(r, axis1=1, axis2=2)
    candidates = np.stack([trace, diag[:, 0], diag[:, 1], diag[:, 2]], axis=1)
    pick = np.argmax(candidates, axis=1)  # the largest component, for accuracy
    q = np.empty((len(r), 4))
    for k in range(4):
        sel = pick == k
        m = r[sel]
        s = 2.0 * np.sqrt(np.maximum(1.0 + 2.0 * candidates[sel, k] - trace[sel], 1e-300))
        a, b, c = m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]
        d, e, f = m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1]
        rows = {
            0: (s / 4, a / s, b / s, c / s),
            1: (a / s, s / 4, d / s, e / s),
            2: (b / s, d / s, s / 4, f / s),
            3: (c / s, e / s, f / s, s / 4),
        }[k]
        q[sel] = np.stack(rows, axis=1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _rotation(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 3, 3) rotation matrices of unit quaternions (w, x, y, z)."""
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def _times_units(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 4, 4): q·1, q·i, q·j, q·k (the frame with two of its axes flipped, three ways)."""
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([w, x, y, z], -1),
            np.stack([-x, w, z, -y], -1),
            np.stack([-y, -z, w, x], -1),
            np.stack([-z, y, -x, w], -1),
        ],
        axis=1,
    )


def bislerp(
    qa: NDArray[np.float64], qb: NDArray[np.float64], t: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(N, 3, 3) frames interpolated from qa (t = 0) to qb (t = 1), both (N, 3, 3) rotation
    matrices: slerp from qa to the axis-flipped copy of qb nearest to it (Bayer et al.)."""
    a = _quaternion(qa)
    options = _times_units(_quaternion(qb))
    dots = np.einsum("nj,nkj->nk", a, options)
    best = np.argmax(np.abs(dots), axis=1)
    b = options[np.arange(len(a)), best]
    dot = dots[np.arange(len(a)), best]
    b = np.where(dot[:, None] < 0, -b, b)
    dot = np.clip(np.abs(dot), -1.0, 1.0)
    theta = np.arccos(dot)
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    small = np.sin(theta) < 1e-8
    sin = np.where(small, 1.0, np.sin(theta))
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / sin)
    wb = np.where(small, t, np.sin(t * theta) / sin)
    q = wa[:, None] * a + wb[:, None] * b
    return _rotation(q / np.linalg.norm(q, axis=1, keepdims=True))


# ----------------------------------------------------------------------------- the rule


def _potentials(mesh: TetMesh) -> dict[str, NDArray[np.float64]]:
    """φ_epi, φ_lv, φ_rv (zeros without an RV) and ψ (absent without BASE faces)."""
    epi = mesh.label_nodes(SurfaceLabel.EPI)
    lv = mesh.label_nodes(SurfaceLabel.LV_ENDO, SurfaceLabel.ENDO)
    rv = mesh.label_nodes(SurfaceLabel.RV_ENDO)
    if not lv.any():
        lv, rv = rv, np.zeros_like(rv)
    name = mesh.source.get("file", mesh.source.get("kind", "mesh"))
    if not epi.any() or not lv.any():
        missing = " and ".join(
            n for n, ok in (("EPI", epi.any()), ("endocardial", lv.any())) if not ok
        )
        raise Mech2epError(
            f"fibres ({name}): the mesh has no {missing} faces; label its boundary (cell array "
            "'label': 1 EPI, 2 LV_ENDO, 3 RV_ENDO, 4 BASE) or let infer_labels find them"
        )
    lv &= ~epi
    rv &= ~(epi | lv)
    fixed = epi | lv | rv
    values = np.stack([epi, rv], axis=1).astype(np.float64)
    solved = laplace_dirichlet(mesh, fixed, values)
    phi_epi, phi_rv = np.clip(solved[:, 0], 0, 1), np.clip(solved[:, 1], 0, 1)
    out = {"epi": phi_epi, "rv": phi_rv, "lv": np.clip(1.0 - phi_epi - phi_rv, 0, 1)}
    base = mesh.base_nodes()
    if base.any():
        below = np.abs(mesh.nodes[:, 2] - mesh.nodes[base, 2].mean())
        fixed = base | (below >= below.max() - _APEX * element_size(mesh))
        out["psi"] = laplace_dirichlet(mesh, fixed, base.astype(np.float64))
    return out


def ldrb_fibres(
    mesh: TetMesh,
    alpha_endo: float = 60.0,
    alpha_epi: float = -60.0,
    beta_endo: float = 0.0,
    beta_epi: float = 0.0,
) -> Fibres:
    """Bayer et al.'s rule-based fibres at the nodes of a labelled mesh; helix angles α and
    sheet angles β in degrees (defaults: helix +60° at the endocardium, −60° at the
    epicardium, a 120° rotation); see the module docstring."""
    phi = _potentials(mesh)
    grad = {k: nodal_gradient(mesh, v) for k, v in phi.items()}
    n = mesh.n_nodes
    e_l = grad["psi"] if "psi" in grad else np.tile([0.0, 0.0, 1.0], (n, 1))
    a_endo, a_epi, b_endo, b_epi = np.radians([alpha_endo, alpha_epi, beta_endo, beta_epi])
    has_rv = bool(phi["rv"].any())
    depth = phi["rv"] / np.maximum(phi["lv"] + phi["rv"], 1e-12) if has_rv else np.zeros(n)
    alpha_s, beta_s = a_endo * (1 - 2 * depth), b_endo * (1 - 2 * depth)
    q_endo = _orient(_axis(e_l, -grad["lv"]), alpha_s, beta_s)
    if has_rv:
        q_rv = _orient(_axis(e_l, grad["rv"]), alpha_s, beta_s)
        q_endo = bislerp(q_endo, q_rv, depth)
    t = phi["epi"]
    q_epi = _orient(
        _axis(e_l, grad["epi"]), a_endo * (1 - t) + a_epi * t, b_endo * (1 - t) + b_epi * t
    )
    q = bislerp(q_endo, q_epi, t)
    fiber, sheet = q[:, :, 0], q[:, :, 2]
    return Fibres(fiber, sheet, np.cross(fiber, sheet), phi["epi"])

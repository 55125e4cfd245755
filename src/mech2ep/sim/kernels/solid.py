"""Warp kernels of the SPH solid (``mech2ep.sim.solid_warp``); float32, int32 indices.

Per-pair arrays carry the neighbour's volume already: ``g[k] = V_j B_iᵀ ∇_i W_ij``, read by
the stress kernel four pairs at a time (``index4``/``g4``, each row padded to a multiple of
four with zero-weight pairs of the particle with itself, so one matrix product takes four
pairs), with ``g_sum[i]`` = Σ_k g[k] over i's pairs, so that
F_i = I + Σ_k u_j ⊗ g_k − u_i ⊗ g_sum_i needs no difference per pair. The stress kernel writes
each particle's ``state`` = (P̃_i; v_i), the four rows the force kernels gather from every
neighbour (one per-neighbour array: Warp's CPU code pays for every array access).

Two ways to the forces, the same sums:

- by particle (``solid_velocity`` + ``solid_move``, the GPU's): every particle gathers over
  all its pairs, ``pair[k] = (V_j ∇_i W_ij, 2 V_j |W′_ij| / r_ij)`` (``gw_sum[i]`` = Σ_k of the
  first three); no two threads write the same place.
- by pair (``solid_pair_forces`` + ``solid_finish``, the CPU's): each pair i < j once,
  ``pair_up[k] = V_i V_j (∇_i W_ij, 2 |W′_ij| / r_ij)``; the pair's force q goes to i and −q to
  j (both terms are antisymmetric, Newton's third law), atomically: half the pair reads and
  arithmetic, and on one CPU core the atomics are plain adds.

The measured effect of each of these choices is in docs/benchmarks.md ("Mechanics sub-step")
and docs/decisions.md. Units: mm, ms, kPa.
"""

from mech2ep.sim._warp import warp

wp = warp()

#: Rows 0–2: P̃ = P Bᵀ (kPa); row 3: the velocity (mm/ms). Also four pairs' g_k as rows.
mat43 = wp.types.matrix(shape=(4, 3), dtype=wp.float32)
#: Four neighbours' displacements u_j as columns.
mat34 = wp.types.matrix(shape=(3, 4), dtype=wp.float32)


@wp.kernel
def solid_stress(
    offsets4: wp.array(dtype=wp.int32),
    index4: wp.array(dtype=wp.vec4i),
    g4: wp.array(dtype=mat43),
    g_sum: wp.array(dtype=wp.vec3),
    u: wp.array(dtype=wp.vec3),
    fiber: wp.array(dtype=wp.vec3),
    sheet: wp.array(dtype=wp.vec3),
    bt: wp.array(dtype=wp.mat33),
    tension: wp.array(dtype=wp.float32),
    params: wp.array(dtype=wp.float32),
    v: wp.array(dtype=wp.vec3),
    state: wp.array(dtype=mat43),
    jac: wp.array(dtype=wp.float32),
    inv1: wp.array(dtype=wp.float32),
    bounds: wp.array(dtype=wp.float32),
) -> None:
    """F_i = I + Σ_k u_j ⊗ g_k − u_i ⊗ g_sum_i (= I + Σ_k (u_j − u_i) ⊗ g_k);
    P̃_i = P(F_i) B_iᵀ (Holzapfel–Ogden + T_a F f₀⊗f₀); state_i = (P̃_i; v_i).

    ``params`` = (a, b, a_f, b_f, a_s, b_s, a_fs, b_fs, K). Writes det F to ``jac``, I₁ to
    ``inv1``, and reduces bounds[0] = min det F, bounds[1] = max I₁ (atomics; reset by the host).
    """
    i = wp.tid()
    f = wp.identity(n=3, dtype=wp.float32) - wp.outer(u[i], g_sum[i])
    k = offsets4[i]
    end = offsets4[i + 1]
    while k < end:  # four pairs: Σ u_j ⊗ g_k = [u_j]_(3×4) · [g_k]_(4×3)
        j = index4[k]
        u0 = u[j[0]]
        u1 = u[j[1]]
        u2 = u[j[2]]
        u3 = u[j[3]]
        columns = mat34(
            u0[0], u1[0], u2[0], u3[0], u0[1], u1[1], u2[1], u3[1], u0[2], u1[2], u2[2], u3[2]
        )  # fmt: skip
        f += columns * g4[k]
        k += 1
    det = wp.determinant(f)
    i1 = wp.ddot(f, f)
    jac[i] = det
    inv1[i] = i1
    wp.atomic_min(bounds, 0, det)
    wp.atomic_max(bounds, 1, i1)
    if not (det > 0.0):
        _store(state, i, wp.mat33(0.0), v[i])
        return
    f0 = fiber[i]
    s0 = sheet[i]
    ff = f * f0
    ss = f * s0
    i8 = wp.dot(ff, ss)
    e_f = wp.max(wp.dot(ff, ff) - 1.0, 0.0)  # I4f − 1; fibre and sheet terms act only in
    e_s = wp.max(wp.dot(ss, ss) - 1.0, 0.0)  # tension: ψ = a e exp(b e²) for e > 0, else 0
    # The library calls first, while few values are live, and without branches: each call
    # spills the live matrices, so calling them where the terms are formed costs more.
    x_iso = wp.exp(params[1] * (i1 - 3.0))
    x_f = wp.exp(params[3] * e_f * e_f)
    x_s = wp.exp(params[5] * e_s * e_s)
    x_fs = wp.exp(params[7] * i8 * i8)
    log_j = wp.log(det)
    psi_f = params[2] * e_f * x_f
    psi_s = params[4] * e_s * x_s
    psi_fs = params[6] * i8 * x_fs
    inv_t = wp.transpose(wp.inverse(f))
    p = params[0] * x_iso * f
    p += (params[8] * log_j - params[0]) * inv_t
    p += (2.0 * psi_f + tension[i]) * wp.outer(ff, f0)
    p += 2.0 * psi_s * wp.outer(ss, s0)
    p += psi_fs * (wp.outer(ff, s0) + wp.outer(ss, f0))
    _store(state, i, p * bt[i], v[i])


@wp.func
def _store(state: wp.array(dtype=mat43), i: int, q: wp.mat33, vi: wp.vec3) -> None:
    state[i] = mat43(
        q[0, 0], q[0, 1], q[0, 2], q[1, 0], q[1, 1], q[1, 2], q[2, 0], q[2, 1], q[2, 2],
        vi[0], vi[1], vi[2],
    )  # fmt: skip


@wp.func
def _stress_times(s: mat43, w: wp.vec4) -> wp.vec3:
    """P̃ (rows 0–2 of s) times the first three components of w."""
    return wp.vec3(
        s[0, 0] * w[0] + s[0, 1] * w[1] + s[0, 2] * w[2],
        s[1, 0] * w[0] + s[1, 1] * w[1] + s[1, 2] * w[2],
        s[2, 0] * w[0] + s[2, 1] * w[1] + s[2, 2] * w[2],
    )


@wp.func
def _stress_sum_times(s: mat43, t: mat43, w: wp.vec4) -> wp.vec3:
    """(P̃_s + P̃_t) times the first three components of w (one product instead of two)."""
    return wp.vec3(
        (s[0, 0] + t[0, 0]) * w[0] + (s[0, 1] + t[0, 1]) * w[1] + (s[0, 2] + t[0, 2]) * w[2],
        (s[1, 0] + t[1, 0]) * w[0] + (s[1, 1] + t[1, 1]) * w[1] + (s[1, 2] + t[1, 2]) * w[2],
        (s[2, 0] + t[2, 0]) * w[0] + (s[2, 1] + t[2, 1]) * w[1] + (s[2, 2] + t[2, 2]) * w[2],
    )


@wp.func
def _velocity(s: mat43) -> wp.vec3:
    return wp.vec3(s[3, 0], s[3, 1], s[3, 2])


@wp.func
def _new_velocity(
    i: int,
    vi: wp.vec3,
    force: wp.vec3,
    volume: wp.array(dtype=wp.float32),
    inv_mass: wp.array(dtype=wp.float32),
    damping: wp.array(dtype=wp.float32),
    free: wp.array(dtype=wp.float32),
    dt: float,
) -> wp.vec3:
    """v + dt f/m with the local dashpot c_i implicit, (v + dt f/m)/(1 + dt c_i V_i/m_i);
    0 where ``free`` is 0 (held particles)."""
    relax = 1.0 + dt * damping[i] * volume[i] * inv_mass[i]
    return (free[i] / relax) * (vi + (dt * inv_mass[i]) * force)


@wp.kernel
def solid_velocity(
    offsets: wp.array(dtype=wp.int32),
    index: wp.array(dtype=wp.int32),
    pair: wp.array(dtype=wp.vec4),
    gw_sum: wp.array(dtype=wp.vec3),
    state: wp.array(dtype=mat43),
    u: wp.array(dtype=wp.vec3),
    volume: wp.array(dtype=wp.float32),
    inv_mass: wp.array(dtype=wp.float32),
    spring: wp.array(dtype=wp.float32),
    damping: wp.array(dtype=wp.float32),
    external: wp.array(dtype=wp.vec3),
    free: wp.array(dtype=wp.float32),
    eta: float,
    dt: float,
    v_new: wp.array(dtype=wp.vec3),
) -> None:
    """v_new_i = v_i + dt f_i / m_i with f_i = V_i [Σ_k (P̃_i + P̃_j) gw_k
    + η Σ_k visc_k (v_j − v_i) − k_b,i u_i + b_i], the dashpot c_i implicit:
    v_new = (v + dt f/m)/(1 + dt c_i V_i/m_i); ``free`` is 0 on held particles."""
    i = wp.tid()
    si = state[i]
    vi = _velocity(si)
    g = gw_sum[i]
    elastic = _stress_times(si, wp.vec4(g[0], g[1], g[2], 0.0))  # the P̃_i half, factored out
    viscous = wp.vec3(0.0)
    k = offsets[i]
    end = offsets[i + 1]
    while k < end:
        sj = state[index[k]]
        w = pair[k]
        elastic += _stress_times(sj, w)
        viscous += w[3] * (_velocity(sj) - vi)
        k += 1
    force = volume[i] * (elastic + eta * viscous - spring[i] * u[i] + external[i])
    v_new[i] = _new_velocity(i, vi, force, volume, inv_mass, damping, free, dt)


@wp.kernel
def solid_move(
    u: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    v_new: wp.array(dtype=wp.vec3),
    dt: float,
) -> None:
    """v ← v_new; u ← u + dt v (symplectic Euler)."""
    i = wp.tid()
    vn = v_new[i]
    v[i] = vn
    u[i] = u[i] + dt * vn


@wp.kernel
def solid_pair_forces(
    offsets_up: wp.array(dtype=wp.int32),
    index_up: wp.array(dtype=wp.int32),
    pair_up: wp.array(dtype=wp.vec4),
    state: wp.array(dtype=mat43),
    eta: float,
    force: wp.array(dtype=wp.vec3),
) -> None:
    """force_i += q_ij and force_j −= q_ij over i's pairs with j > i, where
    q_ij = V_i V_j [(P̃_i + P̃_j) ∇_i W_ij + η 2 |W′_ij|/r_ij (v_j − v_i)]; ``force`` must be 0
    before (``solid_finish`` leaves it so)."""
    i = wp.tid()
    si = state[i]
    vi = _velocity(si)
    total = wp.vec3(0.0)
    k = offsets_up[i]
    end = offsets_up[i + 1]
    while k < end:
        j = index_up[k]
        sj = state[j]
        w = pair_up[k]
        q = _stress_sum_times(si, sj, w) + (eta * w[3]) * (_velocity(sj) - vi)
        total += q
        wp.atomic_sub(force, j, q)
        k += 1
    wp.atomic_add(force, i, total)


@wp.kernel
def solid_finish(
    force: wp.array(dtype=wp.vec3),
    volume: wp.array(dtype=wp.float32),
    inv_mass: wp.array(dtype=wp.float32),
    spring: wp.array(dtype=wp.float32),
    damping: wp.array(dtype=wp.float32),
    external: wp.array(dtype=wp.vec3),
    free: wp.array(dtype=wp.float32),
    dt: float,
    u: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
) -> None:
    """f_i = force_i + V_i (b_i − k_b,i u_i); v ← (v + dt f/m)/(1 + dt c_i V_i/m_i) (dashpot
    implicit; ``free`` is 0 on held particles); u ← u + dt v; force_i ← 0."""
    i = wp.tid()
    ui = u[i]
    f = force[i] + volume[i] * (external[i] - spring[i] * ui)
    force[i] = wp.vec3(0.0)
    vn = _new_velocity(i, v[i], f, volume, inv_mass, damping, free, dt)
    v[i] = vn
    u[i] = ui + dt * vn


@wp.kernel
def reset_bounds(bounds: wp.array(dtype=wp.float32)) -> None:
    """bounds = (+inf-like, −inf-like) before a reduction."""
    bounds[0] = 1.0e30
    bounds[1] = -1.0e30

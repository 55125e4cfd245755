"""Warp kernels of the SPH solid (``mech2ep.sim.solid_warp``); float32, int32 indices.

Per-pair arrays carry the neighbour's volume already: ``g[k] = V_j B_iᵀ ∇_i W_ij`` (read by
the stress kernel four pairs at a time: ``index4``/``g4``, each row padded to a multiple of
four with zero-weight pairs of the particle with itself — 12 % faster than pair by pair) and
``pair[k] = (V_j ∇_i W_ij, 2 V_j |W′_ij| / r_ij)`` (``gw_sum[i]`` = Σ_k of the first three
over i's pairs). The stress kernel writes each particle's ``state`` = (P̃_i; v_i), the four
rows the velocity kernel gathers from every neighbour, so the pair loop reads one per-pair and
one per-neighbour array (Warp's CPU code pays for every array access: 10 % faster than
separate P̃ and v arrays, benchmarks/solid_step.py). Units: mm, ms, kPa.
"""

from mech2ep.sim._warp import warp

wp = warp()

#: Rows 0–2: P̃ = P Bᵀ (kPa); row 3: the velocity (mm/ms). Also four pairs' g_k as rows.
mat43 = wp.types.matrix(shape=(4, 3), dtype=wp.float32)
#: Four displacement differences u_j − u_i as columns.
mat34 = wp.types.matrix(shape=(3, 4), dtype=wp.float32)


@wp.func
def _tension_only(e: float, a: float, b: float) -> float:
    """ψ = a e exp(b e²) for e > 0, else 0 (fibre and sheet terms act only in tension)."""
    if e > 0.0:
        return a * e * wp.exp(b * e * e)
    return 0.0


@wp.kernel
def solid_stress(
    offsets4: wp.array(dtype=wp.int32),
    index4: wp.array(dtype=wp.vec4i),
    g4: wp.array(dtype=mat43),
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
    """F_i = I + Σ_k (u_j − u_i) ⊗ g_k; P̃_i = P(F_i) B_iᵀ (Holzapfel–Ogden + T_a F f₀⊗f₀);
    state_i = (P̃_i; v_i).

    ``params`` = (a, b, a_f, b_f, a_s, b_s, a_fs, b_fs, K). Writes det F to ``jac``, I₁ to
    ``inv1``, and reduces bounds[0] = min det F, bounds[1] = max I₁ (atomics; reset by the host).
    """
    i = wp.tid()
    ui = u[i]
    f = wp.identity(n=3, dtype=wp.float32)
    k = offsets4[i]
    end = offsets4[i + 1]
    while k < end:  # four pairs: Σ (u_j − u_i) ⊗ g_k = [u_j − u_i]_(3×4) · [g_k]_(4×3)
        j = index4[k]
        d0 = u[j[0]] - ui
        d1 = u[j[1]] - ui
        d2 = u[j[2]] - ui
        d3 = u[j[3]] - ui
        differences = mat34(
            d0[0], d1[0], d2[0], d3[0], d0[1], d1[1], d2[1], d3[1], d0[2], d1[2], d2[2], d3[2]
        )  # fmt: skip
        f += differences * g4[k]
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
    psi_f = _tension_only(wp.dot(ff, ff) - 1.0, params[2], params[3])
    psi_s = _tension_only(wp.dot(ss, ss) - 1.0, params[4], params[5])
    psi_fs = params[6] * i8 * wp.exp(params[7] * i8 * i8)
    inv_t = wp.transpose(wp.inverse(f))
    p = params[0] * wp.exp(params[1] * (i1 - 3.0)) * f
    p += (params[8] * wp.log(det) - params[0]) * inv_t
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
def _velocity(s: mat43) -> wp.vec3:
    return wp.vec3(s[3, 0], s[3, 1], s[3, 2])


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
    relax = 1.0 + dt * damping[i] * volume[i] * inv_mass[i]  # local dashpots, implicit
    v_new[i] = (free[i] / relax) * (vi + (dt * inv_mass[i]) * force)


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
def reset_bounds(bounds: wp.array(dtype=wp.float32)) -> None:
    """bounds = (+inf-like, −inf-like) before a reduction."""
    bounds[0] = 1.0e30
    bounds[1] = -1.0e30

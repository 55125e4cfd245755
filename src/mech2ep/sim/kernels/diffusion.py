"""Warp kernel of the diffusion operator: L u = Σ_j w_ij (u_j − u_i) over CSR pairs."""

from mech2ep.sim._warp import warp

wp = warp()


@wp.kernel
def diffuse(
    offsets: wp.array(dtype=wp.int32),
    index: wp.array(dtype=wp.int32),
    weights: wp.array(dtype=wp.float32),
    u: wp.array(dtype=wp.float32),
    out: wp.array(dtype=wp.float32),
) -> None:
    """out[i] = Σ_k weights[k] (u[index[k]] − u[i]) for k in offsets[i]:offsets[i+1]."""
    i = wp.tid()
    ui = u[i]
    total = wp.float32(0.0)
    # A while loop, not range(): Warp's CPU code for range() supports any step sign, which
    # costs instructions on every pair (docs/benchmarks.md); same summation order.
    k = offsets[i]
    end = offsets[i + 1]
    while k < end:
        total += weights[k] * (u[index[k]] - ui)
        k += 1
    out[i] = total

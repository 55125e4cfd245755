"""Warp kernels of the EP time loop (``mech2ep.sim.ep_warp``): the Heun combination of the
diffusion step, the scar reset and the device-side check that excitation has ceased.

All arrays are float32 (int32 indices) on one device; times in ms, rates per ms.
"""

from mech2ep.sim._warp import warp

wp = warp()


@wp.kernel
def heun_predict(
    u: wp.array(dtype=wp.float32),
    rate: wp.array(dtype=wp.float32),
    dt: float,
    first: wp.array(dtype=wp.float32),
) -> None:
    """Heun predictor: first[i] = u[i] + dt · rate[i], with rate = L u (per ms), dt in ms."""
    i = wp.tid()
    first[i] = u[i] + dt * rate[i]


@wp.kernel
def heun_correct(
    u: wp.array(dtype=wp.float32),
    first: wp.array(dtype=wp.float32),
    rate: wp.array(dtype=wp.float32),
    dt: float,
) -> None:
    """Heun corrector, in place: u[i] ← ½ (u[i] + (first[i] + dt · rate[i])), rate = L first.

    The same operation order as the NumPy reference ``EPSimulation._diffuse``.
    """
    i = wp.tid()
    u[i] = 0.5 * (u[i] + (first[i] + dt * rate[i]))


@wp.kernel
def reset_particles(
    state: wp.array2d(dtype=wp.float32),
    particles: wp.array(dtype=wp.int32),
    rest: wp.array(dtype=wp.float32),
) -> None:
    """state[r, particles[k]] = rest[r] for every state row r; launch with dim (n_states, K)."""
    r, k = wp.tid()
    state[r, particles[k]] = rest[r]


@wp.kernel
def flag_excited(
    u: wp.array(dtype=wp.float32),
    u_rest: float,
    inv_range: float,
    threshold: float,
    flags: wp.array(dtype=wp.int32),
    slot: int,
) -> None:
    """flags[slot] = 1 if any particle's normalised voltage (u − u_rest)·inv_range is not
    below ``threshold`` (NaN counts as excited, as ``v.max() < threshold`` fails for NaN).

    Every writer stores the same value, so the unsynchronised writes are benign.
    """
    i = wp.tid()
    if not ((u[i] - u_rest) * inv_range < threshold):
        flags[slot] = 1

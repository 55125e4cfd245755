"""The coupled loop: the mechanics advance with the electrophysiology, one EP step at a time.

The EP loop calls :class:`MechanicsObserver` at every step with the normalised voltage
(forward coupling only, as in the paper: the voltage drives T_a, nothing flows back). Over
each EP step of dt ms the solid updates T_a with the voltage at the step's end held fixed
(the exact exponential step of :mod:`mech2ep.sim.active`), then takes as many whole steps
of its stable step as fit and carries the remainder into the next EP step. (SPHinXsys instead
shrinks the steps to cover each EP step exactly, which rounds the count up at every EP step.)
:meth:`MechanicsObserver.positions` integrates the remainder before the state is read, so
frames are at exactly the EP time. A restart of the EP run (t back to 0) resets the
solid to rest.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.geometry.labels import Region
from mech2ep.sim.solid import MechanicsFailure, SolidConfig, SPHSolid

if TYPE_CHECKING:
    from mech2ep.geometry.heart import Heart


def heart_solid(
    heart: Heart,
    config: SolidConfig,
    scar: NDArray[np.bool_] | None = None,
    device: str = "numpy",
    by_pair: bool | None = None,
) -> SPHSolid:
    """The SPH solid of a heart: the base layer held by springs, scar passive.

    ``device``: "numpy" (float64 SciPy reference) or a Warp device ("cpu", "cuda", …);
    ``by_pair``: the Warp solid's force sum (see :class:`~mech2ep.sim.solid_warp.WarpSolid`).
    """
    base = heart.region == Region.BASE
    contractile = None if scar is None else ~np.asarray(scar, bool)
    args = (heart.positions, heart.volume, heart.fiber, heart.sheet, heart.dp, config)
    if device == "numpy":
        return SPHSolid(*args, base=base, contractile=contractile)
    from mech2ep.sim.solid_warp import WarpSolid

    return WarpSolid(*args, base=base, contractile=contractile, device=device, by_pair=by_pair)


class MechanicsObserver:
    """EP observer that advances a solid with the voltage at every EP step.

    Attributes
    ----------
    solid : the solid it drives
    substeps : mechanics sub-steps of the current attempt
    wall_s : wall time spent in the mechanics, s (all attempts)
    """

    every_step = True

    def __init__(self, solid: SPHSolid) -> None:
        self.solid = solid
        self.t = 0.0
        self.substeps = 0
        self.wall_s = 0.0

    def __call__(self, t: float, v: NDArray[np.float64]) -> None:
        started = time.perf_counter()
        if t == 0.0:
            self.solid.reset()
            self.substeps = 0
        elif t > self.t:
            try:
                self.substeps += self.solid.advance(t - self.t, v, carry=True)
            except MechanicsFailure as exc:
                raise MechanicsFailure(f"t = {t:.1f} ms: {exc}") from None
        self.t = t
        self.wall_s += time.perf_counter() - started

    def positions(self) -> NDArray[np.float64]:
        """Current positions (N, 3) mm at the EP clock: the solid first integrates the part of
        the last EP step it carried (less than one mechanics step)."""
        started = time.perf_counter()
        try:
            self.substeps += self.solid.catch_up()
        except MechanicsFailure as exc:
            raise MechanicsFailure(f"t = {self.t:.1f} ms: {exc}") from None
        positions = self.solid.positions
        self.wall_s += time.perf_counter() - started
        return positions

    def summary(self) -> dict[str, Any]:
        """Step counts and timing for the store's attributes."""
        return {
            "mechanics_dt_ms": self.solid.dt,
            "bulk_modulus_kpa": self.solid.bulk,
            "mechanics_substeps": self.substeps,
            "mechanics_wall_s": round(self.wall_s, 3),
        }

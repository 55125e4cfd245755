"""The solid of a heart: which particles are held, which contract.

The coupled loop (:mod:`mech2ep.sim.coupled`) advances it with the voltage at every EP step:
T_a is updated with the voltage at the step's end held fixed (the exact exponential step of
:mod:`mech2ep.sim.active`), then the solid takes as many whole steps of its stable step as fit
and carries the remainder into the next EP step; at a frame it integrates the remainder, so
frames are at exactly the EP time. (SPHinXsys instead shrinks the steps to cover each EP step
exactly, which rounds the count up at every EP step.)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mech2ep.geometry.labels import Region
from mech2ep.sim.solid import SolidConfig, SolidStepping, SPHSolid

if TYPE_CHECKING:
    from mech2ep.geometry.heart import Heart


def heart_solid(
    heart: Heart,
    config: SolidConfig,
    scar: NDArray[np.bool_] | None = None,
    device: str = "numpy",
    by_pair: bool | None = None,
) -> SolidStepping:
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

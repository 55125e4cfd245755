"""The solid of a heart: which particles are held, which contract.

The coupled loop (:mod:`mech2ep.sim.loop`) advances it with the voltage at every EP step:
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
from mech2ep.sim.solid_warp import WarpSolid

if TYPE_CHECKING:
    from mech2ep.geometry.heart import Heart


#: Without a labelled base, the particles within this many spacings of the wider end of the
#: long axis are held (as the base layer of a generated heart: 1.5 dp, ``BASE_DEPTH``).
HELD_DEPTH_DP = 1.5
#: The ends compared for width: the particles within this fraction of the heart's length.
END_FRACTION = 0.1


def held_particles(heart: Heart) -> tuple[NDArray[np.bool_], str]:
    """Particles held by the base springs, and how they were chosen.

    The labelled base layer (``Region.BASE``) of a generated heart or a labelled surface;
    without one (a user's unlabelled surface) the layer within ``HELD_DEPTH_DP`` · dp of the
    end of ``heart.long_axis`` that holds more particles (the base is wider than the apex).
    Without any held particle the solid would float free, and its unsupported rim crumples.
    """
    base = heart.region == Region.BASE
    if base.any():
        return base, "base layer"
    s = heart.positions @ (heart.long_axis / np.linalg.norm(heart.long_axis))
    lo, hi = float(s.min()), float(s.max())
    band = END_FRACTION * (hi - lo)
    upper = int(np.sum(s >= hi - band)) >= int(np.sum(s <= lo + band))
    depth = HELD_DEPTH_DP * heart.dp
    held = s >= hi - depth if upper else s <= lo + depth
    return held, f"the wider end of the long axis ({'+' if upper else '-'}), no base labelled"


def heart_solid(
    heart: Heart,
    config: SolidConfig,
    scar: NDArray[np.bool_] | None = None,
    device: str = "numpy",
    by_pair: bool | None = None,
) -> SolidStepping:
    """The SPH solid of a heart: the base layer (:func:`held_particles`) held by springs, scar
    passive.

    ``device``: "numpy" (float64 SciPy reference) or a Warp device ("cpu", "cuda", …);
    ``by_pair``: the Warp solid's force sum (see :class:`~mech2ep.sim.solid_warp.WarpSolid`).
    """
    base, _ = held_particles(heart)
    contractile = None if scar is None else ~np.asarray(scar, bool)
    args = (heart.positions, heart.volume, heart.fiber, heart.sheet, heart.dp, config)
    if device == "numpy":
        return SPHSolid(*args, base=base, contractile=contractile)
    return WarpSolid(*args, base=base, contractile=contractile, device=device, by_pair=by_pair)

"""Warp type names for the ionic kernels' signatures: the real Warp types at run time, ``Any``
to the type checker (which cannot read ``wp.array(dtype=...)`` annotations).

Importing this module initialises Warp, which is slow beside NumPy (docs/ionic.md), so the model
files import it only inside the cached functions that build their kernels.
"""

from typing import TYPE_CHECKING, Any, TypeAlias

from mech2ep.sim._warp import warp

wp = warp()

if TYPE_CHECKING:
    Float: TypeAlias = Any
    Array1: TypeAlias = Any
    Array2: TypeAlias = Any
else:
    Float = wp.float32
    Array1 = wp.array(dtype=wp.float32)  # (n,) per-cell input
    Array2 = wp.array2d(dtype=wp.float32)  # (n_states, n) state

__all__ = ["Array1", "Array2", "Float", "wp"]

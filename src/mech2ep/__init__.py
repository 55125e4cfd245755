"""mech2ep: three-dimensional electrical waves in the heart from its motion.

The pipeline runs one way: ``geometry`` (random bi-ventricular hearts with fibres) →
``sim`` (forward electromechanics) → ``data`` (simulation stores, datasets) → ``nn``
(sparse ResUNet) → ``analysis`` (metrics, maps, renders). Units everywhere: mm, ms, kPa,
mm²/ms, degrees.
"""

from importlib.metadata import PackageNotFoundError, version

from mech2ep.errors import Mech2epError

try:
    __version__ = version("mech2ep")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = ["Mech2epError", "__version__"]

"""Colours of the lit surface pictures: the voltage's and the |difference|'s maps and bars."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Final

import numpy as np

__all__ = [
    "CLIM",
    "DIFFERENCE_CMAP",
    "DIFFERENCE_SCALE",
    "VOLTAGE_CMAP",
    "VOLTAGE_SCALE",
    "ColourScale",
    "colormap",
    "scale_of",
]


#: Voltage colours: matplotlib's perceptually uniform "inferno" from dark purple (rest, 0)
#: through red to bright yellow (plateau, 1); its black end is left out so that the lit shape
#: of resting tissue still shows.
VOLTAGE_CMAP: Final = ("inferno", 0.12, 0.93)
#: |difference| colours: "Reds" from pale (0) to dark red (1), unlike the voltage's.
DIFFERENCE_CMAP: Final = ("Reds", 0.12, 1.0)
#: Colour range of both, normalised voltage.
CLIM: Final = (0.0, 1.0)


@dataclass(frozen=True)
class ColourScale:
    """How a panel's values become colours, and the colour bar below the grid that says so.

    Attributes
    ----------
    label : title of the colour bar (with units)
    cmap : (matplotlib colour map, low end, high end) of the part of it used
    clim : (low, high) values drawn in the map's two ends (in the values' units)
    ticks : the bar's ticks; None: matplotlib's choice
    """

    label: str
    cmap: tuple[str, float, float]
    clim: tuple[float, float] = CLIM
    ticks: tuple[float, ...] | None = (0.0, 0.25, 0.5, 0.75, 1.0)


#: The voltage's and the |difference|'s colours and bars, both 0..1 (normalised).
VOLTAGE_SCALE: Final = ColourScale("voltage (normalised): rest 0 … plateau 1", VOLTAGE_CMAP)
DIFFERENCE_SCALE: Final = ColourScale("|predicted − true| (normalised)", DIFFERENCE_CMAP)


def colormap(spec: tuple[str, float, float]) -> Any:
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap

    name, low, high = spec
    return ListedColormap(colormaps[name](np.linspace(low, high, 256)), name=f"{name}_cut")


def scale_of(kind: str) -> ColourScale:
    """The colours of a column kind ("truth", "prediction" or "difference")."""
    return DIFFERENCE_SCALE if kind == "difference" else VOLTAGE_SCALE

"""Integer codes for surface labels, particle surface flags and myocardial regions.

The region codes are those of the simulation store (docs/architecture.md): 0 LV free wall,
1 RV free wall, 2 septum, 3 base, 255 unknown.
"""

from enum import IntEnum, IntFlag


class SurfaceLabel(IntEnum):
    """Label of a surface triangle (cell array ``label`` in ``heart.vtp``)."""

    UNKNOWN = 0
    EPI = 1  #: epicardium, or the outer surface of a user's shape
    LV_ENDO = 2  #: left-ventricular endocardium
    RV_ENDO = 3  #: right-ventricular endocardium
    BASE = 4  #: the truncation plane at the base
    ENDO = 5  #: an endocardium whose ventricle is not known (a user's nested surface)


class SurfaceFlag(IntFlag):
    """Which labelled surfaces a particle touches (point array ``surface`` in ``heart.vtu``).

    A particle touches a surface when one of its six lattice neighbours lies outside the
    tissue across that surface.
    """

    NONE = 0
    EPI = 1
    LV_ENDO = 2
    RV_ENDO = 4
    BASE = 8
    ENDO = 16


class Region(IntEnum):
    """Myocardial region of a particle (point array ``region``)."""

    LV_FREE_WALL = 0
    RV_FREE_WALL = 1
    SEPTUM = 2
    BASE = 3
    UNKNOWN = 255


LABEL_TO_FLAG: dict[SurfaceLabel, SurfaceFlag] = {
    SurfaceLabel.UNKNOWN: SurfaceFlag.NONE,
    SurfaceLabel.EPI: SurfaceFlag.EPI,
    SurfaceLabel.LV_ENDO: SurfaceFlag.LV_ENDO,
    SurfaceLabel.RV_ENDO: SurfaceFlag.RV_ENDO,
    SurfaceLabel.BASE: SurfaceFlag.BASE,
    SurfaceLabel.ENDO: SurfaceFlag.ENDO,
}

ENDO_FLAGS = SurfaceFlag.LV_ENDO | SurfaceFlag.RV_ENDO | SurfaceFlag.ENDO

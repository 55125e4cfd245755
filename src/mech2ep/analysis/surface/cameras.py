"""The three views of a panel and their perspective cameras, fitted to the frames drawn.

From −y and from +y (together both ventricles, the LV at −x and the RV at +x in the
templates), and the half y ≥ y₀ seen from −y with the long-axis cut (:mod:`.cut`); the
long axis (z, base up) upright, the cameras slightly above the horizontal.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

__all__ = ["ELEVATION_DEG", "MARGIN", "VIEWS", "VIEW_ANGLE_DEG", "Cameras"]


#: Camera elevation above the horizontal towards the base, degrees: the views look slightly
#: down into the ventricles' openings.
ELEVATION_DEG: Final = 15.0
#: (label, azimuthal direction from the heart to the camera, cut) of the three views.
VIEWS: Final = (
    ("from −y", (0.0, -1.0), False),
    ("from +y", (0.0, 1.0), False),
    ("cut y = y₀, from −y", (0.0, -1.0), True),
)
#: Vertical view angle of the perspective camera, degrees.
VIEW_ANGLE_DEG: Final = 25.0
#: Empty space around the heart, as a factor on its half extent.
MARGIN: Final = 1.06


class Cameras:
    """Perspective cameras of the three views, fitted once to every frame drawn."""

    def __init__(self, frames: Sequence[NDArray[np.float32]], aspect: float) -> None:
        points = np.concatenate([np.asarray(x, dtype=np.float64) for x in frames])
        self.lo, self.hi = points.min(axis=0), points.max(axis=0)
        self.centre = 0.5 * (self.lo + self.hi)
        self.aspect = aspect
        self.extent = float(np.linalg.norm(self.hi - self.lo))

    def set(self, plotter: Any, azimuth: tuple[float, float]) -> None:
        """Point the active renderer's camera from the given horizontal direction."""
        elevation = np.radians(ELEVATION_DEG)
        horizontal = np.array([azimuth[0], azimuth[1], 0.0])
        horizontal /= np.linalg.norm(horizontal)
        back = np.cos(elevation) * horizontal + np.array([0.0, 0.0, np.sin(elevation)])
        up = np.array([0.0, 0.0, 1.0]) - np.sin(elevation) * back
        up /= np.linalg.norm(up)
        right = np.cross(up, back)
        corners = np.array(
            [
                [a, b, c]
                for a in (self.lo[0], self.hi[0])
                for b in (self.lo[1], self.hi[1])
                for c in (self.lo[2], self.hi[2])
            ]
        )
        offset = corners - self.centre
        half_v = float(np.abs(offset @ up).max())
        half_u = float(np.abs(offset @ right).max())
        depth = float(np.abs(offset @ back).max())
        tan = np.tan(np.radians(0.5 * VIEW_ANGLE_DEG))
        distance = MARGIN * max(half_v, half_u / self.aspect) / tan + depth
        camera = plotter.camera
        camera.parallel_projection = False
        camera.view_angle = VIEW_ANGLE_DEG
        camera.focal_point = tuple(self.centre)
        camera.position = tuple(self.centre + distance * back)
        camera.up = tuple(up)
        plotter.renderer.reset_camera_clipping_range()

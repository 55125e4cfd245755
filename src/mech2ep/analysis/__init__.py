"""Analysis and figures of hearts and simulations: off-screen renders and videos.

Fibres by helix angle (:func:`render_fibres`); simulation frames by voltage with motion
arrows (:func:`render_frame`, :func:`write_video`).
"""

from mech2ep.analysis.frames import render_frame, write_video
from mech2ep.analysis.render import render_fibres

__all__ = ["render_fibres", "render_frame", "write_video"]

"""Analysis and figures of hearts, simulations, datasets and predictions.

Fibres by helix angle (:func:`render_fibres`); simulation frames by voltage with motion
arrows (:func:`render_frame`, :func:`write_video`); the deformed heart as a lit surface coloured
by true and predicted voltage, from two sides and cut along the long axis
(:mod:`~mech2ep.analysis.heart_render`, on the particles' tetrahedral mesh of
:mod:`~mech2ep.analysis.particle_mesh`), all in the off-screen VTK scene of
:mod:`~mech2ep.analysis.scene`. Matplotlib figures: a dataset's parameter histograms
(:mod:`~mech2ep.analysis.dataset_figure`), training samples
(:mod:`~mech2ep.analysis.samples_figure`) and predicted against true voltage
(:mod:`~mech2ep.analysis.prediction`).
"""

from mech2ep.analysis.frames import render_frame, write_video
from mech2ep.analysis.render import render_fibres

__all__ = ["render_fibres", "render_frame", "write_video"]

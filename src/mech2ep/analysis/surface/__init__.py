"""Lit surface pictures and videos of the deforming heart, one job per module.

=============  ===============================================================================
module         job
=============  ===============================================================================
``colours``    colour maps and bars of the voltage and the |difference| (:class:`ColourScale`)
``cameras``    the three views and their perspective cameras, fitted to the frames drawn
``cut``        the long-axis cut y = y₀ in reference coordinates
``panels``     VTK panels: one field of one frame in the three views; a grid of them rendered
``layout``     the matplotlib figure around rendered views: captions, titles, bars, MAE curve
``grid``       frames × (truth | prediction | |difference|) to a PNG; the comparison picture
``stores``     adapters of a simulation store: its mesh, surface arrows, one frame's picture
``video``      H.264 MP4s: a store's voltage, truth beside prediction
=============  ===============================================================================

The public names are gathered in :mod:`mech2ep.analysis.heart_render`, where callers import
them.
"""

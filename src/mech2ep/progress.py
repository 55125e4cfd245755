"""How the library reports progress: through a callback the caller passes, or not at all.

The library never prints and draws no progress bars; a long-running function takes
``progress: Progress | None = None`` and calls it as it goes. The command line
(:mod:`mech2ep.cli`) passes callbacks that draw bars. Functions whose progress is not a count
say so in their own alias (:data:`mech2ep.nn.training.TrainProgress`,
:data:`mech2ep.data.build.BuildProgress`, :data:`mech2ep.data.simulation.Progress` in ms).
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["Progress"]

#: ``progress(done, total)``: ``done`` of ``total`` units (frames, windows, files) finished;
#: called after each unit, and by some functions with ``done = 0`` before the first.
Progress = Callable[[int, int], None]

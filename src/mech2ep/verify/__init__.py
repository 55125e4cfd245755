"""The verification cases users run to trust the solvers (``mech2ep verify ep|mechanics``).

Each suite returns a typed report (:class:`EPReport`, :class:`MechanicsReport`): the case
results, the checks judged against stated tolerances, and ``as_dict()``/``to_json()`` for the
documented JSON. The solvers never import this package; it imports them.

- :mod:`mech2ep.verify.ep`: single cell, planar conduction velocity against a 1-D cable and
  the analytic front speed, tissue statistics, sustained reentry;
- :mod:`mech2ep.verify.mechanics`: patch test, closed forms, cantilever against beam theory,
  active bar, a heart's beat;
- :mod:`mech2ep.verify.results`: the result records and the generic view a printer walks
  (:class:`Check`, :class:`Table`, :class:`Section`).
"""

from mech2ep.verify.ep import verify_ep
from mech2ep.verify.mechanics import verify_mechanics
from mech2ep.verify.results import (
    Check,
    EPReport,
    EPTolerances,
    MechanicsReport,
    MechanicsTolerances,
    Report,
    Section,
    Table,
)

__all__ = [
    "Check",
    "EPReport",
    "EPTolerances",
    "MechanicsReport",
    "MechanicsTolerances",
    "Report",
    "Section",
    "Table",
    "verify_ep",
    "verify_mechanics",
]

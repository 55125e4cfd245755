"""Analysis and figures of hearts and simulations: off-screen renders of fibres by helix angle."""

from mech2ep.analysis.render import render_fibres

__all__ = ["render_fibres"]

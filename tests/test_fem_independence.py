"""The FEM simulator shares no numerics with the SPH one (issue 32.1).

Read from the import graph of the source (tests/test_import_graph.py parses every module and
counts imports at module level, inside functions and under TYPE_CHECKING): no module of
``mech2ep.fem`` reaches ``mech2ep.sim`` or the SPH geometry, directly or through another
mech2ep module, so an error in one simulator cannot hide in both. What ``fem`` may use is
listed: the simulator-neutral boundary (errors, configuration base, registry, scenario,
store schema) and the label enum.
"""

from __future__ import annotations

from test_import_graph import import_graph

#: mech2ep modules that fem may import (none of them imports sim): not numerics.
ALLOWED_OUTSIDE = {
    "mech2ep",
    "mech2ep.errors",
    "mech2ep.config",
    "mech2ep.registry",
    "mech2ep.activation",
    "mech2ep.data.scenario",
    "mech2ep.data.simulator",
    "mech2ep.geometry.labels",
}


def _reach(graph: dict[str, set[str]], start: set[str]) -> set[str]:
    """Every module reachable from ``start`` along imports."""
    seen, frontier = set(start), list(start)
    while frontier:
        for nxt in graph.get(frontier.pop(), set()):
            if nxt not in seen:
                seen.add(nxt)
                frontier.append(nxt)
    return seen


def test_fem_reaches_nothing_of_sim() -> None:
    graph = import_graph()
    fem = {m for m in graph if m == "mech2ep.fem" or m.startswith("mech2ep.fem.")}
    assert {"mech2ep.fem.ep", "mech2ep.fem.mechanics", "mech2ep.fem.mesh"} <= fem
    reached = _reach(graph, fem)
    numerics = sorted(m for m in reached if m.startswith(("mech2ep.sim", "mech2ep.geometry.")))
    assert numerics == ["mech2ep.geometry.labels"], numerics
    direct = set().union(*(graph[m] for m in fem)) - fem
    assert direct <= ALLOWED_OUTSIDE, sorted(direct - ALLOWED_OUTSIDE)


def test_the_check_would_see_an_import_of_sim() -> None:
    """The reach finder follows chains, so an indirect import of sim is caught too."""
    graph = {"mech2ep.fem.ep": {"mech2ep.helper"}, "mech2ep.helper": {"mech2ep.sim.ionic"}}
    assert "mech2ep.sim.ionic" in _reach(graph, {"mech2ep.fem.ep"})


def test_importing_fem_loads_no_sim_module() -> None:
    """At run time too (the package parents included): importing every fem module, and
    building a FEM configuration, loads no module of ``mech2ep.sim``."""
    import subprocess
    import sys

    code = (
        "import sys, pkgutil, importlib, mech2ep.fem as f\n"
        "for m in pkgutil.iter_modules(f.__path__):\n"
        "    importlib.import_module('mech2ep.fem.' + m.name)\n"
        "from mech2ep.data.simulator import get_simulator\n"
        "from mech2ep.data.scenario import Scenario\n"
        "get_simulator('fem').configure(Scenario(dp=6.0))\n"
        "print(sorted(m for m in sys.modules if m.startswith('mech2ep.sim')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout

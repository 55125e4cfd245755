"""No import circle in ``src/mech2ep`` (issue 31.3): modules form a layered graph.

Every module is parsed with :mod:`ast` (nothing is imported), and every import of a mech2ep
module becomes an edge: module-level imports, imports inside functions (which only hide a
circle until the function runs) and those under ``if TYPE_CHECKING:`` (a circle of types is
still a circle of knowledge). ``from mech2ep.a import b`` is an edge to the module
``mech2ep.a.b`` where that is a module, else to ``mech2ep.a``. A package is not counted as
importing its parent (Python imports parents first, and they are finished by then).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "mech2ep"


def _modules() -> dict[str, Path]:
    """Every module of the package by dotted name (a package by its ``__init__``)."""
    found = {}
    for path in sorted((SRC / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def _imported(module: str, node: ast.Import | ast.ImportFrom, is_package: bool) -> Iterator[str]:
    """The dotted names an import statement asks for (a ``from`` import: each ``base.name``
    and the base)."""
    if isinstance(node, ast.Import):
        yield from (alias.name for alias in node.names)
        return
    base = node.module or ""
    if node.level:
        parent = module.split(".")
        parent = parent if is_package else parent[:-1]
        parent = parent[: len(parent) - (node.level - 1)]
        base = ".".join(parent + ([base] if base else []))
    yield from (f"{base}.{alias.name}" for alias in node.names)
    yield base


def import_graph() -> dict[str, set[str]]:
    """``{module: the mech2ep modules it imports anywhere in its text}``."""
    modules = _modules()
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            wanted = list(_imported(name, node, is_package))
            hits = [w for w in wanted if w in modules]
            if isinstance(node, ast.ImportFrom):  # base.name where a module, else the base
                submodules = [w for w in hits if w != wanted[-1]]
                hits = submodules or hits
                if submodules and wanted[-1] in modules:
                    names = {alias.name for alias in node.names}
                    if len(submodules) < len(names):  # some names are the base's attributes
                        hits.append(wanted[-1])
            graph[name].update(h for h in hits if h != name and not name.startswith(h + "."))
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def _a_path(graph: dict[str, set[str]], component: list[str]) -> list[str]:
    """One circle through a component: from its first module back to it (breadth first)."""
    members, start = set(component), component[0]
    paths = {start: [start]}
    frontier = [start]
    while frontier:
        node = frontier.pop(0)
        for nxt in sorted(graph[node] & members):
            if nxt == start:
                return [*paths[node], start]
            if nxt not in paths:
                paths[nxt] = [*paths[node], nxt]
                frontier.append(nxt)
    return component  # pragma: no cover


def describe(graph: dict[str, set[str]]) -> list[str]:
    """Each circle of modules, as one circle through it and the imports inside it."""
    lines = []
    for component in cycles(graph):
        members = set(component)
        lines.append(" → ".join(_a_path(graph, component)))
        lines += [f"    {m} imports {', '.join(sorted(graph[m] & members))}" for m in component]
    return lines


def test_the_cycle_finder_finds_circles() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": {"e"}}
    assert cycles(graph) == [["a", "b", "c"]]
    assert describe(graph)[0] == "a → b → c → a"
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_the_graph_sees_function_level_imports() -> None:
    """The parser finds what the package imports, at module level and inside functions."""
    graph = import_graph()
    assert "mech2ep.sim.ep_config" in graph["mech2ep.sim.config"]  # module level
    assert "mech2ep.sim.kernels.ep" in graph["mech2ep.sim.ep_warp"]  # in a function


def test_there_is_no_import_circle() -> None:
    circles = describe(import_graph())
    assert not circles, "import circles:\n" + "\n".join(circles)

"""The package's shape: no import cycles (imports inside functions count), few top-level modules.

The layers themselves are checked by import-linter's contracts in ``pyproject.toml``
(``lint-imports``, run by ``make test``); this test finds cycles inside a layer, which a layers
contract cannot see.
"""

from __future__ import annotations

from pathlib import Path

import grimp

import hrc_asp

MAX_TOP_LEVEL_MODULES = 6


def import_graph() -> dict[str, set[str]]:
    """Direct imports between the package's modules; a package's imports of its own
    descendants (an ``__init__`` re-exporting its children) are left out."""
    graph = grimp.build_graph("hrc_asp")  # every import statement, inside functions too
    return {module: {target for target in graph.find_modules_directly_imported_by(module)
                     if not target.startswith(module + ".")}
            for module in graph.modules}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_cycle_finder_sees_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    assert cycles(import_graph()) == []


def test_few_modules_directly_in_the_package():
    root = Path(hrc_asp.__file__).parent
    top = sorted(p.name for p in root.glob("*.py") if p.name != "__init__.py")
    assert len(top) <= MAX_TOP_LEVEL_MODULES, top

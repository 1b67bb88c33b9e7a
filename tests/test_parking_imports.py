"""The parking package's imports: each module's at its top, no import cycle, any module importable first.

An import deferred into a function (or a ``TYPE_CHECKING`` block) hides a cycle instead of removing it; with
every ``parking`` import at module level and the graph of those imports acyclic, any import order works.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "parking"
CYCLE_PRONE = ("parking.config", "parking.layouts", "parking.render", "parking.env")


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _parking_imports(node: ast.AST) -> list[str]:
    """The modules of this package an import statement names (``from parking.x import y`` also names
    ``parking.x.y`` where that is a module)."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
        names = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
    else:
        return []
    return [n for n in names if n in MODULES]


def _top_level_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for name, path in MODULES.items():
        body = ast.parse(path.read_text()).body
        graph[name] = {m for stmt in body for m in _parking_imports(stmt) if m != name}
    return graph


def test_every_parking_import_sits_at_its_modules_top() -> None:
    deferred = []
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text())
        top = set(map(id, tree.body))
        deferred += [f"{name}:{node.lineno} imports {', '.join(_parking_imports(node))}"
                     for node in ast.walk(tree) if _parking_imports(node) and id(node) not in top]
    assert deferred == []


def test_the_module_level_imports_of_the_package_form_no_cycle() -> None:
    graph = _top_level_graph()
    done: set[str] = set()

    def cycle_from(name: str, path: list[str]) -> list[str] | None:
        if name in path:
            return [*path[path.index(name):], name]
        if name in done:
            return None
        for dep in sorted(graph.get(name, ())):
            found = cycle_from(dep, [*path, name])
            if found:
                return found
        done.add(name)
        return None

    assert [c for c in (cycle_from(m, []) for m in graph) if c] == []


@pytest.mark.parametrize("first", CYCLE_PRONE)
def test_each_module_imports_first_in_a_fresh_interpreter(first: str) -> None:
    rest = [m for m in CYCLE_PRONE if m != first]
    code = "; ".join(f"import {m}" for m in (first, *reversed(rest)))
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=PACKAGE.parent)
    assert run.returncode == 0, run.stderr

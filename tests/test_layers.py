"""The package's import graph: no circles, nothing below the CLI imports it, no stage imports another."""

from __future__ import annotations

import ast
from pathlib import Path

import graspforge

PACKAGE = Path(graspforge.__file__).parent


def import_graph() -> dict[str, set[str]]:
    """Module -> graspforge modules it imports anywhere in its body (function-level imports included)."""
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = ("graspforge", *path.relative_to(PACKAGE).with_suffix("").parts)
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("graspforge"):
                targets |= {node.module, *(f"{node.module}.{a.name}" for a in node.names)}
            elif isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def cycle(graph: dict[str, set[str]]) -> list[str]:
    """One import circle as a list of modules (empty if there is none)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            # a package's __init__ importing its own submodules is not a circle through the package
            if nxt.startswith(node + "."):
                continue
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        path.pop()
        state[node] = 2
        return []

    for start in sorted(graph):
        if start not in state and (found := visit(start)):
            return found
    return []


def test_no_import_circle() -> None:
    assert cycle(import_graph()) == []


def test_the_library_never_imports_the_cli_and_stages_never_import_each_other() -> None:
    graph = import_graph()
    for module, targets in graph.items():
        if not module.startswith(("graspforge.cli", "graspforge.__main__")):
            assert not {t for t in targets if t.startswith("graspforge.cli")}, module
        if module.startswith("graspforge.stages."):
            assert not {t for t in targets if t.startswith("graspforge.stages.")}, module

"""The layers of docs/architecture.md, checked on the package's import graph (function-level imports included):
every module sits on a floor, imports only from its floor or below, nothing outside the CLI imports it, no
stage imports another stage, no circle, and the doc's layer table is this test's ``FLOORS``."""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

import graspforge

PACKAGE = Path(graspforge.__file__).parent
ARCHITECTURE = PACKAGE.parent / "docs" / "architecture.md"

#: Floor, bottom first: its name and its modules (relative to graspforge/; a folder holds every module in it).
#: A module is on the floor of its most specific entry (``stages/base.py`` before ``stages/``).
FLOORS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("foundations", ("__init__.py", "core/")),
    ("store", ("store/",)),
    ("stage interface", ("stages/base.py",)),
    ("domain libraries", ("hand/", "objectlib/", "sim/", "scene/", "model/")),
    ("artifact kinds", ("artifacts/",)),
    ("engines over artifacts", ("evaluation/", "objectlib/store.py")),
    ("stages", ("stages/",)),
    ("orchestration", ("orchestration/",)),
    ("CLI", ("cli/", "__main__.py")),
)
STAGE_FLOOR = [name for name, _ in FLOORS].index("stages")


@cache
def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package."""
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = ("graspforge", *path.relative_to(PACKAGE).with_suffix("").parts)
        found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def import_graph() -> dict[str, set[str]]:
    """Module -> graspforge modules it imports anywhere in its body (function-level imports included)."""
    known = modules()
    graph: dict[str, set[str]] = {}
    for name, path in known.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("graspforge"):
                targets |= {node.module, *(f"{node.module}.{a.name}" for a in node.names)}
            elif isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
        graph[name] = {t for t in targets if t in known and t != name}
    return graph


def floor(module: str) -> int | None:
    """Index in ``FLOORS`` of the floor of ``module`` (dotted), or None when no entry holds it."""
    path = modules()[module].relative_to(PACKAGE).as_posix()
    best: tuple[int, int] | None = None  # (length of the entry, floor)
    for index, (_, entries) in enumerate(FLOORS):
        for entry in entries:
            if (path == entry or (entry.endswith("/") and path.startswith(entry))) and (
                    best is None or len(entry) > best[0]):
                best = (len(entry), index)
    return None if best is None else best[1]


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


def test_every_module_is_on_a_floor() -> None:
    assert [m for m in sorted(modules()) if floor(m) is None] == []


def test_each_module_imports_only_from_its_floor_or_below() -> None:
    upward = [f"{m} ({FLOORS[floor(m)][0]}) imports {t} ({FLOORS[floor(t)][0]})"
              for m, targets in sorted(import_graph().items()) for t in sorted(targets)
              if floor(m) is not None and floor(t) is not None and floor(t) > floor(m)]
    assert upward == []


def test_nothing_outside_the_cli_imports_it() -> None:
    offending = [f"{m} imports {t}" for m, targets in sorted(import_graph().items()) for t in sorted(targets)
                 if t.startswith("graspforge.cli") and not m.startswith(("graspforge.cli", "graspforge.__main__"))]
    assert offending == []


def test_no_stage_imports_another_stage() -> None:
    def is_stage(module: str) -> bool:
        return module.startswith("graspforge.stages.") and floor(module) == STAGE_FLOOR

    offending = [f"{m} imports {t}" for m, targets in sorted(import_graph().items()) if is_stage(m)
                 for t in sorted(targets) if is_stage(t)]
    assert offending == []


def test_no_import_circle() -> None:
    assert cycle(import_graph()) == []


def test_the_architecture_doc_draws_these_floors() -> None:
    """docs/architecture.md's layer table: one row per floor, top first, ``| N. name | `entry`, ... | ... |``."""
    rows = re.findall(r"^\| (\d+)\. ([^|]+?) \| ([^|]+) \|", ARCHITECTURE.read_text(), re.M)
    drawn = [(int(n), name, tuple(re.findall(r"`([^`]+)`", entries))) for n, name, entries in rows]
    assert drawn == [(i, name, entries) for i, (name, entries) in reversed(list(enumerate(FLOORS)))]


"""Size limits (issue 31): a graspforge module at most 450 lines, a ``stages/*.py`` at most 250, a function
(``def`` line to its last line, methods and nested functions included) at most 60."""

from __future__ import annotations

import ast
from pathlib import Path

import graspforge

PACKAGE = Path(graspforge.__file__).parent
MODULE_LINES = 450
STAGE_LINES = 250
FUNCTION_LINES = 60

def oversize(path: Path) -> list[str]:
    """What in module ``path`` is over a limit: ``"<n> lines"`` for the module, ``"<name>(): <n> lines"``."""
    text = path.read_text()
    limit = STAGE_LINES if path.parent == PACKAGE / "stages" else MODULE_LINES
    found = [f"{len(text.splitlines())} lines (limit {limit})"] if len(text.splitlines()) > limit else []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            length = node.end_lineno - node.lineno + 1
            if length > FUNCTION_LINES:
                found.append(f"{node.name}() at line {node.lineno}: {length} lines (limit {FUNCTION_LINES})")
    return found


def modules() -> dict[str, Path]:
    """Every graspforge module by its path relative to the package, e.g. ``"hand/spec.py"``."""
    return {path.relative_to(PACKAGE).as_posix(): path for path in sorted(PACKAGE.rglob("*.py"))}


def test_modules_and_functions_are_within_the_size_limits() -> None:
    over = {name: found for name, path in modules().items() if (found := oversize(path))}
    assert over == {}, f"over the size limits: {over}"


def test_oversize_finds_a_long_module_and_a_long_function(tmp_path: Path) -> None:
    body = "".join(f"    x{i} = {i}\n" for i in range(FUNCTION_LINES))
    path = tmp_path / "long.py"
    path.write_text(f"def long():\n{body}\n\ndef short():\n    return 1\n" + "\n" * MODULE_LINES)
    assert oversize(path) == [f"{MODULE_LINES + FUNCTION_LINES + 5} lines (limit {MODULE_LINES})",
                              f"long() at line 1: {FUNCTION_LINES + 1} lines (limit {FUNCTION_LINES})"]

"""Command-line interface: a thin layer over the library (parse, build config, call, print)."""

from __future__ import annotations

import sys

from graspforge.cli.app import app, ctx_state
from graspforge.errors import EXIT_FAILURE, GraspforgeError

# Command modules register themselves on ``app`` when imported (in the order --help lists them).
from graspforge.cli import objects as _objects  # noqa: E402,F401
from graspforge.cli import sample as _sample  # noqa: E402,F401
from graspforge.cli import simulate as _simulate  # noqa: E402,F401
from graspforge.cli import run as _run  # noqa: E402,F401
from graspforge.cli import artifacts as _artifacts  # noqa: E402,F401
from graspforge.cli import hand as _hand  # noqa: E402,F401

__all__ = ["app", "main"]


def main() -> None:
    """Console entry point: run the app, turning user errors into one line and an exit code.

    Typer handles usage errors itself (exit 2); a ``GraspforgeError`` becomes one line on
    stderr and its ``exit_code``; anything else is a bug, reported in one line unless ``-v``.
    """
    from rich.markup import escape

    from graspforge.console import err_console

    try:
        app()
    except GraspforgeError as exc:
        err_console.print(f"[red]error:[/red] {escape(str(exc))}", soft_wrap=True)
        sys.exit(exc.exit_code)
    except Exception as exc:  # a bug: say so, show the traceback only with -v
        if ctx_state.verbose:
            raise
        err_console.print(f"[red]internal error:[/red] {type(exc).__name__}: {escape(str(exc))} "
                          "(rerun with -v for the traceback)", soft_wrap=True)
        sys.exit(EXIT_FAILURE)

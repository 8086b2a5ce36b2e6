"""Command-line interface: a thin layer over the library (parse, build config, call, print)."""

from __future__ import annotations

import os
import sys

from graspforge.cli import artifacts, hand, objects, predict, run, show  # noqa: F401  (each registers its commands on import)
from graspforge.cli.app import app
from graspforge.cli.common import ctx_state
from graspforge.core.errors import EXIT_FAILURE, GraspforgeError

__all__ = ["app", "main"]


def main() -> None:
    """Console entry point: run the app, turning user errors into one line and an exit code.

    Typer handles usage errors itself (exit 2); a ``GraspforgeError`` becomes one line on
    stderr and its ``exit_code``; anything else is a bug, reported in one line unless ``-v``.
    """
    from rich.markup import escape

    from graspforge.core.console import err_console

    # torch is not imported yet: its OpenMP runtime reads this when it loads (here and in the worker
    # processes, which inherit it). Busy-waiting threads make every two-thread kernel many times slower on
    # a shared machine (docs/train.md); an explicit setting in the environment wins.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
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

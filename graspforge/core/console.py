"""Terminal output: one rich console, logging through rich, progress bars.

When stdout is not a terminal (batch jobs writing log files) progress is reported as plain
lines at a bounded rate instead of an animated bar.
"""

from __future__ import annotations

import logging
import sys
import time

from rich.console import Console
from rich.logging import RichHandler
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

console = Console(stderr=False, highlight=False)
err_console = Console(stderr=True, highlight=False)
log = logging.getLogger("graspforge")

_QUIET = False


def configure(verbose: int = 0, quiet: bool = False) -> None:
    """Set up logging once for the process (``-v`` debug, ``-q`` warnings only)."""
    global _QUIET
    _QUIET = quiet
    level = logging.WARNING if quiet else (logging.DEBUG if verbose else logging.INFO)
    if sys.stderr.isatty():
        handler: logging.Handler = RichHandler(console=err_console, show_path=False, markup=False)
        handler.setFormatter(logging.Formatter("%(message)s"))
    else:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.handlers[:] = [handler]
    log.setLevel(level)
    log.propagate = False


def is_interactive() -> bool:
    """True when progress can be animated (stderr is a terminal and not quiet)."""
    return err_console.is_terminal and not _QUIET


class ProgressReporter:
    """A progress bar on a terminal; plain ``done/total`` log lines otherwise."""

    def __init__(self, description: str, total: int, min_interval_s: float = 5.0) -> None:
        self.description = description
        self.total = total
        self.done = 0
        self._min_interval_s = min_interval_s
        self._last_print = 0.0
        self._progress: Progress | None = None
        self._task = None

    def __enter__(self) -> ProgressReporter:
        if is_interactive():
            self._progress = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                console=err_console,
                transient=False,
            )
            self._progress.__enter__()
            self._task = self._progress.add_task(self.description, total=self.total)
        elif not _QUIET:
            log.info("%s: %d units", self.description, self.total)
        return self

    def advance(self, n: int = 1) -> None:
        self.done += n
        if self._progress is not None:
            self._progress.update(self._task, advance=n)
            return
        now = time.monotonic()
        if not _QUIET and (now - self._last_print >= self._min_interval_s or self.done >= self.total):
            self._last_print = now
            log.info("%s: %d/%d", self.description, self.done, self.total)

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)  # type: ignore[arg-type]

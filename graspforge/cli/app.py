"""The root typer app and the global options every command shares.

Command modules (``graspforge/cli/*.py``) import ``app`` from here and register their commands;
``graspforge/cli/__init__.py`` imports them all. Stage commands are not written by hand:
``StageCommands`` makes them from the registry (``graspforge.cli.stages``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from graspforge import __version__
from graspforge.cli.common import DEFAULT_WORKSPACE, ctx_state
from graspforge.cli.stages import StageCommands
from graspforge.core.console import configure

app = typer.Typer(
    name="graspforge",
    cls=StageCommands,
    help="Build anthropomorphic-hand grasp datasets and models, stage by stage, as versioned artifacts.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"graspforge {__version__}")
        raise typer.Exit()


@app.callback()
def main_callback(
    workspace: Annotated[
        Path | None,
        typer.Option(
            "--workspace",
            "-w",
            envvar="GRASPFORGE_WORKSPACE",
            help="Artifact workspace directory (env GRASPFORGE_WORKSPACE).",
            show_default=DEFAULT_WORKSPACE,
        ),
    ] = None,
    verbose: Annotated[int, typer.Option("--verbose", "-v", count=True, help="More log output (debug).")] = 0,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Only warnings and errors.")] = False,
    version: Annotated[
        bool | None,
        typer.Option("--version", callback=_version_callback, is_eager=True, help="Print the version and exit."),
    ] = None,
) -> None:
    """graspforge: a pipeline of stages exchanging versioned Zarr/Parquet artifacts."""
    ctx_state.workspace = workspace or Path(os.environ.get("GRASPFORGE_WORKSPACE", DEFAULT_WORKSPACE))
    ctx_state.verbose = verbose
    ctx_state.quiet = quiet
    configure(verbose=verbose, quiet=quiet)

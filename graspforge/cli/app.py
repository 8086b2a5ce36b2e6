"""The root typer app and the global options every command shares.

Command modules (``graspforge/cli/*.py``) import ``app`` and ``ctx_state`` from here and
register their commands; ``graspforge/cli/__init__.py`` imports them all. Stage commands are
not written by hand: ``StageCommands`` makes them from the registry (``graspforge.cli.stages``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import click
import typer
from typer.core import TyperGroup

from graspforge import __version__
from graspforge.console import configure

DEFAULT_WORKSPACE = "./graspforge-data"


@dataclass
class GlobalState:
    """Options given before the command name."""

    workspace: Path = Path(DEFAULT_WORKSPACE)
    verbose: int = 0
    quiet: bool = False


ctx_state = GlobalState()

class StageCommands(TyperGroup):
    """The root group. A stage's command is generated when it is first asked for, so a command
    imports only its own stage module (and its heavy dependencies); ``--help`` lists them all."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        from graspforge.stages import STAGES

        return [*STAGES, *(name for name in super().list_commands(ctx) if name not in STAGES)]

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        from graspforge.stages import STAGES

        if cmd_name in STAGES and cmd_name not in self.commands:
            from graspforge.cli.stages import stage_click_command

            self.add_command(stage_click_command(cmd_name), cmd_name)
        return super().get_command(ctx, cmd_name)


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

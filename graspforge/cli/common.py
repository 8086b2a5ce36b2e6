"""What every command shares: the global options' state, the workspace, and the common options
(defined once: the generated stage commands and ``run`` use the same ones)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import typer

from graspforge.store.workspace import Workspace

DEFAULT_WORKSPACE = "./graspforge-data"


@dataclass
class GlobalState:
    """Options given before the command name."""

    workspace: Path = Path(DEFAULT_WORKSPACE)
    verbose: int = 0
    quiet: bool = False


ctx_state = GlobalState()


ForceOpt = Annotated[bool, typer.Option("--force", help="Recompute even if an up-to-date artifact exists.")]
ConfigOpt = Annotated[Path | None, typer.Option("--config", "-c", help="YAML file of stage parameters.")]
SetOpt = Annotated[list[str] | None, typer.Option("--set", help="Override a parameter: KEY=VALUE (repeatable).")]
ExecutorOpt = Annotated[str, typer.Option("--executor", help="Where units run: local (process pool) or dask.")]
WorkersOpt = Annotated[int, typer.Option("--workers", "-j", help="Local worker processes (0 = all cores).")]
SchedulerOpt = Annotated[str | None, typer.Option("--scheduler", help="Dask scheduler address (with --executor dask).")]
ShardOpt = Annotated[str | None, typer.Option(
    "--shard", help="Run shard I/N of the units (0-based); default from SLURM_ARRAY_TASK_ID/COUNT.")]


def workspace() -> Workspace:
    return Workspace(ctx_state.workspace)

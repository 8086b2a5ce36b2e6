"""Options and helpers shared by the stage commands."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from graspforge.cli.app import ctx_state
from graspforge.config import apply_overrides, config_from_dict
from graspforge.console import console
from graspforge.errors import InvalidInputError
from graspforge.executors import describe, make_executor
from graspforge.runner import RunResult, RunStatus, Shard, run_stage
from graspforge.stages import get_stage
from graspforge.store import Workspace
from graspforge.yamlio import read_yaml_mapping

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


def build_config(stage_name: str, config_file: Path | None, overrides: list[str] | None,
                 explicit: dict[str, Any]) -> Any:
    """Stage config from (file, then explicit CLI options that were given, then --set overrides)."""
    stage = get_stage(stage_name)
    data = read_yaml_mapping(config_file) if config_file else {}
    data.update({k: v for k, v in explicit.items() if v is not None})
    data = apply_overrides(data, overrides or [])
    return config_from_dict(stage.config_type, data, f"{stage_name} config")


def run_and_report(stage_name: str, config: Any, *, force: bool = False, executor: str = "local", workers: int = 0,
                   scheduler: str | None = None, shard: str | None = None,
                   input_ids: dict[str, str] | None = None) -> RunResult:
    """Run a stage from the CLI and print one line on how it ended."""
    stage = get_stage(stage_name)
    parsed_shard = Shard.parse(shard) if stage.shardable else None
    if shard and not stage.shardable:
        raise InvalidInputError(f"{stage_name}: this stage is not sharded (--shard applies to heavy stages)")
    ex = make_executor(executor, workers=workers, scheduler=scheduler)
    result = run_stage(stage, config, workspace(), executor=ex, shard=parsed_shard, force=force, input_ids=input_ids)
    ref = f"{stage_name}:{result.artifact_id}"
    if result.status is RunStatus.UP_TO_DATE:
        console.print(f"{ref} up to date")
    elif result.status is RunStatus.SHARD_DONE:
        console.print(f"{ref} shard {parsed_shard.index}/{parsed_shard.count} done ({result.units_run} units); "
                      f"waiting for other shards (graspforge status)")
    else:
        counts = ", ".join(f"{k}={v}" for k, v in result.artifact.counts.items() if not isinstance(v, dict))
        console.print(f"{ref} built: {result.units_run}/{result.units_total} units on {describe(ex)}; {counts}")
    return result

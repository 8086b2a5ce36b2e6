"""``graspforge simulate``: label grasp candidates in MuJoCo and print the Table-I summary."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from graspforge.cli.app import app
from graspforge.cli.common import (
    ConfigOpt,
    ExecutorOpt,
    ForceOpt,
    SchedulerOpt,
    SetOpt,
    ShardOpt,
    WorkersOpt,
    build_config,
    run_and_report,
)
from graspforge.console import console
from graspforge.stages import get_stage


@app.command("simulate")
def simulate_cmd(
    candidates: Annotated[Optional[str], typer.Option(
        "--candidates", help="Sample artifact to simulate.", show_default="sample:latest")] = None,
    objects: Annotated[Optional[str], typer.Option(
        "--objects", help="Objects artifact (default: the one the candidates were sampled from).")] = None,
    chunk_size: Annotated[Optional[int], typer.Option(help="Candidates per unit of work.", show_default="2048")] = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
    force: ForceOpt = False,
    executor: ExecutorOpt = "local",
    workers: WorkersOpt = 0,
    scheduler: SchedulerOpt = None,
    shard: ShardOpt = None,
) -> None:
    """Close, hold and shake every candidate (protocol constants: --set protocol.phases.hold_max_s=1.0 ...)."""
    cfg = build_config("simulate", config, set_, {
        "candidates": candidates, "objects": objects, "chunk_size": chunk_size,
    })
    result = run_and_report("simulate", cfg, force=force, executor=executor, workers=workers, scheduler=scheduler,
                            shard=shard)
    if result.artifact is not None:
        console.print(get_stage("simulate").render_summary(result.artifact.manifest))

"""``graspforge sample``: dense grasp candidates per object, pre-filtered with FCL (docs/sample.md)."""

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


@app.command("sample")
def sample_cmd(
    objects: Annotated[Optional[str], typer.Option("--objects", help="Objects artifact to sample.",
                                                   show_default="objects:latest")] = None,
    points: Annotated[Optional[int], typer.Option("--points", help="Grasp points per object.",
                                                  show_default="512")] = None,
    depths: Annotated[Optional[int], typer.Option("--depths", help="Depths per point (5 mm apart).",
                                                  show_default="15")] = None,
    rotations: Annotated[Optional[int], typer.Option("--rotations", help="In-plane rotations per point and depth.",
                                                     show_default="24")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed of the grasp-point sampling.",
                                                show_default="0")] = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
    force: ForceOpt = False,
    executor: ExecutorOpt = "local",
    workers: WorkersOpt = 0,
    scheduler: SchedulerOpt = None,
    shard: ShardOpt = None,
) -> None:
    """Sample grasp candidates (points x depths x rotations x grasp types) on every object and prune
    those whose open hand already penetrates it (one unit of work per object)."""
    cfg = build_config("sample", config, set_, {
        "objects": objects,
        "num_points": points,
        "depths": depths,
        "rotations": rotations,
        "seed": seed,
    })
    run_and_report("sample", cfg, force=force, executor=executor, workers=workers, scheduler=scheduler, shard=shard)

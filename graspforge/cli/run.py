"""``graspforge run PIPELINE.yaml``: run a pipeline's steps in order, skipping what is up to date."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.table import Table

from graspforge.cli.app import app
from graspforge.cli.common import ExecutorOpt, SchedulerOpt, WorkersOpt, workspace
from graspforge.console import console
from graspforge.audit import audit
from graspforge.errors import GraspforgeError, IntegrityError
from graspforge.executors import describe, make_executor
from graspforge.pipeline import load_pipeline, plan_step, select_steps
from graspforge.stage import run_stage
from graspforge.stages import get_stage


@app.command("run")
def run_cmd(
    pipeline_file: Annotated[Path, typer.Argument(help="Pipeline YAML (e.g. pipelines/smoke.yaml).")],
    from_step: Annotated[Optional[str], typer.Option("--from", help="Start at this step.")] = None,
    until: Annotated[Optional[str], typer.Option("--until", help="Stop after this step.")] = None,
    force: Annotated[Optional[list[str]], typer.Option("--force", help="Recompute this step (repeatable).")] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Print the plan; run nothing.")] = False,
    audit_after: Annotated[bool, typer.Option("--audit", help="Audit every step's artifact afterwards.")] = False,
    executor: ExecutorOpt = "local",
    workers: WorkersOpt = 0,
    scheduler: SchedulerOpt = None,
) -> None:
    """Run the steps of a pipeline in dependency order."""
    pipeline = load_pipeline(pipeline_file)
    forced = set(force or [])
    for name in forced:
        pipeline.step(name)
    selected = select_steps(pipeline, from_step=from_step, until=until)
    ws = workspace()
    ids: dict[str, str] = {}
    for step in pipeline.steps[: pipeline.steps.index(selected[0])]:
        ids[step.name] = plan_step(step, ws, ids).artifact_id
    if dry_run:
        _print_plan(pipeline.name, selected, ws, ids, forced)
        return
    ex = make_executor(executor, workers=workers, scheduler=scheduler)
    console.print(f"pipeline {pipeline.name}: {len(selected)} steps on {describe(ex)}")
    for step in selected:
        plan = plan_step(step, ws, ids)
        result = run_stage(plan.stage, plan.config, ws, executor=ex, force=_forced(step, forced), plan=plan)
        ids[step.name] = result.artifact_id
        if result.status == "up to date":
            console.print(f"  {step.name}: {step.stage}:{result.artifact_id} up to date")
        else:
            counts = ", ".join(f"{k}={v}" for k, v in result.artifact.counts.items() if not isinstance(v, dict))
            console.print(f"  {step.name}: {step.stage}:{result.artifact_id} built ({result.units_run} units); {counts}")
    if audit_after:
        for step in selected:
            report = audit(ws, ws.find(step.stage, ids[step.name]))
            for problem in report.problems:
                console.print(f"[red]FAIL[/red] {report.artifact.ref}: {problem}")
            if not report.ok:
                raise IntegrityError(f"{report.artifact.ref}: {len(report.problems)} problem(s) found")
            console.print(f"  audit {report.artifact.ref}: OK ({report.files_checked} files)")


def _forced(step, forced: set[str]) -> bool:
    """``--force`` names a step by its name or its stage."""
    return step.name in forced or step.stage in forced


def _print_plan(name: str, steps: list, ws, ids: dict[str, str], forced: set[str]) -> None:
    """Per step: its artifact, whether it is up to date, units to do and estimated core-hours.

    A step whose inputs are not built yet is estimated from its inputs' estimates
    (``Stage.estimate_work``), marked with "~".
    """
    table = Table("step", "stage", "artifact", "state", "units", "work items", "core-hours @ items/s/core",
                  title=f"pipeline {name}", title_justify="left", box=None)
    estimates: dict[str, tuple[int, int]] = {}  # step name -> (units, work items) still to do
    for step in steps:
        try:
            plan = plan_step(step, ws, ids)
        except GraspforgeError:
            upstream = {n: estimates[s] for n, s in step.inputs.items() if s in estimates}
            guess = get_stage(step.stage).estimate_work(step.config, upstream) if upstream else None
            if guess is None:
                table.add_row(step.name, step.stage, "—", "waits for inputs", "—", "—", "—")
                continue
            estimates[step.name] = guess
            table.add_row(step.name, step.stage, "—", "waits for inputs", f"~{guess[0]:,}", f"~{guess[1]:,}",
                          "~" + estimate_core_hours(ws, step.stage, guess[1]))
            continue
        ids[step.name] = plan.artifact_id
        done = ws.find(step.stage, plan.artifact_id) is not None
        state = "up to date" if done and not _forced(step, forced) else "to run"
        staged = ws.staging(step.stage, plan.artifact_id).done_units()
        todo_units = [u for u in plan.units if u not in staged] if state == "to run" else []
        items = plan.stage.work_items(plan.config, plan.inputs, todo_units) if todo_units else 0
        all_items = plan.stage.work_items(plan.config, plan.inputs, plan.units)
        estimates[step.name] = (len(plan.units), all_items) if state == "to run" else (0, 0)
        table.add_row(step.name, step.stage, plan.artifact_id[:12], state, f"{len(todo_units):,}/{len(plan.units):,}",
                      f"{items:,}", estimate_core_hours(ws, step.stage, items))
    console.print(table)


def estimate_core_hours(ws, stage: str, work_items: int) -> str:
    """Core-hours for ``work_items`` at the throughput measured by the newest run of the stage."""
    if work_items == 0:
        return "0"
    past = [a for a in ws.artifacts(stage) if a.manifest.get("unit_seconds") and a.manifest.get("work_items")]
    if not past:
        return "unknown (no measured run yet)"
    m = past[-1].manifest
    seconds_per_item = m["unit_seconds"] / m["work_items"]
    return f"{work_items * seconds_per_item / 3600:.3g} @ {1 / seconds_per_item:,.0f}/s"

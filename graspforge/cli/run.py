"""``graspforge run PIPELINE.yaml``: run a pipeline's steps in order, skipping what is up to date."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from graspforge.cli.app import app
from graspforge.cli.common import ExecutorOpt, SchedulerOpt, WorkersOpt, workspace
from graspforge.core.console import console
from graspforge.core.errors import IntegrityError
from graspforge.orchestration.audit import audit
from graspforge.orchestration.executors import describe, make_executor
from graspforge.orchestration.pipeline import Step, StepPlan, load_pipeline, plan_pipeline, run_pipeline, select_steps
from graspforge.orchestration.runner import RunResult, RunStatus
from graspforge.stages import get_stage
from graspforge.store.workspace import Workspace


@app.command("run")
def run_cmd(
    pipeline_file: Annotated[Path, typer.Argument(help="Pipeline YAML (e.g. pipelines/smoke.yaml).")],
    from_step: Annotated[str | None, typer.Option("--from", help="Start at this step.")] = None,
    until: Annotated[str | None, typer.Option("--until", help="Stop after this step.")] = None,
    force: Annotated[list[str] | None, typer.Option("--force", help="Recompute this step (repeatable).")] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Print the plan; run nothing.")] = False,
    audit_after: Annotated[bool, typer.Option("--audit", help="Audit every step's artifact afterwards.")] = False,
    executor: ExecutorOpt = "local",
    workers: WorkersOpt = 0,
    scheduler: SchedulerOpt = None,
) -> None:
    """Run the steps of a pipeline in dependency order."""
    pipeline = load_pipeline(pipeline_file)
    forced = set(force or [])
    ws = workspace()
    if dry_run:
        _print_plan(pipeline.name, plan_pipeline(pipeline, ws, from_step=from_step, until=until, forced=forced))
        return
    ex = make_executor(executor, workers=workers, scheduler=scheduler)
    selected = select_steps(pipeline, from_step=from_step, until=until)
    console.print(f"pipeline {pipeline.name}: {len(selected)} steps on {describe(ex)}")
    done = run_pipeline(pipeline, ws, ex, from_step=from_step, until=until, forced=forced, on_step=_print_step)
    if audit_after:
        for step, result in done:
            report = audit(ws, ws.find(step.stage, result.artifact_id))
            for problem in report.problems:
                console.print(f"[red]FAIL[/red] {report.artifact.ref}: {problem}")
            if not report.ok:
                raise IntegrityError(f"{report.artifact.ref}: {len(report.problems)} problem(s) found")
            console.print(f"  audit {report.artifact.ref}: OK ({report.files_checked} files)")
    _print_headline(ws, done)


def _print_headline(ws: Workspace, done: list[tuple[Step, RunResult]]) -> None:
    """The last step's result, when its stage says one (evaluate: SR and CR per method, the report's path)."""
    if not done:
        return
    step, result = done[-1]
    artifact = ws.find(step.stage, result.artifact_id)
    shown = get_stage(step.stage).headline(artifact.manifest, artifact.path) if artifact is not None else None
    if shown is not None:
        console.print(shown)


def _print_step(step: Step, result: RunResult) -> None:
    ref = f"{step.stage}:{result.artifact_id}"
    if result.status is RunStatus.UP_TO_DATE:
        console.print(f"  {step.name}: {ref} up to date")
    else:
        counts = ", ".join(f"{k}={v}" for k, v in result.artifact.counts.items() if not isinstance(v, dict))
        console.print(f"  {step.name}: {ref} built ({result.units_run} units); {counts}")


def _print_plan(name: str, plans: list[StepPlan]) -> None:
    """Per step: its artifact, whether it is up to date, units to do, estimated core-hours ("~": estimated
    from its inputs' estimates, as its inputs are not built yet) and where its rate comes from (this
    workspace's newest run of the stage, or the reference rates shipped with graspforge)."""
    table = Table("step", "stage", "artifact", "state", "units", "work items", "core-hours @ items/s/core", "rate",
                  title=f"pipeline {name}", title_justify="left", box=None)
    for p in plans:
        aid = p.artifact_id[:12] if p.artifact_id else "—"
        source = p.rate_source or "—"
        if p.work_items is None:
            table.add_row(p.step.name, p.step.stage, aid, p.state.value, "—", "—", "—", source)
        elif p.estimated:
            table.add_row(p.step.name, p.step.stage, aid, p.state.value, f"~{p.units_todo:,}", f"~{p.work_items:,}",
                          "~" + _core_hours(p), source)
        else:
            table.add_row(p.step.name, p.step.stage, aid, p.state.value, f"{p.units_todo:,}/{p.units_total:,}",
                          f"{p.work_items:,}", _core_hours(p), source)
    console.print(table)


def _core_hours(p: StepPlan) -> str:
    if p.work_items == 0:
        return "0"
    if p.seconds_per_item is None:
        return "unknown (no measured rate)"
    return f"{p.work_items * p.seconds_per_item / 3600:.3g} @ {1 / p.seconds_per_item:,.3g}/s"

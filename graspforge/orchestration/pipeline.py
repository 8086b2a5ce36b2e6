"""Pipeline files: a DAG of stage runs with their parameters, executed in dependency order.

A pipeline YAML::

    name: smoke
    steps:
      - stage: objects                 # a stage name (graspforge.stages.STAGES)
        name: objects                  # optional step name (default: the stage name)
        params: {manifest: ../objects_manifest.yaml}
      - stage: sample
        inputs: {objects: objects}     # stage input name -> an earlier step's name
        params: {num_points: 32}

Relative paths in ``params`` are relative to the pipeline file's folder. Each step's artifact
id follows from its parameters and its inputs' ids, so a rerun skips every step that is up
to date and redoes only what changed downstream of a change.
"""

from __future__ import annotations

import dataclasses
import enum
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from graspforge.core.config import config_from_dict, load_yaml_as
from graspforge.core.console import log
from graspforge.core.errors import GraspforgeError, InvalidInputError
from graspforge.orchestration.executors import Executor
from graspforge.orchestration.runner import Plan, RunResult, check_references, plan_stage, run_stage
from graspforge.stages import STAGES, get_stage
from graspforge.stages.base import WorkEstimate
from graspforge.store.workspace import Workspace


@dataclass
class Step:
    """One stage run of a pipeline."""

    name: str
    stage: str
    config: Any
    inputs: dict[str, str] = field(default_factory=dict)  # stage input name -> step name


@dataclass
class Pipeline:
    name: str
    path: Path
    steps: list[Step]

    def step(self, name: str) -> Step:
        for s in self.steps:
            if s.name == name or s.stage == name:
                return s
        raise InvalidInputError(f"{self.path}: no step named {name!r} (steps: {', '.join(s.name for s in self.steps)})")

    def index(self, name: str) -> int:
        return self.steps.index(self.step(name))


@dataclass
class StepFile:
    """One entry of a pipeline file's ``steps`` (as written)."""

    stage: str
    name: str | None = None
    params: dict[str, Any] | None = None
    inputs: dict[str, str] | None = None  # stage input name -> an earlier step's name


@dataclass
class PipelineFile:
    """A pipeline file (as written)."""

    steps: list[StepFile]
    name: str | None = None
    description: str = ""


def load_pipeline(path: Path) -> Pipeline:
    """Parse and check a pipeline file (one-line errors naming the file and step)."""
    data = load_yaml_as(PipelineFile, path)
    if not data.steps:
        raise InvalidInputError(f"{path}: steps: expected a non-empty list")
    steps: list[Step] = []
    for i, raw in enumerate(data.steps):
        where = f"{path}: steps[{i}]"
        if raw.stage not in STAGES:
            raise InvalidInputError(f"{where}: unknown stage {raw.stage!r} (known: {', '.join(STAGES)})")
        name = raw.name or raw.stage
        if any(s.name == name for s in steps):
            raise InvalidInputError(f"{where}: duplicate step name {name!r}")
        inputs = raw.inputs or {}
        for input_name, step_name in inputs.items():
            if not any(s.name == step_name for s in steps):
                raise InvalidInputError(
                    f"{where}: input {input_name!r} names {step_name!r}, which is not an earlier step")
        stage = get_stage(raw.stage)
        config = config_from_dict(stage.config_type, raw.params or {}, f"{where} ({name}).params")
        steps.append(Step(name, raw.stage, _resolve_paths(config, path.parent), dict(inputs)))
    return Pipeline(data.name or path.stem, path, steps)


def _resolve_paths(config: Any, base: Path) -> Any:
    """Make relative Path fields relative to the pipeline file's folder."""
    hints = typing.get_type_hints(type(config))
    changes = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if isinstance(value, Path) and not value.is_absolute():
            changes[f.name] = (base / value).resolve()
        elif dataclasses.is_dataclass(value) and dataclasses.is_dataclass(hints.get(f.name)):
            changes[f.name] = _resolve_paths(value, base)
    return dataclasses.replace(config, **changes) if changes else config


def select_steps(pipeline: Pipeline, *, from_step: str | None, until: str | None) -> list[Step]:
    """The steps between ``--from`` and ``--until`` (inclusive)."""
    start = pipeline.index(from_step) if from_step else 0
    stop = pipeline.index(until) if until else len(pipeline.steps) - 1
    if start > stop:
        raise InvalidInputError(f"--from {from_step} comes after --until {until}")
    return pipeline.steps[start : stop + 1]


def plan_step(step: Step, workspace: Workspace, ids: dict[str, str]) -> Plan:
    """Plan one step given the artifact ids of the steps before it."""
    missing = [s for s in step.inputs.values() if s not in ids]
    if missing:
        raise InvalidInputError(f"step {step.name}: input step {missing[0]!r} has no artifact yet (run it first)")
    return plan_stage(get_stage(step.stage), step.config, workspace,
                      {name: ids[s] for name, s in step.inputs.items()})


def is_forced(step: Step, forced: set[str]) -> bool:
    """``--force`` names a step by its name or its stage."""
    return step.name in forced or step.stage in forced


def upstream_ids(pipeline: Pipeline, first: Step, workspace: Workspace) -> dict[str, str]:
    """Artifact ids of the steps before ``first`` (planned, not run: they need not be built)."""
    ids: dict[str, str] = {}
    for step in pipeline.steps[: pipeline.steps.index(first)]:
        ids[step.name] = plan_step(step, workspace, ids).artifact_id
    return ids


def run_pipeline(pipeline: Pipeline, workspace: Workspace, executor: Executor, *, from_step: str | None = None,
                 until: str | None = None, forced: set[str] | None = None,
                 on_step: Callable[[Step, RunResult], None] | None = None) -> list[tuple[Step, RunResult]]:
    """Run the selected steps in order, skipping those up to date; ``on_step`` is told as each one ends."""
    forced = set(forced or ())
    for name in forced:
        pipeline.step(name)
    selected = select_steps(pipeline, from_step=from_step, until=until)
    for step in selected:  # a reference that cannot resolve fails before any step runs
        check_references(get_stage(step.stage), step.config, workspace)
    ids = upstream_ids(pipeline, selected[0], workspace)
    done: list[tuple[Step, RunResult]] = []
    for step in selected:
        plan = plan_step(step, workspace, ids)
        result = run_stage(plan.stage, plan.config, workspace, executor=executor, force=is_forced(step, forced),
                           plan=plan)
        ids[step.name] = result.artifact_id
        done.append((step, result))
        if on_step is not None:
            on_step(step, result)
        if result.artifact is not None:
            plan.stage.verdict(plan.config, result.artifact.manifest, workspace)
    return done


class StepState(str, enum.Enum):
    """What ``run`` would do with a step."""

    UP_TO_DATE = "up to date"
    TO_RUN = "to run"
    WAITS = "waits for inputs"  # an input step is not built yet: estimated from its inputs' estimates


@dataclass
class StepPlan:
    """A step of a dry run: its artifact (None while its inputs are not built), its work and its estimate."""

    step: Step
    state: StepState
    artifact_id: str | None = None
    units_todo: int | None = None
    units_total: int | None = None
    work_items: int | None = None  # still to do; None when it cannot be told
    estimated: bool = False  # units/work items are estimates (the step waits for inputs)
    seconds_per_item: float | None = None  # per core: the newest measured run of the stage, else the reference
    rate_source: str | None = None  # "workspace" or "reference" (REFERENCE_RATES); None: no rate known
    reference: ReferenceRate | None = None  # the shipped rate used, when rate_source is "reference"


def plan_pipeline(pipeline: Pipeline, workspace: Workspace, *, from_step: str | None = None,
                  until: str | None = None, forced: set[str] | None = None) -> list[StepPlan]:
    """Per selected step: whether it is up to date, the units and work items left, and the throughput
    measured by past runs of its stage (for core-hour estimates). Reads only."""
    forced = set(forced or ())
    for name in forced:
        pipeline.step(name)
    selected = select_steps(pipeline, from_step=from_step, until=until)
    ids = upstream_ids(pipeline, selected[0], workspace)
    estimates: dict[str, WorkEstimate] = {}  # step name -> units, work items still to do, scenes behind it
    out: list[StepPlan] = []
    for step in selected:
        rate, source, reference = step_rate(workspace, step)
        stage = get_stage(step.stage)
        upstream = {n: estimates[s] for n, s in step.inputs.items() if s in estimates}
        scenes = stage.scene_counts(step.config) or next((e.scenes for e in upstream.values() if e.scenes), None)
        try:
            plan = plan_step(step, workspace, ids)
        except GraspforgeError:
            guess = stage.estimate_work(step.config, upstream) if upstream else None
            if guess is None:
                out.append(StepPlan(step, StepState.WAITS))
                continue
            estimates[step.name] = WorkEstimate(guess[0], guess[1], scenes)
            out.append(StepPlan(step, StepState.WAITS, units_todo=guess[0], units_total=guess[0],
                                work_items=guess[1], estimated=True, seconds_per_item=rate, rate_source=source,
                                reference=reference))
            continue
        ids[step.name] = plan.artifact_id
        built = workspace.find(step.stage, plan.artifact_id) is not None
        state = StepState.UP_TO_DATE if built and not is_forced(step, forced) else StepState.TO_RUN
        staged = workspace.staging(step.stage, plan.artifact_id).done_units()
        todo = [u for u in plan.units if u not in staged] if state is StepState.TO_RUN else []
        items = plan.stage.work_items(plan.config, plan.inputs, todo) if todo else 0
        all_items = plan.stage.work_items(plan.config, plan.inputs, plan.units)
        units_left, items_left = (len(plan.units), all_items) if state is StepState.TO_RUN else (0, 0)
        estimates[step.name] = WorkEstimate(units_left, items_left, scenes)
        out.append(StepPlan(step, state, plan.artifact_id, len(todo), len(plan.units), items,
                            seconds_per_item=rate, rate_source=source, reference=reference))
    for line in describe_rates(out):
        log.info("%s", line)
    return out


def seconds_per_item(workspace: Workspace, stage: str) -> float | None:
    """Core-seconds per work item measured by the newest run of ``stage`` that counted the stage's current
    ``work_item`` (None: no such run yet)."""
    item = get_stage(stage).work_item
    past = [a for a in workspace.artifacts(stage) if a.manifest.get("unit_seconds") and a.manifest.get("work_items")
            and a.manifest.get("work_item") == item]
    if not past:
        return None
    m = past[-1].manifest
    return m["unit_seconds"] / m["work_items"]


REFERENCE_RATES = Path(__file__).with_name("reference_rates.yaml")


@dataclass
class ReferenceRate:
    """A stage's core-seconds per work item measured with the project: on which machine, when, at which commit."""

    stage: str
    seconds_per_item: float
    item: str
    machine: str
    date: str
    commit: str
    command: str
    measured_at: str = ""  # the configuration the rate was measured at, where the rate depends on it
    params: dict[str, Any] = field(default_factory=dict)  # the step config values it is the rate of ({}: any)


@dataclass
class ReferenceRates:
    """The file of shipped reference rates (``REFERENCE_RATES``)."""

    rates: list[ReferenceRate]


def shipped_rates() -> list[ReferenceRate]:
    """Every shipped reference rate, in file order (``REFERENCE_RATES``)."""
    return load_yaml_as(ReferenceRates, REFERENCE_RATES).rates


def reference_rates() -> dict[str, ReferenceRate]:
    """The shipped reference rates by stage name (a stage's first where it has several)."""
    rates: dict[str, ReferenceRate] = {}
    for r in shipped_rates():
        rates.setdefault(r.stage, r)
    return rates


def reference_rate(stage: str, config: Any) -> ReferenceRate | None:
    """The shipped rate of ``stage`` whose ``params`` ``config`` has, else the stage's first (None: none)."""
    rates = [r for r in shipped_rates() if r.stage == stage]
    fits = [r for r in rates if r.params and all(getattr(config, k, None) == v for k, v in r.params.items())]
    return (fits + rates)[0] if rates else None


def step_rate(workspace: Workspace, step: Step) -> tuple[float | None, str | None, ReferenceRate | None]:
    """Core-seconds per work item of ``step``'s stage, where it comes from (the workspace's newest measured run:
    ``"workspace"``, else ``"reference"``) and the shipped rate used; ``(None, None, None)`` when neither has one."""
    measured = seconds_per_item(workspace, step.stage)
    if measured is not None:
        return measured, "workspace", None
    reference = reference_rate(step.stage, step.config)
    return (None, None, None) if reference is None else (reference.seconds_per_item, "reference", reference)


def describe_rates(plans: list[StepPlan]) -> list[str]:
    """Lines saying which rate each step's core-hours use: measured in the workspace or the shipped reference
    (with its machine, date and commit)."""
    lines = []
    measured = [p.step.name for p in plans if p.rate_source == "workspace"]
    if measured:
        lines.append(f"rates measured in this workspace: {', '.join(measured)}")
    for p in plans:
        if p.reference is not None:
            r = p.reference
            at = f", at {r.measured_at}" if r.measured_at else ""
            items = r.item + ("es" if r.item.endswith("s") else "s")
            lines.append(f"rate of {p.step.name}: shipped reference {1 / r.seconds_per_item:,.3g} {items}/s/core "
                         f"({r.machine}; {r.date}, commit {r.commit}: {r.command}{at})")
    return lines

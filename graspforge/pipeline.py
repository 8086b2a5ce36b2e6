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
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from graspforge.config import config_from_dict
from graspforge.errors import InvalidInputError
from graspforge.stage import Plan, plan_stage
from graspforge.stages import STAGES, get_stage
from graspforge.store import Workspace

_STEP_KEYS = {"stage", "name", "params", "inputs"}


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


def load_pipeline(path: Path) -> Pipeline:
    """Parse and check a pipeline file (one-line errors naming the file and step)."""
    from graspforge.cli.common import load_yaml_mapping

    data = load_yaml_mapping(path)
    unknown = sorted(set(data) - {"name", "description", "steps"})
    if unknown:
        raise InvalidInputError(f"{path}: unknown key {unknown[0]!r} (known: description, name, steps)")
    raw_steps = data.get("steps")
    if not isinstance(raw_steps, list) or not raw_steps:
        raise InvalidInputError(f"{path}: 'steps' must be a non-empty list")
    steps: list[Step] = []
    for i, raw in enumerate(raw_steps):
        where = f"{path}: steps[{i}]"
        if not isinstance(raw, dict):
            raise InvalidInputError(f"{where}: expected a mapping")
        bad = sorted(set(raw) - _STEP_KEYS)
        if bad:
            raise InvalidInputError(f"{where}: unknown key {bad[0]!r} (known: {', '.join(sorted(_STEP_KEYS))})")
        stage_name = raw.get("stage")
        if stage_name not in STAGES:
            raise InvalidInputError(f"{where}: unknown stage {stage_name!r} (known: {', '.join(STAGES)})")
        name = raw.get("name", stage_name)
        if any(s.name == name for s in steps):
            raise InvalidInputError(f"{where}: duplicate step name {name!r}")
        inputs = raw.get("inputs") or {}
        if not isinstance(inputs, dict):
            raise InvalidInputError(f"{where}: 'inputs' must map input names to step names")
        for input_name, step_name in inputs.items():
            if not any(s.name == step_name for s in steps):
                raise InvalidInputError(f"{where}: input {input_name!r} names {step_name!r}, which is not an earlier step")
        stage = get_stage(stage_name)
        config = config_from_dict(stage.config_type, raw.get("params") or {}, f"{where} ({name}).params")
        steps.append(Step(name, stage_name, _resolve_paths(config, path.parent), dict(inputs)))
    return Pipeline(str(data.get("name", path.stem)), path, steps)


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

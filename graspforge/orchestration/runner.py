"""The one runner that executes any stage into the artifact store, resumably.

``plan_stage`` resolves a stage's inputs and its artifact id (reading only); ``run_stage``
runs the units not committed yet on an executor and publishes the artifact once all are
done; ``commit_artifact`` publishes a sharded run; ``staging_status`` reports unpublished runs.
"""

from __future__ import annotations

import enum
import hashlib
import json
import os
import shutil
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graspforge.core.config import config_from_dict, config_to_dict, identity_dict
from graspforge.core.console import ProgressReporter, log
from graspforge.core.errors import ArtifactNotFoundError, GraspforgeError, InvalidInputError, StageFailedError
from graspforge.orchestration.executors import Executor, LocalExecutor
from graspforge.stages import get_stage
from graspforge.stages.base import Inputs, Stage
from graspforge.store.workspace import (
    PLAN_FILE,
    Artifact,
    Staging,
    Workspace,
    artifact_id,
    atomic_write_text,
    build_manifest,
    canonical_json,
    file_lock,
    hash_tree,
    sha256_file,
)


@dataclass(frozen=True)
class Shard:
    """Shard ``index`` of ``count`` (0-based): every ``count``-th unit starting at ``index``."""

    index: int
    count: int

    def __post_init__(self) -> None:
        if self.count < 1 or not 0 <= self.index < self.count:
            raise InvalidInputError(f"shard {self.index}/{self.count}: need 0 <= I < N")

    def select(self, units: list[str]) -> list[str]:
        return units[self.index :: self.count]

    @classmethod
    def parse(cls, text: str | None) -> Shard | None:
        """``I/N`` from the command line, else SLURM array variables, else no sharding."""
        if text:
            try:
                i, n = (int(x) for x in text.split("/"))
            except ValueError:
                raise InvalidInputError(f"--shard {text!r}: expected I/N, e.g. 0/4") from None
            return cls(i, n)
        task_id = os.environ.get("SLURM_ARRAY_TASK_ID")
        if task_id is not None:
            count = os.environ.get("SLURM_ARRAY_TASK_COUNT")
            if count is None:
                raise InvalidInputError("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not")
            offset = int(os.environ.get("SLURM_ARRAY_TASK_MIN", "0"))
            return cls(int(task_id) - offset, int(count))
        return None


def identity_params(stage: Stage, config: Any) -> dict[str, Any]:
    """What the artifact id hashes besides the inputs: content-relevant params and the code version."""
    return {**identity_dict(config), "code_version": stage.code_version}


def unit_seed(seed: int | None, unit: str) -> np.random.SeedSequence:
    """The unit's own seed: independent of executor, worker count and sharding."""
    key = int.from_bytes(hashlib.sha256(unit.encode()).digest()[:8], "little")
    return np.random.SeedSequence(entropy=0 if seed is None else seed, spawn_key=(key,))


@dataclass(frozen=True)
class UnitTask:
    """Everything a worker needs to run one unit (picklable)."""

    stage: Stage
    config: Any
    inputs: Inputs
    staging_path: Path
    unit: str
    seed: int | None


@dataclass(frozen=True)
class UnitOutcome:
    unit: str
    ok: bool
    skipped: bool = False
    error: str = ""
    elapsed_s: float = 0.0
    result: dict[str, Any] = field(default_factory=dict)


def run_unit_task(task: UnitTask) -> UnitOutcome:
    """Worker entry point: run one unit and commit it, or record why it failed."""
    staging = Staging(task.staging_path)
    if staging.is_done(task.unit):
        return UnitOutcome(task.unit, ok=True, skipped=True)
    start = time.perf_counter()
    with staging.unit_dir(task.unit) as tmp:
        try:
            result = task.stage.run_unit(task.config, task.inputs, task.unit, unit_seed(task.seed, task.unit), tmp)
        except GraspforgeError as exc:
            staging.fail_unit(task.unit, str(exc))
            return UnitOutcome(task.unit, ok=False, error=str(exc))
        except Exception as exc:  # a bug in the unit: keep the traceback for the log
            message = f"{type(exc).__name__}: {exc}"
            staging.fail_unit(task.unit, message)
            return UnitOutcome(task.unit, ok=False, error=message + "\n" + traceback.format_exc())
        elapsed = time.perf_counter() - start
        staging.commit_unit(task.unit, tmp, result, elapsed_s=elapsed)
    return UnitOutcome(task.unit, ok=True, elapsed_s=elapsed, result=result)


@dataclass
class Plan:
    """A resolved stage run: its id, inputs and units, before anything is written."""

    stage: Stage
    config: Any
    inputs: Inputs
    input_files: dict[str, str]
    artifact_id: str
    units: list[str]

    @property
    def params(self) -> dict[str, Any]:
        return config_to_dict(self.config)


def plan_stage(stage: Stage, config: Any, workspace: Workspace, input_ids: dict[str, str] | None = None) -> Plan:
    """Resolve inputs, hash input files and compute the artifact id (reads only)."""
    config = stage.bind(config, workspace, dict(input_ids or {}))
    check_references(stage, config, workspace)
    refs = dict(stage.input_refs(config))
    refs.update(input_ids or {})
    inputs = {name: workspace.resolve(ref) for name, ref in refs.items()}
    files = hash_input_files(stage.input_files(config))
    aid = artifact_id(stage.name, stage.schema_version, identity_params(stage, config),
                      {k: a.id for k, a in sorted(inputs.items())}, files)
    stage.validate(config, inputs)
    return Plan(stage, config, inputs, files, aid, stage.units(config, inputs))


def check_references(stage: Stage, config: Any, workspace: Workspace) -> None:
    """Resolve the stage's non-input references (``Stage.references``): ArtifactNotFoundError (exit 6) at once."""
    for ref in stage.references(config):
        workspace.resolve(ref)


def hash_input_files(paths: list[Path]) -> dict[str, str]:
    """``{name: sha256}`` of a stage's input files, named relative to the first file's folder."""
    files: dict[str, str] = {}
    base = Path(paths[0]).resolve().parent if paths else Path()
    for path in paths:
        name = os.path.relpath(Path(path).resolve(), base)
        try:
            files[Path(name).as_posix()] = sha256_file(path)
        except OSError as exc:
            raise InvalidInputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return files


class RunStatus(str, enum.Enum):
    """How a stage run ended."""

    BUILT = "built"  # every unit done and the artifact published
    UP_TO_DATE = "up to date"  # the artifact already existed; nothing ran
    SHARD_DONE = "shard done"  # this shard's units are done; other shards are not


@dataclass
class RunResult:
    """How a stage run ended: its status, artifact (None until published) and units run."""

    artifact: Artifact | None
    status: RunStatus
    artifact_id: str
    units_run: int = 0
    units_total: int = 0


def run_stage(stage: Stage, config: Any, workspace: Workspace, *, executor: Executor | None = None,
              shard: Shard | None = None, force: bool = False, input_ids: dict[str, str] | None = None,
              plan: Plan | None = None) -> RunResult:
    """Run (or resume) a stage into the workspace and publish its artifact when all units are done.

    ``plan``: a plan already made by ``plan_stage`` for this stage, config and inputs.
    """
    plan = plan or plan_stage(stage, config, workspace, input_ids)
    existing = workspace.find(stage.name, plan.artifact_id)
    if existing is not None and not force:
        return RunResult(existing, RunStatus.UP_TO_DATE, plan.artifact_id, 0, len(plan.units))
    staging = workspace.staging(stage.name, plan.artifact_id)
    if force and shard is None:
        shutil.rmtree(staging.path, ignore_errors=True)
    staging.path.mkdir(parents=True, exist_ok=True)
    write_plan(staging, plan, shard)
    started = time.time()
    selected = shard.select(plan.units) if shard else plan.units
    done = staging.done_units()
    todo = [u for u in selected if u not in done]
    executor = executor or LocalExecutor()
    if len(done & set(selected)):
        log.info("%s: resuming, %d of %d units already committed", stage.name, len(selected) - len(todo), len(selected))
    failures: list[UnitOutcome] = []
    tasks = [UnitTask(stage, plan.config, plan.inputs, staging.path, u, stage.seed(plan.config)) for u in todo]
    with ProgressReporter(f"{stage.name} {plan.artifact_id[:8]}", len(tasks)) as bar:
        for _, outcome in executor.map_unordered(run_unit_task, tasks):
            if not outcome.ok:
                failures.append(outcome)
                log.error("%s unit %s failed: %s", stage.name, outcome.unit, outcome.error.splitlines()[0])
                log.debug(outcome.error)
            bar.advance()
    if failures:
        first = failures[0]
        raise StageFailedError(f"{stage.name}: {len(failures)} of {len(tasks)} units failed "
                               f"(first: {first.unit}: {first.error.splitlines()[0]}); rerun to retry them")
    if shard is not None and set(plan.units) - staging.done_units():
        return RunResult(None, RunStatus.SHARD_DONE, plan.artifact_id, len(todo), len(plan.units))
    artifact = commit_artifact(plan, workspace, started=started, replace=force)
    return RunResult(artifact, RunStatus.BUILT, plan.artifact_id, len(todo), len(plan.units))


def write_plan(staging: Staging, plan: Plan, shard: Shard | None) -> None:
    """Record the run's config, inputs and units in staging, for ``artifacts commit`` and ``status``."""
    data = {
        "stage": plan.stage.name,
        "artifact_id": plan.artifact_id,
        "params": plan.params,
        "inputs": {k: a.id for k, a in sorted(plan.inputs.items())},
        "units": plan.units,
        "shard_count": shard.count if shard else None,
    }
    path = staging.path / PLAN_FILE
    if not path.exists():
        atomic_write_text(path, canonical_json(data))


def read_plan(staging: Staging) -> dict[str, Any]:
    """The recorded plan of an artifact under construction."""
    try:
        return json.loads((staging.path / PLAN_FILE).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ArtifactNotFoundError(f"{staging.path}: no readable run plan ({exc})") from None


def replan(workspace: Workspace, stage_name: str, artifact_id_: str) -> Plan:
    """Rebuild the Plan of a staged run from its recorded config (checks that the id still matches)."""
    stage = get_stage(stage_name)
    data = read_plan(workspace.staging(stage_name, artifact_id_))
    config = config_from_dict(stage.config_type, data["params"], f"{stage_name} plan")
    plan = plan_stage(stage, config, workspace, data["inputs"])
    if plan.artifact_id != artifact_id_:
        raise InvalidInputError(f"{stage_name}:{artifact_id_}: its inputs changed since the run began "
                                f"(now {plan.artifact_id}); rerun the stage")
    return plan


@dataclass
class StagingStatus:
    """Progress of one artifact under construction."""

    stage: str
    artifact_id: str
    total: int
    done: int
    failed: dict[str, str]
    missing: list[str]
    shard_count: int | None
    missing_shards: list[int]


def staging_status(workspace: Workspace) -> list[StagingStatus]:
    """Every unpublished run in the workspace: units done, failed, missing, and which shards to resubmit."""
    out = []
    base = workspace.root / ".staging"
    if not base.is_dir():
        return out
    for stage_dir in sorted(p for p in base.iterdir() if p.is_dir() and not p.name.startswith(".")):
        for run_dir in sorted(p for p in stage_dir.iterdir() if p.is_dir()):
            staging = Staging(run_dir)
            try:
                data = read_plan(staging)
            except ArtifactNotFoundError:
                continue
            units: list[str] = data["units"]
            done = staging.done_units()
            failed = staging.failed_units()
            missing = [u for u in units if u not in done]
            n = data.get("shard_count")
            shards = sorted({i % n for i, u in enumerate(units) if u not in done}) if n else []
            out.append(StagingStatus(stage_dir.name, run_dir.name, len(units), len(units) - len(missing),
                                     failed, missing, n, shards))
    return out


def commit_artifact(plan: Plan, workspace: Workspace, *, started: float | None = None,
                    replace: bool = False) -> Artifact:
    """Finalize and publish once every unit is committed (by the last shard, or ``artifacts commit``)."""
    stage = plan.stage
    staging = workspace.staging(stage.name, plan.artifact_id)
    with file_lock(staging.lock_path):
        existing = workspace.find(stage.name, plan.artifact_id)
        if existing is not None and not (replace and staging.path.exists()):
            return existing
        missing = [u for u in plan.units if not staging.is_done(u)]
        if missing:
            raise StageFailedError(f"{stage.name}:{plan.artifact_id}: {len(missing)} of {len(plan.units)} units "
                                   f"not committed yet (first missing: {missing[0]})")
        records = staging.unit_records(plan.units)
        final = stage.finalize(plan.config, plan.inputs, records, staging.path)
        committed = {rel: info for r in records.values() for rel, info in r.files.items()}
        files = hash_tree(staging.path, known=committed)
        unit_seconds = sum(r.elapsed_s for r in records.values())
        manifest = build_manifest(
            stage=stage.name,
            schema_version=stage.schema_version,
            artifact_id_=plan.artifact_id,
            params=plan.params,
            identity_params=identity_params(stage, plan.config),
            inputs={k: a.id for k, a in sorted(plan.inputs.items())},
            input_files=plan.input_files,
            seed=stage.seed(plan.config),
            files=files,
            counts=final.counts,
            summary=final.summary,
            tables=final.tables,
            units=len(plan.units),
            unit_seconds=unit_seconds,
            work_items=stage.work_items(plan.config, plan.inputs, plan.units),
            work_item=stage.work_item,
            started=started if started is not None else time.time(),
        )
        return workspace.publish(staging, manifest, replace=replace)

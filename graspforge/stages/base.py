"""What a stage is: the interface every ``graspforge/stages/<name>.py`` implements.

A stage is ``typed config + input artifacts -> output artifact``. Its work is split into
units (an object, a chunk of candidates, a scene) that run anywhere (local pool, Dask,
a SLURM array shard) and commit on their own; ``finalize`` then writes the artifact-level
tables from the units' results, in the driver, and the store publishes atomically. The
runner that does all this for any stage is ``graspforge.orchestration.runner``.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Generic, NamedTuple, TypeVar

import numpy as np

from graspforge.core.errors import InvalidInputError
from graspforge.store.workspace import Artifact, UnitRecord, Workspace

Inputs = dict[str, Artifact]
V = TypeVar("V")


@dataclass(frozen=True)
class SceneCounts:
    """The scenes a planned artifact's data stands on: scenes per split and objects per scene."""

    per_split: dict[str, int]
    objects_per_scene: int

    @property
    def total(self) -> int:
        return sum(self.per_split.values())


class WorkEstimate(NamedTuple):
    """A planned run's units and work items (counted in its stage's ``work_item``), and the scenes its data
    stands on (None: no scenes upstream, or not told)."""

    units: int
    items: int
    scenes: SceneCounts | None = None


#: ``Stage.estimate_work``'s inputs: the estimate of each input by input name.
Upstream = dict[str, WorkEstimate]


class Stage(ABC):
    """Base class of every stage. Subclasses are stateless; all state is in config and inputs."""

    name: ClassVar[str]
    schema_version: ClassVar[int]
    config_type: ClassVar[type]
    #: Heavy stages accept ``--shard I/N`` and SLURM array variables.
    shardable: ClassVar[bool] = False
    #: Bumped when the stage's code changes what it writes for the same parameters (e.g. a
    #: generator or protocol change); part of the artifact id, unlike the package version.
    code_version: ClassVar[int] = 1
    #: What ``work_items`` counts (a manifest records it; a measured rate is per this item).
    work_item: ClassVar[str] = "unit"

    def bind(self, config: Any, workspace: Workspace, input_ids: dict[str, str]) -> Any:
        """Fill workspace-dependent defaults that do not change content (e.g. cache folders).

        ``input_ids`` are the input artifacts a pipeline chose (input name -> id); they take
        precedence over the config's own references.
        """
        return config

    def input_refs(self, config: Any) -> dict[str, str]:
        """Artifact references this run reads, by input name (e.g. ``{"objects": "objects:latest"}``)."""
        return {}

    def references(self, config: Any) -> list[str]:
        """Artifact references the run reads that are not inputs (e.g. evaluate's ``--compare`` reference):
        they must resolve before any work starts, but do not change the artifact."""
        return []

    def input_files(self, config: Any) -> list[Path]:
        """Plain files this run reads; their content hashes are part of the artifact id."""
        return []

    def validate(self, config: Any, inputs: Inputs) -> None:
        """Check everything that can be checked before any file is written (raise InvalidInputError)."""

    @abstractmethod
    def units(self, config: Any, inputs: Inputs) -> list[str]:
        """Keys of the units of work, in a deterministic order; each is a filesystem-safe name."""

    @abstractmethod
    def run_unit(self, config: Any, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> dict[str, Any]:
        """Do one unit: write its files under ``out`` (artifact-relative layout); return JSON-able results."""

    @abstractmethod
    def finalize(self, config: Any, inputs: Inputs, units: dict[str, UnitRecord], out: Path) -> FinalizeResult:
        """Write artifact-level files under ``out`` from the units' results; return counts and summary."""

    def seed(self, config: Any) -> int | None:
        return getattr(config, "seed", None)

    def work_items(self, config: Any, inputs: Inputs, units: list[str]) -> int:
        """How much work ``units`` are, in the stage's natural item (objects, candidates, scenes).

        Recorded in the manifest with the measured unit seconds, so ``run --dry-run`` can
        estimate core-hours of a new run from the throughput of past ones.
        """
        return len(units)

    def estimate_work(self, config: Any, upstream: Upstream) -> tuple[int, int] | None:
        """(units, work items) of a run whose inputs are not built yet, from its inputs' own estimates by
        input name; None when it cannot be told (used by ``run --dry-run``)."""
        return None

    def scene_counts(self, config: Any) -> SceneCounts | None:
        """The scenes this stage makes, from its config alone (None: it makes none; ``run --dry-run``
        hands them to the estimates downstream)."""
        return None

    def verdict(self, config: Any, manifest: dict[str, Any], workspace: Workspace) -> None:
        """After a published run, raise a ``GraspforgeError`` to make the command exit non-zero (a gate,
        e.g. evaluate's ``--compare``); the artifact stays published. Default: nothing to check."""

    def render_summary(self, manifest: dict[str, Any]) -> Any:
        """A rich renderable of the manifest's ``summary`` for ``artifacts show`` (None: nothing extra)."""
        return None

    def headline(self, manifest: dict[str, Any], path: Path) -> Any:
        """A short rich renderable of the result a pipeline ending in this stage prints last (the artifact
        at ``path``; None: nothing)."""
        return None


@dataclass
class FinalizeResult:
    """What ``Stage.finalize`` reports for the manifest."""

    counts: dict[str, Any]
    summary: dict[str, Any] = field(default_factory=dict)
    tables: dict[str, int] = field(default_factory=dict)


class WorkerCache(Generic[V]):
    """What the units of a stage share in one worker process: values that do not change from unit to unit
    (readers, prebuilt geometry), made on a unit's first use and kept for the process's next units.

    A stage holds one as a class attribute (instances travel to workers pickled; the class does not). Keys
    name everything the value depends on (``artifact_key`` for inputs: an id names immutable content);
    the ``size`` most recently used values are kept.
    """

    def __init__(self, size: int = 1) -> None:
        self.size = size
        self._values: OrderedDict[Hashable, V] = OrderedDict()

    def get(self, key: Hashable, make: Callable[[], V]) -> V:
        """The value of ``key``, made with ``make()`` when this process has none."""
        if key in self._values:
            self._values.move_to_end(key)
        else:
            self._values[key] = make()
            while len(self._values) > self.size:
                self._values.popitem(last=False)
        return self._values[key]


def artifact_key(*artifacts: Artifact) -> tuple[tuple[str, str], ...]:
    """A ``WorkerCache`` key part for input artifacts: each one's id and folder."""
    return tuple((a.id, str(a.path)) for a in artifacts)


def inherit_inputs(config: Any, workspace: Workspace, input_ids: dict[str, str],
                   links: tuple[tuple[str, str, str], ...]) -> Any:
    """Fill empty input references of ``config`` from the manifests of its other inputs.

    Each link ``(name, via, stage)``: when the config field ``name`` is empty and no pipeline chose
    that input, it becomes ``stage:<id>``, the ``name`` input of the artifact that input ``via``
    refers to (e.g. ``("objects", "scenes", "objects")``: the objects the scenes were built from).
    Links apply in order, so one may go through an input an earlier link filled.
    """
    for name, via, stage in links:
        if getattr(config, name) or name in input_ids:
            continue
        artifact = workspace.resolve(input_ids.get(via, getattr(config, via)))
        found = artifact.inputs.get(name)
        if not found:
            raise InvalidInputError(f"{artifact.ref}: its manifest names no {name!r} input; pass {name}=REF")
        config = dataclasses.replace(config, **{name: f"{stage}:{found}"})
    return config

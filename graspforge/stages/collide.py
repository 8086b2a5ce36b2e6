"""Stage ``collide``: object grasps moved into each scene and filtered by collision (paper §IV-B).

Inputs: a ``scene-build`` artifact (``scenes``) and a ``simulate`` artifact (``grasps``) of the same
object library; the simulate run's ``candidates`` (grasp points, depths) are found through its
manifest. Per scene object, its valid grasps (the simulate run's ``valid_criterion`` unless
``criterion`` is given) go through ``graspforge.hand.grasp_filter.SceneGraspFilter``: moved by the
object's resting pose and checked against the other objects (grown by ``margin_m``) and the table at
the pre-grasp, open and final hand, on the fingers' way from open to final (``closing_poses``), and
along the open hand's straight approach (the grasped object too, within ``approach_tolerance_m``).
Units are blocks of scenes; a worker reads each object once for all its units (``SceneLibrary``).
Outputs and counts: ``graspforge.artifacts.scene_grasps`` and docs/collide.md.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pyarrow.compute as pc

from graspforge.artifacts.base import column_array, table_version, write_table
from graspforge.artifacts.candidates import CandidatesReader
from graspforge.artifacts.grasps import Criterion, GraspsReader
from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scene_grasps import (
    COLLIDE_SCENES_DIR,
    COLLIDE_SCENES_TABLE,
    GRASP_POINTS_DIR,
    GRASP_POINTS_TABLE,
    REMOVAL_REASONS,
    SCENE_GRASPS_DIR,
    SCENE_GRASPS_TABLE,
    scene_columns,
    table_file,
)
from graspforge.artifacts.scenes import ScenesReader
from graspforge.core.errors import InvalidInputError
from graspforge.hand import load_hand
from graspforge.hand.grasp_filter import ObjectGrasps, PlacedObject, SceneGraspFilter
from graspforge.hand.scene_collision import ConvexObject
from graspforge.scene.types import Scene
from graspforge.stages.base import FinalizeResult, Inputs, Stage, Upstream, WorkerCache, artifact_key, inherit_inputs
from graspforge.store.workspace import UnitRecord, Workspace, sha256_file


@dataclass
class CollideConfig:
    """Parameters of the collide stage."""

    scenes: str = field(default="scene-build:latest", metadata={
        "identity": False, "help": "The scene-build artifact whose scenes receive the grasps."})
    grasps: str = field(default="simulate:latest", metadata={
        "identity": False, "help": "The simulate artifact of the scenes' objects."})
    candidates: str = field(default="", metadata={
        "identity": False, "help": "The sample artifact of those grasps; empty: the one the simulate run read."})
    objects: str = field(default="", metadata={
        "identity": False, "help": "The objects artifact; empty: the one the scenes were built from."})
    hand: str = field(default="hit_dlr2", metadata={"help": "The hand (spec name or YAML path)."})
    criterion: Criterion | None = field(default=None, metadata={
        "help": "Which object grasps are moved into scenes; not given: the simulate run's valid_criterion."})
    margin_m: float = field(default=0.002, metadata={
        "help": "Clearance the hand keeps from the other objects, m (the table must not be penetrated)."})
    pregrasp_m: float = field(default=0.05, metadata={
        "help": "Back-off of the pre-grasp pose along the approach axis, m."})
    approach_step_m: float = field(default=0.005, metadata={
        "help": "Largest spacing of the open-hand poses checked on the approach from the pre-grasp pose, m."})
    closing_poses: int = field(default=4, metadata={
        "help": "Hand configurations checked against the table and the other objects on the closing, evenly spaced "
                "from the open pose to the final joint angles at the wrist pose (0: the two ends only)."})
    approach_tolerance_m: float = field(default=0.002, metadata={
        "help": "How deep the open hand may penetrate the grasped object on the approach, m (sample's "
                "penetration_tolerance_m at the wrist pose)."})
    scenes_per_unit: int = field(default=16, metadata={
        "help": "Scenes per unit of work."})

    def __post_init__(self) -> None:
        if min(self.margin_m, self.pregrasp_m, self.closing_poses) < 0:
            raise ValueError("margin_m, pregrasp_m and closing_poses must be >= 0")
        if self.approach_step_m <= 0 or self.approach_tolerance_m < 0:
            raise ValueError("approach_step_m must be > 0 and approach_tolerance_m >= 0")
        if self.scenes_per_unit < 1:
            raise ValueError(f"scenes_per_unit must be >= 1, got {self.scenes_per_unit}")
        if self.criterion is not None:
            self.criterion = Criterion(self.criterion)


class CollideStage(Stage):
    name = "collide"
    work_item = "scene"
    schema_version = 1
    code_version = 4
    config_type = CollideConfig
    shardable = True
    _libraries: ClassVar[WorkerCache[SceneLibrary]] = WorkerCache()

    def bind(self, config: CollideConfig, workspace: Workspace, input_ids: dict[str, str]) -> CollideConfig:
        return inherit_inputs(config, workspace, input_ids, (("candidates", "grasps", "sample"),
                                                             ("objects", "scenes", "objects")))

    def input_refs(self, config: CollideConfig) -> dict[str, str]:
        return {"scenes": config.scenes, "grasps": config.grasps, "candidates": config.candidates,
                "objects": config.objects}

    def input_files(self, config: CollideConfig) -> list[Path]:
        return [Path(load_hand(config.hand).source)]

    def validate(self, config: CollideConfig, inputs: Inputs) -> None:
        scenes, grasps = ScenesReader(inputs["scenes"]), GraspsReader(inputs["grasps"])
        candidates = CandidatesReader(inputs["candidates"])
        if grasps.candidates_id != candidates.artifact.id:
            raise InvalidInputError(f"{grasps.ref}: simulated from sample:{str(grasps.candidates_id)[:12]}, "
                                    f"not from the given {candidates.ref}")
        objects_id = inputs["objects"].id
        for reader, built_from in ((scenes, scenes.objects_id), (candidates, candidates.objects_id)):
            if built_from != objects_id:
                raise InvalidInputError(f"{reader.ref}: built from objects:{str(built_from)[:12]}, "
                                        f"not from the given objects:{objects_id[:12]}")
        spec = Path(load_hand(config.hand).source)
        if candidates.hand_spec_sha256(spec.name) != sha256_file(spec):
            raise InvalidInputError(f"{candidates.ref}: sampled with another hand spec than {spec.name}")
        criterion_of(config, inputs)
        self.grasp_filter(config)

    def grasp_filter(self, config: CollideConfig) -> SceneGraspFilter:
        """The filter of ``config`` (refuses an approach tolerance that shrinks a hand primitive away)."""
        return SceneGraspFilter(load_hand(config.hand), margin=config.margin_m, pregrasp=config.pregrasp_m,
                                approach_step=config.approach_step_m, approach_tolerance=config.approach_tolerance_m,
                                closing_poses=config.closing_poses)

    def units(self, config: CollideConfig, inputs: Inputs) -> list[str]:
        n = len(ScenesReader(inputs["scenes"]).scene_ids())
        return [f"{b:05d}" for b in range(math.ceil(n / config.scenes_per_unit))]

    def work_items(self, config: CollideConfig, inputs: Inputs, units: list[str]) -> int:
        """Scenes in ``units``."""
        n = len(ScenesReader(inputs["scenes"]).scene_ids())
        return sum(min(config.scenes_per_unit, n - int(u) * config.scenes_per_unit) for u in units)

    def estimate_work(self, config: CollideConfig, upstream: Upstream) -> tuple[int, int] | None:
        if "scenes" not in upstream:
            return None
        scenes = upstream["scenes"].items
        return math.ceil(scenes / config.scenes_per_unit), scenes

    def run_unit(self, config: CollideConfig, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> dict[str, Any]:
        library = self.library(config, inputs)
        ids = library.scenes.scene_ids()[int(unit) * config.scenes_per_unit:][: config.scenes_per_unit]
        keep = self.grasp_filter(config)
        columns: dict[str, list[dict[str, Any]]] = {"grasps": [], "points": [], "scenes": []}
        totals: Counter = Counter(checks=0)
        for scene_id in ids:
            scene = library.scenes.scene(scene_id)
            found = keep(library.placed(scene), tuple(scene.table_size_m[:2]))
            columns["grasps"].append({"scene_id": [scene_id] * found.counts["kept"], **found.grasps})
            columns["points"].append({"scene_id": [scene_id] * len(found.points.get("point_index", [])),
                                      **found.points})
            columns["scenes"].append({"scene_id": [scene_id], **{k: [v] for k, v in found.counts.items()}})
            totals.update(found.counts)
            totals["checks"] += found.checks
        for folder, key, schema in ((SCENE_GRASPS_DIR, "grasps", SCENE_GRASPS_TABLE),
                                    (GRASP_POINTS_DIR, "points", GRASP_POINTS_TABLE),
                                    (COLLIDE_SCENES_DIR, "scenes", COLLIDE_SCENES_TABLE)):
            write_table(out / table_file(folder, unit), scene_columns(columns[key], schema), schema)
        return {"scenes": len(ids), **totals}

    def library(self, config: CollideConfig, inputs: Inputs) -> SceneLibrary:
        """This worker's ``SceneLibrary`` of ``inputs`` (made by its first unit)."""
        criterion = criterion_of(config, inputs)
        key = (criterion, *artifact_key(*(inputs[n] for n in ("scenes", "objects", "grasps", "candidates"))))
        return self._libraries.get(key, lambda: SceneLibrary(inputs, criterion))

    def finalize(self, config: CollideConfig, inputs: Inputs, units: dict[str, UnitRecord],
                 out: Path) -> FinalizeResult:
        totals: Counter = Counter()
        for record in units.values():
            totals.update(record.result)
        grasps_in = totals["grasps_in"]
        counts = {k: totals[k] for k in ("scenes", "grasps_in", "kept", "checks")}
        summary = {
            "criterion": criterion_of(config, inputs).value,
            "removed": {r: totals[r] for r in REMOVAL_REASONS},
            "kept_fraction": totals["kept"] / grasps_in if grasps_in else 0.0,
            "objects_without_grasps": totals["objects_without_grasps"],
        }
        return FinalizeResult(counts=counts, summary=summary, tables={
            "scene_grasps": table_version(SCENE_GRASPS_TABLE), "grasp_points": table_version(GRASP_POINTS_TABLE),
            "collide_scenes": table_version(COLLIDE_SCENES_TABLE)})

    def render_summary(self, manifest: dict[str, Any]) -> Any:
        from rich.table import Table

        counts, summary = manifest.get("counts", {}), manifest.get("summary", {})
        table = Table("", "grasps", title=f"scene grasps ({summary.get('criterion', '?')} object grasps)",
                      title_justify="left", box=None)
        table.add_row("moved into scenes", f"{counts.get('grasps_in', 0):,}")
        for reason, n in summary.get("removed", {}).items():
            table.add_row(f"removed: {reason.replace('_', ' hits ')}", f"{n:,}")
        table.add_row("kept", f"{counts.get('kept', 0):,}", style="bold")
        return table


def criterion_of(config: CollideConfig, inputs: Inputs) -> Criterion:
    """The criterion of the grasps moved into scenes: the config's, else the simulate run's."""
    return GraspsReader(inputs["grasps"]).valid_criterion if config.criterion is None else config.criterion


class SceneLibrary:
    """The inputs a worker's units share: the readers, and per object (made on first use) its convex parts
    as FCL shapes and its valid grasps (``ObjectGrasps``, object frame)."""

    def __init__(self, inputs: Inputs, criterion: Criterion) -> None:
        self.scenes = ScenesReader(inputs["scenes"])
        self.objects = ObjectsReader(inputs["objects"])
        self.grasps = GraspsReader(inputs["grasps"])
        self.candidates = CandidatesReader(inputs["candidates"])
        self.criterion = criterion
        self._simulated = set(self.grasps.object_ids)
        self._objects: dict[str, tuple[ConvexObject, ObjectGrasps | None]] = {}

    def placed(self, scene: Scene) -> list[PlacedObject]:
        """The scene's objects with their shapes and grasps."""
        return [PlacedObject(p.instance, p.object_id, p.matrix, *self.object(p.object_id)) for p in scene.objects]

    def object(self, object_id: str) -> tuple[ConvexObject, ObjectGrasps | None]:
        """The object's convex parts as FCL shapes, and its valid grasps under the criterion (None when the
        simulate artifact has none of it)."""
        if object_id not in self._objects:
            self._objects[object_id] = (ConvexObject.from_parts(self.objects.parts(object_id)),
                                        self._load(object_id) if object_id in self._simulated else None)
        return self._objects[object_id]

    def _load(self, object_id: str) -> ObjectGrasps:
        cand = self.candidates.candidates(object_id, ["candidate", "point_index", "type_index", "depth_m", "point"])
        columns = ["candidate", "robust", "wrist_pos", "wrist_quat", "theta", "wrist_shift"]
        sim = self.grasps.grasps(object_id, list(dict.fromkeys([self.criterion.value, *columns])))
        if sim.num_rows != cand.num_rows:
            raise InvalidInputError(f"{self.grasps.ref}: {sim.num_rows} grasps of {object_id}, "
                                    f"but {cand.num_rows} candidates in {self.candidates.ref}")
        valid = column_array(sim, self.criterion.value)
        rows = np.flatnonzero(valid)
        sim = sim.take(rows)
        if not pc.all(pc.equal(cand.column("candidate").take(rows), sim.column("candidate"))).as_py() and len(rows):
            raise InvalidInputError(f"{self.grasps.ref}: grasps of {object_id} are not in the candidates' order")
        return ObjectGrasps.from_simulated({name: column_array(cand, name) for name in cand.column_names}, valid,
                                           {name: column_array(sim, name) for name in sim.column_names})

"""Stage ``scene-build``: cluttered scenes of objects settled on a table (paper §IV-B).

Input: an ``objects`` artifact. Each scene draws ``objects_per_scene`` distinct objects of one
split (train scenes from the train split, test scenes from the test split), drops them from
collision-free random poses over the drop square and settles them in MuJoCo
(``graspforge.scene.settle``), removing and counting objects that fall off, end outside the
workspace or never come to rest. A unit is a block of ``block_size`` scenes of one split, keyed
``<split>.<block:05d>``; scene k's seed derives from (seed, split, k) only, so a scene is the same
whatever the shard, worker or block size. Tables: ``graspforge.artifacts.scenes``; docs/scenes.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graspforge.artifacts.base import table_version, write_table
from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scenes import SCENE_OBJECTS_DIR, SCENE_OBJECTS_TABLE, SCENES_DIR, SCENES_TABLE
from graspforge.core.errors import InvalidInputError
from graspforge.scene import FIRST_OBJECT
from graspforge.scene.settle import REMOVAL_REASONS, Drop, SceneSimulator, Settle, Table
from graspforge.sim.model import SimObject
from graspforge.stages.base import FinalizeResult, Inputs, SceneCounts, Stage, Upstream
from graspforge.store.workspace import UnitRecord

SPLITS = ("train", "test")
#: Largest scene: segmentation labels are uint8 (0 background, 1 table, 2.. objects).
MAX_OBJECTS = 255 - FIRST_OBJECT


@dataclass
class SceneBuildConfig:
    """Parameters of the scene-build stage."""

    objects: str = field(default="objects:latest", metadata={
        "identity": False, "help": "The objects artifact the scenes draw from."})
    train_scenes: int = field(default=5000, metadata={"help": "Scenes drawn from the train split (paper: 5,000)."})
    test_scenes: int = field(default=100, metadata={"help": "Scenes drawn from the test split."})
    objects_per_scene: int = field(default=10, metadata={"help": "Objects dropped per scene (paper: 10)."})
    object_ids: list[str] = field(default_factory=list, metadata={
        "help": "Draw only from these objects (each split from its own among them); empty: the whole split."})
    block_size: int = field(default=16, metadata={"help": "Scenes per unit of work."})
    seed: int = field(default=0, metadata={"help": "Seed; scene k of a split derives its own from (seed, split, k)."})
    table: Table = field(default_factory=Table, metadata={"help": "The table."})
    drop: Drop = field(default_factory=Drop, metadata={"help": "Start poses of the dropped objects."})
    settle: Settle = field(default_factory=Settle, metadata={"help": "Physics and rest thresholds of settling."})

    def __post_init__(self) -> None:
        if self.train_scenes < 0 or self.test_scenes < 0 or self.train_scenes + self.test_scenes < 1:
            raise ValueError("train_scenes and test_scenes must be >= 0, with at least one scene")
        if not 1 <= self.objects_per_scene <= MAX_OBJECTS:
            raise ValueError(f"objects_per_scene must be in 1..{MAX_OBJECTS}, got {self.objects_per_scene}")
        if self.block_size < 1:
            raise ValueError(f"block_size must be >= 1, got {self.block_size}")


def _pool(reader: ObjectsReader, split: str, object_ids: list[str]) -> list[str]:
    """The objects a scene of ``split`` draws from: the split, or its members among ``object_ids``."""
    wanted = set(object_ids)
    return [o for o in reader.split(split) if not wanted or o in wanted]


def scene_id(split: str, index: int) -> str:
    """The id of scene ``index`` of ``split`` (e.g. ``train_00042``)."""
    return f"{split}_{index:05d}"


def scene_rng(seed: int, split: str, index: int) -> np.random.Generator:
    """The random generator of one scene: a function of (seed, split, index) only."""
    return np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(SPLITS.index(split), index)))


class SceneBuildStage(Stage):
    name = "scene-build"
    work_item = "scene"
    schema_version = 1
    config_type = SceneBuildConfig
    shardable = True

    def input_refs(self, config: SceneBuildConfig) -> dict[str, str]:
        return {"objects": config.objects}

    def validate(self, config: SceneBuildConfig, inputs: Inputs) -> None:
        reader = ObjectsReader(inputs["objects"])
        unknown = sorted(set(config.object_ids) - set(reader.ids))
        if unknown:
            raise InvalidInputError(f"{reader.ref}: no object {unknown[0]!r} (object_ids)")
        for split, count in self._counts(config).items():
            have = len(_pool(reader, split, config.object_ids))
            if count and have < config.objects_per_scene:
                raise InvalidInputError(f"{reader.ref}: the {split} split has {have} objects, fewer than "
                                        f"objects_per_scene={config.objects_per_scene}")

    @staticmethod
    def _counts(config: SceneBuildConfig) -> dict[str, int]:
        return {"train": config.train_scenes, "test": config.test_scenes}

    def units(self, config: SceneBuildConfig, inputs: Inputs) -> list[str]:
        return [f"{split}.{b:05d}" for split, n in self._counts(config).items()
                for b in range(math.ceil(n / config.block_size))]

    def _scene_range(self, config: SceneBuildConfig, unit: str) -> tuple[str, range]:
        split, block = unit.split(".")
        start = int(block) * config.block_size
        return split, range(start, min(start + config.block_size, self._counts(config)[split]))

    def work_items(self, config: SceneBuildConfig, inputs: Inputs, units: list[str]) -> int:
        """Scenes in ``units``."""
        return sum(len(self._scene_range(config, u)[1]) for u in units)

    def estimate_work(self, config: SceneBuildConfig, upstream: Upstream) -> tuple[int, int]:
        units = sum(math.ceil(n / config.block_size) for n in self._counts(config).values())
        return units, config.train_scenes + config.test_scenes

    def scene_counts(self, config: SceneBuildConfig) -> SceneCounts:
        return SceneCounts(self._counts(config), config.objects_per_scene)

    def run_unit(self, config: SceneBuildConfig, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> dict[str, Any]:
        split, indices = self._scene_range(config, unit)
        reader = ObjectsReader(inputs["objects"])
        pool = _pool(reader, split, config.object_ids)
        scenes: list[dict[str, Any]] = []
        objects: list[dict[str, Any]] = []
        for k in indices:
            scene_row, object_rows = build_scene(config, reader, pool, split, k)
            scenes.append(scene_row)
            objects.extend(object_rows)
        name = unit.replace(".", "-")
        write_table(out / SCENES_DIR / f"{name}.parquet", _columns(scenes, SCENES_TABLE), SCENES_TABLE)
        write_table(out / SCENE_OBJECTS_DIR / f"{name}.parquet", _columns(objects, SCENE_OBJECTS_TABLE),
                    SCENE_OBJECTS_TABLE)
        return {
            "scenes": len(scenes),
            "objects": len(objects),
            "dropped": sum(r["n_dropped"] for r in scenes),
            "removed": {r: sum(s[r] for s in scenes) for r in REMOVAL_REASONS},
            "unsettled": sum(not s["settled"] for s in scenes),
            "sim_time_s": sum(s["sim_time_s"] for s in scenes),
            "max_penetration_m": max((s["max_penetration_m"] for s in scenes), default=0.0),
        }

    def finalize(self, config: SceneBuildConfig, inputs: Inputs, units: dict[str, UnitRecord],
                 out: Path) -> FinalizeResult:
        results = [units[k].result for k in sorted(units)]
        scenes = sum(r["scenes"] for r in results)
        removed = {reason: sum(r["removed"][reason] for r in results) for reason in REMOVAL_REASONS}
        counts = {
            "scenes": scenes,
            "train_scenes": config.train_scenes,
            "test_scenes": config.test_scenes,
            "objects": sum(r["objects"] for r in results),
            "dropped": sum(r["dropped"] for r in results),
            **removed,
        }
        summary = {
            "removed": removed,
            "unsettled_scenes": sum(r["unsettled"] for r in results),
            "mean_objects_per_scene": counts["objects"] / scenes if scenes else 0.0,
            "mean_sim_time_s": sum(r["sim_time_s"] for r in results) / scenes if scenes else 0.0,
            "max_penetration_m": max((r["max_penetration_m"] for r in results), default=0.0),
        }
        tables = {"scenes": table_version(SCENES_TABLE), "scene_objects": table_version(SCENE_OBJECTS_TABLE)}
        return FinalizeResult(counts=counts, summary=summary, tables=tables)

    def render_summary(self, manifest: dict[str, Any]) -> Any:
        from rich.table import Table as RichTable

        summary = manifest.get("summary", {})
        table = RichTable("", "", title="scenes", title_justify="left", box=None, show_header=False)
        table.add_row("objects per scene (mean)", f"{summary.get('mean_objects_per_scene', 0.0):.2f}")
        for reason, n in summary.get("removed", {}).items():
            table.add_row(f"removed: {reason.replace('_', ' ')}", f"{n:,}")
        table.add_row("scenes not settled again after the last removal", f"{summary.get('unsettled_scenes', 0):,}")
        table.add_row("simulated time per scene (mean, s)", f"{summary.get('mean_sim_time_s', 0.0):.2f}")
        table.add_row("deepest contact (mm)", f"{1000 * summary.get('max_penetration_m', 0.0):.2f}")
        return table


_SIM_OBJECTS: dict[tuple[str, str], SimObject] = {}


def _sim_object(reader: ObjectsReader, object_id: str) -> SimObject:
    """The object as simulated (kept per process: scenes share objects)."""
    key = (reader.artifact.id, object_id)
    if key not in _SIM_OBJECTS:
        _SIM_OBJECTS[key] = SimObject.from_record(reader.object(object_id))
    return _SIM_OBJECTS[key]


def build_scene(config: SceneBuildConfig, reader: ObjectsReader, pool: list[str], split: str,
                index: int) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Draw, drop and settle scene ``index`` of ``split``: its scenes row and its kept objects' rows."""
    rng = scene_rng(config.seed, split, index)
    drawn = [pool[i] for i in rng.choice(len(pool), size=config.objects_per_scene, replace=False)]
    sid = scene_id(split, index)
    simulator = SceneSimulator([_sim_object(reader, o) for o in drawn], config.table, config.settle, name=sid)
    result = simulator.settle(simulator.drop_poses(rng, config.drop))
    objects = []
    for i in np.flatnonzero(result.kept):
        pose = result.poses[i]
        quat = pose[3:] / np.linalg.norm(pose[3:])
        objects.append({"scene_id": sid, "instance": FIRST_OBJECT + len(objects), "object_id": drawn[i],
                        "position_m": pose[:3].tolist(), "quat_wxyz": quat.tolist(),
                        "resting_height_m": float(pose[2])})
    size = [float(v) for v in config.table.size_m]
    scene = {"scene_id": sid, "split": split, "scene_index": index, "table_size_m": size,
             "table_position_m": [0.0, 0.0, -size[2] / 2], "table_quat_wxyz": [1.0, 0.0, 0.0, 0.0],
             "n_dropped": len(drawn), "n_objects": len(objects), **result.removed(), "settled": result.settled,
             "passes": result.passes, "sim_time_s": result.time_s, "steps": result.steps,
             "max_penetration_m": result.max_penetration_m}
    return scene, objects


def _columns(rows: list[dict[str, Any]], schema: Any) -> dict[str, list[Any]]:
    return {f.name: [r[f.name] for r in rows] for f in schema}

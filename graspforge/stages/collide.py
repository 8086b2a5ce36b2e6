"""Stage ``collide``: object grasps moved into each scene and filtered by collision (paper §IV-B).

Inputs: a ``scene-build`` artifact (``scenes``) and a ``simulate`` artifact (``grasps``) of the same
object library; the simulate run's ``candidates`` (grasp points, depths) are found through its
manifest. Per scene object, its valid grasps (the simulate run's criterion, ``robust`` by default)
are moved by the object's resting pose and checked, in this order, against the other objects
(grown by ``margin_m``) and the table: the open hand at a pre-grasp pose backed off along the
approach, the open hand at the wrist pose, and the hand at its final θ. Checks run in batches on
prebuilt FCL shapes (``graspforge.hand.scene_collision``). Units are blocks of scenes; outputs and
counts: ``graspforge.artifacts.scene_grasps`` and docs/collide.md.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from graspforge.artifacts.base import table_version, write_table
from graspforge.artifacts.candidates import CandidatesReader
from graspforge.artifacts.grasps import GraspsReader
from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scene_grasps import (
    COLLIDE_SCENES_DIR,
    COLLIDE_SCENES_TABLE,
    GRASP_POINTS_DIR,
    GRASP_POINTS_TABLE,
    POSES,
    REMOVAL_REASONS,
    SCENE_GRASPS_DIR,
    SCENE_GRASPS_TABLE,
    table_file,
)
from graspforge.artifacts.scenes import Placement, Scene, ScenesReader
from graspforge.errors import InvalidInputError
from graspforge.hand import HandSpec, load_hand
from graspforge.hand.scene_collision import FREE, TABLE, ConvexObject, SceneCollider
from graspforge.stage import FinalizeResult, Inputs, Stage, inherit_inputs
from graspforge.store import UnitRecord, Workspace, sha256_file
from graspforge.transforms import matrix_to_quat, quat_to_matrix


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
    criterion: str = field(default="", metadata={
        "help": "Object grasps moved into scenes: robust | success; empty: the simulate run's valid_criterion."})
    margin_m: float = field(default=0.002, metadata={
        "help": "Clearance the hand keeps from the other objects, m (the table must not be penetrated)."})
    pregrasp_m: float = field(default=0.05, metadata={
        "help": "Back-off of the pre-grasp pose along the approach axis, m."})
    scenes_per_unit: int = field(default=16, metadata={
        "help": "Scenes per unit of work (each unit reads its objects once)."})

    def __post_init__(self) -> None:
        if self.margin_m < 0 or self.pregrasp_m < 0:
            raise ValueError("margin_m and pregrasp_m must be >= 0")
        if self.scenes_per_unit < 1:
            raise ValueError(f"scenes_per_unit must be >= 1, got {self.scenes_per_unit}")
        if self.criterion not in ("", "robust", "success"):
            raise ValueError(f"criterion must be robust, success or empty, got {self.criterion!r}")


class CollideStage(Stage):
    name = "collide"
    schema_version = 1
    #: 2: a re-centred grasp (simulate code_version 6) gets the point and depth of its moved wrist.
    code_version = 2
    config_type = CollideConfig
    shardable = True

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

    def units(self, config: CollideConfig, inputs: Inputs) -> list[str]:
        n = len(ScenesReader(inputs["scenes"]).scene_ids())
        return [f"{b:05d}" for b in range(math.ceil(n / config.scenes_per_unit))]

    def work_items(self, config: CollideConfig, inputs: Inputs, units: list[str]) -> int:
        """Scenes in ``units``."""
        n = len(ScenesReader(inputs["scenes"]).scene_ids())
        return sum(min(config.scenes_per_unit, n - int(u) * config.scenes_per_unit) for u in units)

    def estimate_work(self, config: CollideConfig, upstream: dict[str, tuple[int, int]]) -> tuple[int, int] | None:
        if "scenes" not in upstream:
            return None
        scenes = upstream["scenes"][1]
        return math.ceil(scenes / config.scenes_per_unit), scenes

    def run_unit(self, config: CollideConfig, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> dict[str, Any]:
        scenes_reader = ScenesReader(inputs["scenes"])
        ids = scenes_reader.scene_ids()[int(unit) * config.scenes_per_unit:][: config.scenes_per_unit]
        library = ObjectGrasps(config, inputs, load_hand(config.hand))
        columns: dict[str, list[dict[str, Any]]] = {"grasps": [], "points": [], "scenes": []}
        checks = 0
        for scene_id in ids:
            grasps, points, counts, n_checks = collide_scene(scenes_reader.scene(scene_id), library, config)
            columns["grasps"].append(grasps)
            columns["points"].append(points)
            columns["scenes"].append(counts)
            checks += n_checks
        for folder, key, schema in ((SCENE_GRASPS_DIR, "grasps", SCENE_GRASPS_TABLE),
                                    (GRASP_POINTS_DIR, "points", GRASP_POINTS_TABLE),
                                    (COLLIDE_SCENES_DIR, "scenes", COLLIDE_SCENES_TABLE)):
            write_table(out / table_file(folder, unit), _concat(columns[key], schema), schema)
        totals = Counter()
        for counts in columns["scenes"]:
            totals.update({k: int(v[0]) for k, v in counts.items() if k != "scene_id"})
        return {"scenes": len(ids), "checks": checks, **totals}

    def finalize(self, config: CollideConfig, inputs: Inputs, units: dict[str, UnitRecord],
                 out: Path) -> FinalizeResult:
        totals: Counter = Counter()
        for record in units.values():
            totals.update(record.result)
        grasps_in = totals["grasps_in"]
        counts = {"scenes": totals["scenes"], "grasps_in": grasps_in, "kept": totals["kept"],
                  "checks": totals["checks"]}
        summary = {
            "criterion": config.criterion or GraspsReader(inputs["grasps"]).valid_criterion,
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


class ObjectGrasps:
    """Per object (read once, cached): convex parts, and valid grasps with their grasp points, object frame."""

    def __init__(self, config: CollideConfig, inputs: Inputs, hand: HandSpec) -> None:
        self.hand = hand
        self.objects = ObjectsReader(inputs["objects"])
        self.grasps = GraspsReader(inputs["grasps"])
        self.candidates = CandidatesReader(inputs["candidates"])
        self.criterion = config.criterion or self.grasps.valid_criterion
        self.open_theta = np.array([hand.couple(g.open) for g in hand.grasp_types])  # (T, J) rad
        self._simulated = set(self.grasps.object_ids)
        self._cache: dict[str, dict[str, np.ndarray] | None] = {}
        self._shapes: dict[str, ConvexObject] = {}

    def shapes(self, object_id: str) -> ConvexObject:
        """The object's convex parts as FCL shapes (made once per object)."""
        if object_id not in self._shapes:
            self._shapes[object_id] = ConvexObject.from_parts(self.objects.object(object_id).parts)
        return self._shapes[object_id]

    def get(self, object_id: str) -> dict[str, np.ndarray] | None:
        """The object's candidates as arrays (``valid`` marks the simulate run's valid grasps), or None
        when the simulate artifact has no grasps of it."""
        if object_id not in self._cache:
            self._cache[object_id] = self._load(object_id) if object_id in self._simulated else None
        return self._cache[object_id]

    def _load(self, object_id: str) -> dict[str, np.ndarray]:
        """Keys: ``point_index_all``/``type_index_all`` (N,) of every candidate; ``points`` (P, 3) m, the
        grasp point of each point index; and, for the V valid grasps only, ``candidate``, ``point_index``,
        ``type_index``, ``depth_m``, ``robust``, ``wrist_pos`` (V, 3), ``wrist_quat`` (V, 4), ``theta`` (V, J),
        ``point`` (V, 3).

        A grasp the simulate stage re-centred (``wrist_shift`` s, its wrist moved from the candidate's) keeps
        its point index, and its ``point`` and ``depth_m`` are those of the moved wrist: the shift's part
        along the approach a deepens the grasp (depth + s·a), the rest moves its point (p + s − (s·a) a), so
        ``wrist_positions(point, depth)`` is the simulated wrist."""
        cand = self.candidates.candidates(object_id, ["candidate", "point_index", "type_index", "depth_m", "point"])
        valid = self.grasps.valid_mask(object_id, self.criterion)
        if len(valid) != cand.num_rows:
            raise InvalidInputError(f"{self.grasps.ref}: {len(valid)} grasps of {object_id}, "
                                    f"but {cand.num_rows} candidates in {self.candidates.ref}")
        rows = np.flatnonzero(valid)
        sim = self.grasps.grasps(object_id, ["candidate", "robust", "wrist_pos", "wrist_quat", "theta",
                                             "wrist_shift"]).take(rows)
        chosen = cand.take(rows)
        if not pc.all(pc.equal(chosen.column("candidate"), sim.column("candidate"))).as_py() and len(rows):
            raise InvalidInputError(f"{self.grasps.ref}: grasps of {object_id} are not in the candidates' order")
        point_index = _array(cand, "point_index")
        _, first = np.unique(point_index, return_index=True)
        points = np.zeros((int(point_index.max()) + 1 if len(point_index) else 0, 3))
        points[point_index[first]] = _array(cand.take(first), "point")
        out = {"point_index_all": point_index, "type_index_all": _array(cand, "type_index"), "points": points}
        out.update({name: _array(chosen, name) for name in ("candidate", "point_index", "type_index", "depth_m")})
        out.update({name: _array(sim, name) for name in ("robust", "wrist_pos", "wrist_quat", "theta")})
        shift = _array(sim, "wrist_shift").astype(float).reshape(-1, 3)
        approach = quat_to_matrix(out["wrist_quat"].astype(float)).reshape(-1, 3, 3)[:, :, 0]
        along = np.sum(shift * approach, axis=1)
        out["depth_m"] = out["depth_m"] + along
        out["point"] = points[out["point_index"]] + shift - along[:, None] * approach
        return out


def collide_scene(scene: Scene, library: ObjectGrasps, config: CollideConfig
                  ) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any], int]:
    """Move every scene object's valid grasps into ``scene`` and keep the collision-free ones.

    All the scene's grasps are checked together, one batch per pose (``POSES``), each batch only with
    the grasps that survived the previous one. Returns the columns of the scene's
    ``SCENE_GRASPS_TABLE``, ``GRASP_POINTS_TABLE`` and ``COLLIDE_SCENES_TABLE`` rows, and the number of
    hand configurations checked.
    """
    collider = SceneCollider(library.hand, [(library.shapes(p.object_id), p.matrix) for p in scene.objects],
                             table_top_z=0.0, table_size_xy=tuple(scene.table_size_m[:2]), margin=config.margin_m)
    moved: list[dict[str, Any]] = []
    placed: list[tuple[Placement, dict[str, np.ndarray], np.ndarray]] = []  # objects with grasps
    without = 0
    for k, placement in enumerate(scene.objects):
        data = library.get(placement.object_id)
        if data is None:
            without += 1
            continue
        rot, pos = placement.matrix[:3, :3], placement.matrix[:3, 3]
        wrist_rot = rot @ quat_to_matrix(data["wrist_quat"].astype(float)).reshape(-1, 3, 3)  # palm -> world
        points_world = data["points"] @ rot.T + pos  # (P, 3) the object's grasp points in the scene
        placed.append((placement, data, points_world))
        n = len(data["candidate"])
        moved.append({
            "k": np.full(n, k), "instance": np.full(n, placement.instance), "object_id": [placement.object_id] * n,
            **{name: data[name] for name in ("candidate", "point_index", "type_index", "robust", "depth_m", "theta")},
            "point": data["point"] @ rot.T + pos, "wrist_rot": wrist_rot,
            "wrist_pos": data["wrist_pos"].astype(float).reshape(-1, 3) @ rot.T + pos,
            "open_theta": library.open_theta[data["type_index"]],
        })
    merged = _merge(moved)
    n_in = len(merged.get("candidate", []))
    alive = np.ones(n_in, dtype=bool)
    removed: Counter = Counter()
    checks = 0
    if n_in:
        wrist_quat = matrix_to_quat(merged["wrist_rot"]).reshape(-1, 4)
        poses = {"pregrasp": (merged["wrist_pos"] - config.pregrasp_m * merged["wrist_rot"][:, :, 0],
                              merged["open_theta"]),
                 "open": (merged["wrist_pos"], merged["open_theta"]),
                 "grasp": (merged["wrist_pos"], merged["theta"].astype(float))}
        for pose in POSES:
            idx = np.flatnonzero(alive)
            if not len(idx):
                break
            at, theta = poses[pose]
            hit = collider.check(at[idx], wrist_quat[idx], theta[idx], ignore=merged["k"][idx])
            checks += len(idx)
            removed[f"{pose}_table"] += int((hit == TABLE).sum())
            removed[f"{pose}_object"] += int(((hit != FREE) & (hit != TABLE)).sum())
            alive[idx[hit != FREE]] = False
        merged["wrist_quat"] = wrist_quat
    kept = {name: (values[alive] if isinstance(values, np.ndarray) else [v for v, a in zip(values, alive) if a])
            for name, values in merged.items() if name not in ("k", "wrist_rot", "open_theta")}
    n_kept = int(alive.sum())
    grasps = {"scene_id": [scene.scene_id] * n_kept, **kept,
              "grasp_type": [library.hand.grasp_types[int(t)].name for t in kept.get("type_index", [])]}
    start, point_cols = 0, []
    for placement, data, points_world in placed:
        n = len(data["candidate"])
        point_cols.append(_grasp_points(placement.instance, placement.object_id, data, points_world,
                                        alive[start:start + n]))
        start += n
    points = _merge(point_cols)
    points["scene_id"] = [scene.scene_id] * len(points.get("point_index", []))
    counts = {"scene_id": [scene.scene_id], "objects": [len(scene.objects)], "objects_without_grasps": [without],
              "grasps_in": [n_in], "kept": [n_kept], **{r: [removed[r]] for r in REMOVAL_REASONS}}
    return grasps, points, counts, checks


def _grasp_points(instance: int, object_id: str, data: dict[str, np.ndarray], points_world: np.ndarray,
                  alive: np.ndarray) -> dict[str, Any]:
    """Per (grasp point, type) of one scene object: its candidates, valid and kept counts, and the point."""
    n_types = int(data["type_index_all"].max()) + 1 if len(data["type_index_all"]) else 1
    key = data["point_index_all"].astype(np.int64) * n_types + data["type_index_all"]
    keys, n_cand = np.unique(key, return_counts=True)
    valid_key = data["point_index"].astype(np.int64) * n_types + data["type_index"]
    n_valid = np.bincount(np.searchsorted(keys, valid_key), minlength=len(keys))
    n_kept = np.bincount(np.searchsorted(keys, valid_key[alive]), minlength=len(keys))
    point_index = keys // n_types
    return {"instance": np.full(len(keys), instance), "object_id": [object_id] * len(keys),
            "point_index": point_index, "type_index": keys % n_types, "point": points_world[point_index],
            "candidates": n_cand, "valid": n_valid, "kept": n_kept}


def _array(table: Any, name: str) -> np.ndarray:
    """A column as an array; list columns as (rows, width)."""
    column = table.column(name).combine_chunks()
    if hasattr(column.type, "list_size"):
        return column.flatten().to_numpy(zero_copy_only=False).reshape(len(column), column.type.list_size)
    return column.to_numpy(zero_copy_only=False)


def _merge(parts: list[dict[str, Any]]) -> dict[str, Any]:
    """Concatenate per-object column dicts (lists of names stay lists)."""
    if not parts:
        return {}
    out = {}
    for name in parts[0]:
        values = [p[name] for p in parts]
        out[name] = [v for part in values for v in part] if isinstance(values[0], list) else np.concatenate(values)
    return out


def _concat(parts: list[dict[str, Any]], schema: pa.Schema) -> dict[str, Any]:
    """One table's columns from per-scene column dicts (empty scenes give empty columns); (n, k) arrays
    become fixed-size list columns."""
    merged = _merge([p for p in parts if p.get("scene_id")])
    out = {}
    for f in schema:
        values = merged.get(f.name, [])
        if hasattr(f.type, "list_size"):
            flat = np.asarray(values, dtype=f.type.value_type.to_pandas_dtype()).reshape(-1)
            values = pa.FixedSizeListArray.from_arrays(pa.array(flat, type=f.type.value_type), f.type.list_size)
        out[f.name] = values
    return out

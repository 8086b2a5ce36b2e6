"""The ``scene-grasps`` artifact of stage ``collide``: object grasps moved into scenes, collision-filtered.

One unit of work is a block of scenes ``<block:05d>``; it writes three tables:

- ``scene_grasps/<block>.parquet`` (``SCENE_GRASPS_TABLE``): one row per surviving scene grasp,
  with its provenance (``object_id``, ``candidate``: the row of the simulate artifact);
- ``grasp_points/<block>.parquet`` (``GRASP_POINTS_TABLE``): per scene object, grasp point and grasp
  type, how many candidates it had, how many were valid in simulation and how many survived (what
  ``label`` needs for graspness positives and negatives);
- ``collide_scenes/<block>.parquet`` (``COLLIDE_SCENES_TABLE``): per scene, grasps in, kept and
  removed per reason.

World frame of the scene (metres, table top at z = 0); quaternions (w, x, y, z).
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

import numpy as np
import pyarrow as pa

from graspforge.artifacts.base import ArtifactReader, fixed_size_lists, read_table, versioned
from graspforge.core.errors import ArtifactNotFoundError
from graspforge.hand.grasp_filter import REMOVAL_REASONS

SCENE_GRASPS_DIR = "scene_grasps"
GRASP_POINTS_DIR = "grasp_points"
COLLIDE_SCENES_DIR = "collide_scenes"


def _vec(n: int) -> pa.DataType:
    return pa.list_(pa.float32(), n)


#: One row per surviving scene grasp.
SCENE_GRASPS_TABLE = versioned("scene_grasps", 1, [
    pa.field("scene_id", pa.string(), nullable=False),
    pa.field("instance", pa.uint8(), nullable=False),  # the object's segmentation label in the scene
    pa.field("object_id", pa.string(), nullable=False),
    pa.field("candidate", pa.int64(), nullable=False),  # provenance: the object grasp row (simulate artifact)
    pa.field("point_index", pa.int32(), nullable=False),  # the candidate's grasp point (sample artifact)
    pa.field("type_index", pa.int8(), nullable=False),
    pa.field("grasp_type", pa.string(), nullable=False),
    pa.field("robust", pa.bool_(), nullable=False),  # held under gravity in all six directions
    pa.field("depth_m", pa.float32(), nullable=False),  # grasp centre past the point along the approach, m
    # grasp point, m, world frame: the candidate's, moved with a re-centred wrist (docs/collide.md)
    pa.field("point", _vec(3), nullable=False),
    pa.field("wrist_pos", _vec(3), nullable=False),  # palm origin, m, world frame
    pa.field("wrist_quat", _vec(4), nullable=False),  # palm orientation, wxyz, world frame (+x = approach)
    pa.field("theta", _vec(20), nullable=False),  # final joint angles from simulation, rad
])

#: One row per (scene object, grasp point, grasp type) with at least one candidate.
GRASP_POINTS_TABLE = versioned("grasp_points", 1, [
    pa.field("scene_id", pa.string(), nullable=False),
    pa.field("instance", pa.uint8(), nullable=False),
    pa.field("object_id", pa.string(), nullable=False),
    pa.field("point_index", pa.int32(), nullable=False),
    pa.field("type_index", pa.int8(), nullable=False),
    pa.field("point", _vec(3), nullable=False),  # m, world frame
    pa.field("candidates", pa.int32(), nullable=False),  # sampled candidates (pruned ones included)
    pa.field("valid", pa.int32(), nullable=False),  # valid in simulation (the run's criterion)
    pa.field("kept", pa.int32(), nullable=False),  # of them, collision-free in the scene
])

#: One row per scene: grasps checked, kept and removed per reason.
COLLIDE_SCENES_TABLE = versioned("collide_scenes", 3, [
    pa.field("scene_id", pa.string(), nullable=False),
    pa.field("objects", pa.int16(), nullable=False),
    pa.field("objects_without_grasps", pa.int16(), nullable=False),  # not in the simulate artifact
    pa.field("grasps_in", pa.int64(), nullable=False),  # valid object grasps moved into the scene
    pa.field("kept", pa.int64(), nullable=False),
    *(pa.field(reason, pa.int64(), nullable=False) for reason in REMOVAL_REASONS),
])


def scene_columns(parts: list[dict[str, Any]], schema: pa.Schema) -> dict[str, Any]:
    """One table's columns (for ``write_table``) from per-scene column dicts (empty scenes left out); (n, k) arrays
    become fixed-size list columns."""
    parts = [p for p in parts if p.get("scene_id")]
    out = {}
    for f in schema:
        values = [p[f.name] for p in parts]
        if values and isinstance(values[0], np.ndarray):
            values = np.concatenate(values)
        else:
            values = [v for part in values for v in part]
        out[f.name] = fixed_size_lists(values, f.type) if hasattr(f.type, "list_size") else values
    return out


def table_file(folder: str, block: str) -> str:
    """Artifact-relative path of one block's table in ``folder`` (for the stage that writes it)."""
    return f"{folder}/{block}.parquet"


class SceneGraspsReader(ArtifactReader):
    """A collide artifact: per scene, its surviving grasps, its grasp points and its counts."""

    stage = "collide"
    schema_version = 1
    tables = (SCENE_GRASPS_TABLE, GRASP_POINTS_TABLE, COLLIDE_SCENES_TABLE)

    @property
    def scenes_id(self) -> str:
        """Id of the scene-build artifact the grasps were moved into."""
        return self.artifact.inputs["scenes"]

    @cached_property
    def scene_table(self) -> pa.Table:
        """Every scene's counts (``COLLIDE_SCENES_TABLE``)."""
        return self._concat(COLLIDE_SCENES_DIR, COLLIDE_SCENES_TABLE)

    @cached_property
    def _blocks(self) -> dict[str, str]:
        """scene id -> its block."""
        out = {}
        for rel in self.files(f"{COLLIDE_SCENES_DIR}/", ".parquet"):
            block = rel.split("/")[1][: -len(".parquet")]
            for scene_id in read_table(self.root / rel, COLLIDE_SCENES_TABLE, ["scene_id"], ref=self.ref).column(0):
                out[scene_id.as_py()] = block
        return out

    def scene_ids(self) -> list[str]:
        """Scenes, in the scene-build artifact's order."""
        return list(self._blocks)

    def grasps(self, scene_id: str) -> pa.Table:
        """The surviving grasps of ``scene_id`` (``SCENE_GRASPS_TABLE``)."""
        return self._scene_rows(SCENE_GRASPS_DIR, SCENE_GRASPS_TABLE, scene_id)

    def grasp_points(self, scene_id: str) -> pa.Table:
        """The grasp points of ``scene_id`` with their candidate, valid and kept counts (``GRASP_POINTS_TABLE``)."""
        return self._scene_rows(GRASP_POINTS_DIR, GRASP_POINTS_TABLE, scene_id)

    def _scene_rows(self, folder: str, schema: pa.Schema, scene_id: str) -> pa.Table:
        import pyarrow.compute as pc

        if scene_id not in self._blocks:
            raise ArtifactNotFoundError(f"{self.ref}: no scene {scene_id!r}")
        table = read_table(self.root / table_file(folder, self._blocks[scene_id]), schema, ref=self.ref)
        return table.filter(pc.equal(table.column("scene_id"), scene_id))

    def _concat(self, folder: str, schema: pa.Schema) -> pa.Table:
        parts = [read_table(self.root / rel, schema, ref=self.ref) for rel in self.files(f"{folder}/", ".parquet")]
        return pa.concat_tables(parts) if parts else schema.empty_table()

"""The ``scene-build`` artifact: settled cluttered scenes (docs/schemas.md, docs/scenes.md).

One unit of work is a block of scenes of one split; it writes ``scenes/<split>-<block>.parquet``
(``SCENES_TABLE``, one row per scene) and ``scene_objects/<split>-<block>.parquet``
(``SCENE_OBJECTS_TABLE``, one row per object kept in a scene). World frame: metres, z up, origin
at the centre of the table's top surface; quaternions (w, x, y, z).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import pyarrow as pa

from graspforge.artifacts.base import ArtifactReader, read_table, versioned
from graspforge.core.errors import ArtifactNotFoundError
from graspforge.scene.types import Placement, Scene

SCENES_DIR = "scenes"
SCENE_OBJECTS_DIR = "scene_objects"


def _vec64(n: int) -> pa.DataType:
    return pa.list_(pa.float64(), n)


#: One row per scene (scenes/<split>-<block>.parquet).
SCENES_TABLE = versioned("scenes", 1, [
    pa.field("scene_id", pa.string(), nullable=False),  # <split>_<index:05d>
    pa.field("split", pa.string(), nullable=False),  # train | test: every object of the scene is of this split
    pa.field("scene_index", pa.int32(), nullable=False),  # index within the split; the scene's seed derives from it
    pa.field("table_size_m", _vec64(3), nullable=False),  # full x, y, z extents of the table box
    pa.field("table_position_m", _vec64(3), nullable=False),  # box centre, world frame (top surface at z = 0)
    pa.field("table_quat_wxyz", _vec64(4), nullable=False),  # box orientation, world frame
    pa.field("n_dropped", pa.int16(), nullable=False),  # objects drawn and dropped
    pa.field("n_objects", pa.int16(), nullable=False),  # objects kept (rows in scene_objects)
    pa.field("fell_off_table", pa.int16(), nullable=False),  # removed: fell over the table's edge
    pa.field("left_workspace", pa.int16(), nullable=False),  # removed: at rest outside the workspace square
    pa.field("not_at_rest", pa.int16(), nullable=False),  # removed: still moving at a pass's time cap
    pa.field("settled", pa.bool_(), nullable=False),  # last pass ended with everything at rest, nothing removed
    pa.field("passes", pa.int16(), nullable=False),  # settling passes run
    pa.field("sim_time_s", pa.float32(), nullable=False),  # simulated time
    pa.field("steps", pa.int32(), nullable=False),  # mj_step calls
    pa.field("max_penetration_m", pa.float32(), nullable=False),  # deepest kept-object contact (convex parts)
])

#: One row per kept scene object (scene_objects/<split>-<block>.parquet), in drop order.
SCENE_OBJECTS_TABLE = versioned("scene_objects", 1, [
    pa.field("scene_id", pa.string(), nullable=False),
    pa.field("instance", pa.uint8(), nullable=False),  # segmentation label: 2 + rank among the kept objects
    pa.field("object_id", pa.string(), nullable=False),  # the objects artifact's id (its object frame)
    pa.field("position_m", _vec64(3), nullable=False),  # object-frame origin (centre of mass), world frame
    pa.field("quat_wxyz", _vec64(4), nullable=False),  # object frame -> world frame
    pa.field("resting_height_m", pa.float64(), nullable=False),  # centre of mass above the table top
])


class ScenesReader(ArtifactReader):
    """A scene-build artifact: its scenes table, and each scene with its object placements."""

    stage = "scene-build"
    schema_version = 1
    tables = (SCENES_TABLE, SCENE_OBJECTS_TABLE)

    @property
    def objects_id(self) -> str:
        """Id of the objects artifact the scenes were built from."""
        return self.artifact.inputs["objects"]

    @cached_property
    def table(self) -> pa.Table:
        """Every scene's row (``SCENES_TABLE``): train scenes then test scenes, each by index."""
        return self._concat(SCENES_DIR, SCENES_TABLE).sort_by([("split", "descending"), ("scene_index", "ascending")])

    @cached_property
    def object_table(self) -> pa.Table:
        """Every kept object's row (``SCENE_OBJECTS_TABLE``)."""
        return self._concat(SCENE_OBJECTS_DIR, SCENE_OBJECTS_TABLE)

    def _concat(self, folder: str, schema: pa.Schema) -> pa.Table:
        parts = [read_table(self.root / rel, schema, ref=self.ref) for rel in self.files(f"{folder}/", ".parquet")]
        return pa.concat_tables(parts) if parts else schema.empty_table()

    def scene_ids(self, split: str | None = None) -> list[str]:
        """Scene ids, train then test (or of one split)."""
        rows = self.table.select(["scene_id", "split"]).to_pylist()
        return [r["scene_id"] for r in rows if split is None or r["split"] == split]

    @cached_property
    def _scenes(self) -> dict[str, Scene]:
        placements: dict[str, list[Placement]] = {}
        for r in self.object_table.to_pylist():
            placements.setdefault(r["scene_id"], []).append(
                Placement(r["instance"], r["object_id"], np.array(r["position_m"]), np.array(r["quat_wxyz"])))
        return {r["scene_id"]: Scene(r["scene_id"], r["split"], r["scene_index"], np.array(r["table_size_m"]),
                                     tuple(placements.get(r["scene_id"], [])))
                for r in self.table.to_pylist()}

    def scene(self, scene_id: str) -> Scene:
        """The scene ``scene_id`` (ArtifactNotFoundError if the artifact has none)."""
        try:
            return self._scenes[scene_id]
        except KeyError:
            raise ArtifactNotFoundError(f"{self.ref}: no scene {scene_id!r}") from None

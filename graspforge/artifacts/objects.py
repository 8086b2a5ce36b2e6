"""The ``objects`` artifact: ``objects.parquet`` (one row per object), ``refused.parquet`` and ``objects.zarr/``.

``refused.parquet`` lists the manifest's objects left out by ``skip_invalid`` with the reason
(empty when every object was built).

``objects.zarr`` is a Zarr v3 hierarchy with one group per object id holding
``vertices`` (V, 3) float32 m, ``faces`` (F, 3) int32, ``part_vertices`` (P_total, 3)
float32 m, ``part_offsets`` (P+1,) int64, ``surface_points`` (S, 3) float32 m and
``surface_normals`` (S, 3) float32, all in the object frame (docs/schemas.md). The writers
live in ``graspforge.objectlib.store``; this module holds the layout and the reader.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import pyarrow as pa

from graspforge.artifacts.base import ArtifactReader, read_table, versioned
from graspforge.core.errors import ArtifactNotFoundError
from graspforge.objectlib.types import AffordanceBox, ObjectRecord, Repair

TABLE_NAME = "objects.parquet"
REFUSED_TABLE_NAME = "refused.parquet"
ZARR_NAME = "objects.zarr"
#: Per-object Zarr arrays: name -> (dtype, columns; 0 for 1-D).
ARRAYS: dict[str, tuple[str, int]] = {
    "vertices": ("float32", 3),
    "faces": ("int32", 3),
    "part_vertices": ("float32", 3),
    "part_offsets": ("int64", 0),
    "surface_points": ("float32", 3),
    "surface_normals": ("float32", 3),
}


def _vec64(n: int) -> pa.DataType:
    return pa.list_(pa.float64(), n)


#: One row per object (objects.parquet). SI units; object frame = origin at the COM, source axes.
OBJECTS_TABLE = versioned("objects", 2, [
    pa.field("id", pa.string(), nullable=False),  # names the Zarr group objects.zarr/<id>/
    pa.field("category", pa.string(), nullable=False),
    pa.field("split", pa.string(), nullable=False),  # train | test
    pa.field("has_affordance", pa.bool_(), nullable=False),  # false: affordance "unknown"
    pa.field("source", pa.string(), nullable=False),  # procedural:<generator> | file:<path relative to the manifest>
    pa.field("mesh_sha256", pa.string(), nullable=False),  # sha256(vertices float32 LE bytes + faces int32 LE bytes)
    pa.field("mass_kg", pa.float64(), nullable=False),
    pa.field("density_kg_m3", pa.float64(), nullable=False),
    pa.field("friction", pa.float64(), nullable=False),  # sliding friction coefficient
    pa.field("volume_m3", pa.float64(), nullable=False),
    pa.field("bbox_extents_m", _vec64(3), nullable=False),  # axis-aligned, object frame
    pa.field("n_vertices", pa.int32(), nullable=False),
    pa.field("n_faces", pa.int32(), nullable=False),
    pa.field("n_parts", pa.int32(), nullable=False),  # convex parts
    pa.field("n_surface_samples", pa.int32(), nullable=False),
    pa.field("com_m", _vec64(3), nullable=False),  # centre of mass, object frame (zero up to float32 rounding)
    pa.field("source_offset_m", _vec64(3), nullable=False),  # object-frame origin in the source frame
    pa.field("inertia_kg_m2", _vec64(6), nullable=False),  # ixx iyy izz ixy ixz iyz about the COM, object axes
    pa.field("affordance_center_m", _vec64(3), nullable=True),  # object frame; null: unknown
    pa.field("affordance_extents_m", _vec64(3), nullable=True),  # full edge lengths
    pa.field("affordance_rotation_wxyz", _vec64(4), nullable=True),  # unit quaternion, box axes -> object frame
    pa.field("repair_method", pa.string(), nullable=False),  # none | cleaned | united | filled | remeshed
    pa.field("repair_defects", pa.string(), nullable=False),  # what the input mesh had, e.g. "80 open edges"; "" none
    pa.field("repair_max_deviation_m", pa.float64(), nullable=False),  # symmetric Hausdorff, stored vs input surface
])

#: One row per manifest object that was not built (refused.parquet; only with skip_invalid), manifest order.
REFUSED_TABLE = versioned("objects_refused", 1, [
    pa.field("id", pa.string(), nullable=False),
    pa.field("category", pa.string(), nullable=False),
    pa.field("source", pa.string(), nullable=False),  # file:<path relative to the manifest> | procedural:<generator>
    pa.field("reason", pa.string(), nullable=False),  # the one-line error strict mode would have stopped with
])


class ObjectsReader(ArtifactReader):
    """An objects artifact: the table of objects, and each object's arrays from Zarr on request."""

    stage = "objects"
    schema_version = 2
    tables = (OBJECTS_TABLE, REFUSED_TABLE)

    @cached_property
    def table(self) -> pa.Table:
        """``objects.parquet`` (``OBJECTS_TABLE``), library order."""
        return read_table(self.root / TABLE_NAME, OBJECTS_TABLE, ref=self.ref)

    @cached_property
    def refused(self) -> pa.Table:
        """``refused.parquet`` (``REFUSED_TABLE``): objects left out with their reasons, manifest order."""
        return read_table(self.root / REFUSED_TABLE_NAME, REFUSED_TABLE, ref=self.ref)

    @cached_property
    def _rows(self) -> dict[str, dict]:
        return {r["id"]: r for r in self.table.to_pylist()}

    @property
    def ids(self) -> list[str]:
        """Object ids in library order."""
        return list(self._rows)

    def split(self, name: str) -> list[str]:
        """Ids of split ``name`` (train | test), library order."""
        return [i for i, r in self._rows.items() if r["split"] == name]

    def row(self, object_id: str) -> dict:
        """The object's ``objects.parquet`` row."""
        if object_id not in self._rows:
            raise ArtifactNotFoundError(f"{self.ref}: no object '{object_id}'")
        return self._rows[object_id]

    @cached_property
    def _zarr(self):
        import zarr

        return zarr.open_group(store=zarr.storage.LocalStore(self.root / ZARR_NAME, read_only=True), mode="r")

    def affordance(self, object_id: str) -> AffordanceBox | None:
        """The object's affordance box (object frame), None when its affordance is unknown; no Zarr read."""
        r = self.row(object_id)
        if not r["has_affordance"]:
            return None
        return AffordanceBox(center=np.array(r["affordance_center_m"]), extents=np.array(r["affordance_extents_m"]),
                             rotation=np.array(r["affordance_rotation_wxyz"]))

    def parts(self, object_id: str) -> list[np.ndarray]:
        """The object's convex parts, each (n_i, 3) float32 m, object frame (``ObjectRecord.parts``); reads
        only the part arrays."""
        self.row(object_id)
        group = self._zarr[object_id]
        vertices, offsets = group["part_vertices"][...], group["part_offsets"][...]
        return [vertices[offsets[i]:offsets[i + 1]] for i in range(len(offsets) - 1)]

    def object(self, object_id: str) -> ObjectRecord:
        """The object ``object_id``, its arrays read from Zarr now."""
        r = self.row(object_id)
        group = self._zarr[object_id]
        arrays = {name: group[name][...] for name in ARRAYS}
        box = self.affordance(object_id)
        return ObjectRecord(
            id=object_id,
            category=r["category"],
            split=r["split"],
            source=r["source"],
            friction=r["friction"],
            density=r["density_kg_m3"],
            mass=r["mass_kg"],
            volume=r["volume_m3"],
            com=np.array(r["com_m"]),
            inertia=np.array(r["inertia_kg_m2"]),
            source_offset=np.array(r["source_offset_m"]),
            affordance=box,
            repair=Repair(r["repair_method"], r["repair_defects"], r["repair_max_deviation_m"]),
            **arrays,
        )

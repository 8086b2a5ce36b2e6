"""Every Parquet table's schema, defined once, each carrying its name and schema version.

Columns are documented in ``docs/schemas.md`` (dtype, unit, frame). A table written by a
stage is always cast to its schema here, so readers (pyarrow, DuckDB) see the same types.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pyarrow as pa


_TABLES: dict[str, pa.Schema] = {}


def versioned(name: str, version: int, fields: list[pa.Field]) -> pa.Schema:
    """A schema whose metadata names the table and its schema version (registered for audits)."""
    schema = pa.schema(fields, metadata={b"graspforge.table": name.encode(),
                                         b"graspforge.schema_version": str(version).encode()})
    _TABLES[name] = schema
    return schema


def table_version(schema: pa.Schema) -> int:
    """The schema version a table schema carries."""
    return int(schema.metadata[b"graspforge.schema_version"])


def registry() -> dict[str, pa.Schema]:
    """Every table schema defined with ``versioned``, by table name."""
    return dict(_TABLES)


def write_table(path: Path, columns: dict[str, Any], schema: pa.Schema) -> int:
    """Write ``columns`` as one Parquet file cast to ``schema`` (deterministic bytes); return the row count."""
    import pyarrow.parquet as pq

    table = pa.table({f.name: columns[f.name] for f in schema}, schema=schema)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, compression="zstd", write_statistics=True)
    return table.num_rows


#: Column suffixes of the robustness re-test's gravity directions (+x, -x, +y, -y, +z, -z of the object frame).
GRAVITY_COLUMNS = ("px", "nx", "py", "ny", "pz", "nz")


def _vec(n: int) -> pa.DataType:
    return pa.list_(pa.float32(), n)


#: ``sample`` — one row per grasp candidate (candidates/<object_id>.parquet). Object frame, metres, radians.
CANDIDATES_TABLE = versioned("candidates", 1, [
    pa.field("object_id", pa.string(), nullable=False),
    # ((point_index * depths + depth_index) * rotations + rotation_index) * 5 + type_index (docs/sample.md)
    pa.field("candidate", pa.int64(), nullable=False),
    pa.field("point_index", pa.int32(), nullable=False),  # grasp point, in farthest-point-sampling order
    pa.field("sample_index", pa.int32(), nullable=False),  # the grasp point's row in the object's surface samples
    pa.field("depth_index", pa.int16(), nullable=False),
    pa.field("rotation_index", pa.int16(), nullable=False),
    pa.field("type_index", pa.int8(), nullable=False),
    pa.field("grasp_type", pa.string(), nullable=False),
    pa.field("point", _vec(3), nullable=False),  # surface point, m, object frame
    pa.field("normal", _vec(3), nullable=False),  # outward unit normal, object frame
    pa.field("depth_m", pa.float32(), nullable=False),  # grasp centre past the point along -normal, m
    pa.field("rotation_rad", pa.float32(), nullable=False),  # about the approach, from the reference axis
    pa.field("wrist_pos", _vec(3), nullable=False),  # palm frame origin, m, object frame
    pa.field("wrist_quat", _vec(4), nullable=False),  # palm frame orientation, unit wxyz, object frame
    pa.field("pruned", pa.bool_(), nullable=False),
    pa.field("prune_reason", pa.string(), nullable=False),  # "" when kept
    pa.field("open_penetration_m", pa.float32(), nullable=False),  # FCL depth of the open hand in the object, m
])

#: ``simulate`` — one row per candidate, always (grasps/<object_id>/<chunk>.parquet).
#: Version 2: the physical-validity gates' failure reasons, ``self_penetration_m``, the robustness
#: re-test (``held_*`` per gravity direction, ``robust``) and ``robust_steps``.
GRASPS_TABLE = versioned("grasps", 2, [
    pa.field("object_id", pa.string(), nullable=False),
    pa.field("candidate", pa.int64(), nullable=False),
    pa.field("type_index", pa.int8(), nullable=False),
    pa.field("grasp_type", pa.string(), nullable=False),
    # held through closing, gravity and shaking within the thresholds, and passed the gates
    pa.field("success", pa.bool_(), nullable=False),
    # a success that also held under gravity along each of +-x, +-y, +-z (object frame)
    pa.field("robust", pa.bool_(), nullable=False),
    # "" on success; else pruned | no_contact | penetration | self_collision | missing_key_links |
    # slipped_while_closing | fell_during_hold | fell_during_shake | unstable_physics
    pa.field("failure_reason", pa.string(), nullable=False),
    # per gravity direction of the robustness re-test: held; null = not tested (no success, or an
    # earlier direction failed)
    *(pa.field(f"held_{name}", pa.bool_(), nullable=True) for name in GRAVITY_COLUMNS),
    pa.field("theta", _vec(20), nullable=False),  # final joint angles, rad (the grasp label)
    pa.field("wrist_pos", _vec(3), nullable=False),  # m, object frame (as sampled)
    pa.field("wrist_quat", _vec(4), nullable=False),  # unit wxyz, object frame
    pa.field("n_contacts", pa.int16(), nullable=False),  # hand-object contacts after closing
    pa.field("touched_links", pa.list_(pa.string()), nullable=False),  # hand links touching the object
    pa.field("contact_coverage", pa.float32(), nullable=False),  # fraction of the type's contact links touched
    pa.field("displacement_m", pa.float32(), nullable=False),  # object motion relative to the hand
    pa.field("rotation_rad", pa.float32(), nullable=False),  # object rotation relative to the hand
    pa.field("penetration_m", pa.float32(), nullable=False),  # deepest hand-object penetration at closure
    pa.field("self_penetration_m", pa.float32(), nullable=False),  # deepest hand-hand penetration at closure
    pa.field("steps", pa.int32(), nullable=False),  # mj_step calls spent on this candidate
    pa.field("robust_steps", pa.int32(), nullable=False),  # of them, in the robustness re-test
])


def _vec64(n: int) -> pa.DataType:
    return pa.list_(pa.float64(), n)


#: ``objects`` — one row per object (objects.parquet). SI units; object frame = origin at the COM, source axes.
OBJECTS_TABLE = versioned("objects", 1, [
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
])

"""The ``candidates`` artifact of stage ``sample``: ``candidates/<object_id>.parquet`` per object."""

from __future__ import annotations

from functools import cached_property
from typing import Any

import numpy as np
import pyarrow as pa

from graspforge.artifacts.base import ArtifactReader, fixed_size_lists, read_table, versioned
from graspforge.core.errors import ArtifactNotFoundError
from graspforge.hand import HandSpec
from graspforge.hand.sampling import PRUNE_OPEN_HAND, ObjectCandidates, candidate_ids

CANDIDATES_DIR = "candidates"


def _vec(n: int) -> pa.DataType:
    return pa.list_(pa.float32(), n)


#: One row per grasp candidate (candidates/<object_id>.parquet). Object frame, metres, radians.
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


def candidates_file(object_id: str) -> str:
    """Artifact-relative path of one object's candidates table (for the stage that writes it)."""
    return f"{CANDIDATES_DIR}/{object_id}.parquet"


class CandidatesReader(ArtifactReader):
    """A sample artifact: per object, its candidates table."""

    stage = "sample"
    schema_version = 1
    tables = (CANDIDATES_TABLE,)

    @cached_property
    def object_ids(self) -> list[str]:
        """Objects with a candidates table, sorted."""
        prefix = f"{CANDIDATES_DIR}/"
        return [rel[len(prefix):-len(".parquet")] for rel in self.files(prefix, ".parquet")]

    @property
    def objects_id(self) -> str | None:
        """Id of the objects artifact the candidates were sampled from (its manifest's input)."""
        return self.artifact.inputs.get("objects")

    def hand_spec_sha256(self, spec_name: str) -> str | None:
        """sha256 of the hand spec file ``spec_name`` the candidates were sampled with (None: another hand)."""
        return self.artifact.manifest.get("input_files", {}).get(spec_name)

    @property
    def grasp_types(self) -> list[str]:
        """Grasp types sampled (from the manifest's summary)."""
        return list(self.artifact.manifest.get("summary", {}).get("per_type", {}))

    def counts(self) -> dict[str, int]:
        """Candidate rows per object id, from the Parquet footers."""
        import pyarrow.parquet as pq

        return {oid: pq.ParquetFile(self._path(oid)).metadata.num_rows for oid in self.object_ids}

    def candidates(self, object_id: str, columns: list[str] | None = None) -> pa.Table:
        """The candidates of ``object_id`` (``CANDIDATES_TABLE``; only ``columns`` when given), candidate order."""
        table = read_table(self._path(object_id), CANDIDATES_TABLE, columns, ref=self.ref)
        ids = table.column("object_id").unique().to_pylist() if "object_id" in table.column_names else []
        if ids and ids != [object_id]:
            raise ArtifactNotFoundError(f"{self.ref}: {candidates_file(object_id)} holds rows of another object "
                                        f"than {object_id!r}")
        return table

    def _path(self, object_id: str):
        if object_id not in self.object_ids:
            raise ArtifactNotFoundError(f"{self.ref}: no candidates of object '{object_id}'")
        return self.root / candidates_file(object_id)


def _vectors(values: np.ndarray, n: int) -> pa.FixedSizeListArray:
    return fixed_size_lists(values, _vec(n))


def candidate_columns(object_id: str, hand: HandSpec, c: ObjectCandidates) -> dict[str, Any]:
    """The ``CANDIDATES_TABLE`` columns of one object's candidates."""
    k, d, r, t = len(c.points), len(c.depths), len(c.angles), len(c.type_indices)
    rows = k * d * r * t
    grid = np.indices((k, d, r, t)).reshape(4, -1)
    ki, di, ri, ti = grid
    names = pa.array([hand.grasp_type_names[i] for i in c.type_indices])
    reasons = pa.array(["", PRUNE_OPEN_HAND])
    return {
        "object_id": pa.array([object_id]).take(np.zeros(rows, dtype=np.int64)),
        "candidate": candidate_ids(k, d, r, c.type_indices, len(hand.grasp_types)),
        "point_index": ki.astype(np.int32),
        "sample_index": c.point_indices[ki].astype(np.int32),
        "depth_index": di.astype(np.int16),
        "rotation_index": ri.astype(np.int16),
        "type_index": c.type_indices[ti].astype(np.int8),
        "grasp_type": names.take(ti),
        "point": _vectors(c.points[ki], 3),
        "normal": _vectors(c.normals[ki], 3),
        "depth_m": c.depths[di].astype(np.float32),
        "rotation_rad": c.angles[ri].astype(np.float32),
        "wrist_pos": _vectors(c.wrist_pos[ki, di, ri, ti], 3),
        "wrist_quat": _vectors(c.wrist_quat[ki, ri, ti], 4),
        "pruned": c.pruned,
        "prune_reason": reasons.take(c.pruned.astype(np.int64)),
        "open_penetration_m": c.penetration.astype(np.float32),
    }

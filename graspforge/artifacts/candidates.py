"""The ``candidates`` artifact of stage ``sample``: ``candidates/<object_id>.parquet`` per object."""

from __future__ import annotations

from functools import cached_property

import pyarrow as pa

from graspforge.artifacts.base import ArtifactReader, read_table, versioned
from graspforge.errors import ArtifactNotFoundError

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

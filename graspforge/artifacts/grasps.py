"""The ``grasps`` artifact of stage ``simulate``: ``grasps/<object_id>/<chunk:05d>.parquet``.

Chunk ``k`` of an object holds its candidates ``k * chunk_size ... (k+1) * chunk_size - 1``,
one row per candidate, pruned ones included.
"""

from __future__ import annotations

import enum
from functools import cached_property

import numpy as np
import pyarrow as pa

from graspforge.artifacts.base import ArtifactReader, read_table, versioned
from graspforge.core.errors import ArtifactNotFoundError, InvalidInputError

GRASPS_DIR = "grasps"


def _vec(n: int) -> pa.DataType:
    return pa.list_(pa.float32(), n)


#: Column suffixes of the robustness re-test's gravity directions (+x, -x, +y, -y, +z, -z of the object frame).
GRAVITY_COLUMNS = ("px", "nx", "py", "ny", "pz", "nz")


class Criterion(enum.StrEnum):
    """The label a consumer counts as a valid grasp (``SimulateConfig.valid_criterion``): a column of
    ``GRASPS_TABLE``. ``robust``: a success that also held under gravity along ±x, ±y, ±z; ``success``."""

    ROBUST = "robust"
    SUCCESS = "success"

    @classmethod
    def of(cls, value: str, where: str) -> Criterion:
        """``value`` as a criterion; an unknown one is an ``InvalidInputError`` naming ``where``."""
        try:
            return cls(value)
        except ValueError:
            raise InvalidInputError(f"{where}: unknown valid criterion {value!r} "
                                    f"(known: {', '.join(c.value for c in cls)})") from None


#: One row per candidate, always (grasps/<object_id>/<chunk>.parquet).
#: Version 2: the physical-validity gates' failure reasons, ``self_penetration_m``, the robustness
#: re-test (``held_*`` per gravity direction, ``robust``) and ``robust_steps``. Version 3:
#: ``wrist_shift``, and ``wrist_pos`` is the pose the label is for (the candidate's, moved by it).
GRASPS_TABLE = versioned("grasps", 3, [
    pa.field("object_id", pa.string(), nullable=False),
    pa.field("candidate", pa.int64(), nullable=False),
    pa.field("type_index", pa.int8(), nullable=False),
    pa.field("grasp_type", pa.string(), nullable=False),
    # held through closing, gravity and shaking within the thresholds, and passed the gates
    pa.field("success", pa.bool_(), nullable=False),
    # a success that also held under gravity along each of +-x, +-y, +-z (object frame)
    pa.field("robust", pa.bool_(), nullable=False),
    # "" on success; else pruned | no_contact | penetration | self_collision | missing_key_links |
    # slipped_while_closing | fell_during_hold | fell_during_shake | not_reproducible | unstable_physics
    pa.field("failure_reason", pa.string(), nullable=False),
    # per gravity direction of the robustness re-test: held; null = not tested (no success, or an
    # earlier direction failed)
    *(pa.field(f"held_{name}", pa.bool_(), nullable=True) for name in GRAVITY_COLUMNS),
    pa.field("theta", _vec(20), nullable=False),  # final joint angles, rad (the grasp label)
    pa.field("wrist_pos", _vec(3), nullable=False),  # m, object frame: the candidate's + wrist_shift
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
    # m, object frame: the re-centring's move of the wrist (protocol.recentre); zero when not moved
    pa.field("wrist_shift", _vec(3), nullable=False),
])


def grasps_file(object_id: str, chunk: int) -> str:
    """Artifact-relative path of one chunk of an object's grasps (for the stage that writes it)."""
    return f"{GRASPS_DIR}/{object_id}/{chunk:05d}.parquet"


class GraspsReader(ArtifactReader):
    """A simulate artifact: per object, the simulated label of every candidate."""

    stage = "simulate"
    schema_version = 3
    tables = (GRASPS_TABLE,)

    @cached_property
    def _chunks(self) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {}
        for rel in self.files(f"{GRASPS_DIR}/", ".parquet"):
            out.setdefault(rel.split("/")[1], []).append(rel)
        return out

    @property
    def object_ids(self) -> list[str]:
        """Objects with grasps, sorted."""
        return sorted(self._chunks)

    @property
    def candidates_id(self) -> str | None:
        """Id of the sample artifact whose candidates were simulated."""
        return self.artifact.inputs.get("candidates")

    def grasps(self, object_id: str, columns: list[str] | None = None) -> pa.Table:
        """Every candidate's label for ``object_id`` (``GRASPS_TABLE``), candidate order."""
        if object_id not in self._chunks:
            raise ArtifactNotFoundError(f"{self.ref}: no grasps of object '{object_id}'")
        return pa.concat_tables([read_table(self.root / rel, GRASPS_TABLE, columns, ref=self.ref)
                                 for rel in self._chunks[object_id]])

    @property
    def valid_criterion(self) -> Criterion:
        """The label the simulate run declared valid for downstream stages (manifest ``summary.valid_criterion``)."""
        value = self.artifact.manifest.get("summary", {}).get("valid_criterion")
        if value is None:
            raise InvalidInputError(f"{self.ref}: the manifest names no valid criterion (summary.valid_criterion); "
                                    "rebuild the simulate artifact")
        return Criterion.of(value, self.ref)

    def valid_mask(self, object_id: str, criterion: Criterion | None = None) -> np.ndarray:
        """(N,) bool in candidate order: the object's valid grasps under ``criterion`` (None: the artifact's
        ``valid_criterion``)."""
        column = self.valid_criterion if criterion is None else Criterion.of(criterion, self.ref)
        return self.grasps(object_id, columns=[column.value]).column(column.value).to_numpy(zero_copy_only=False)

"""The ``evaluate`` artifact: every grasp attempt of the simulated clutter benchmark (docs/evaluate.md).

One unit of work is a scene; it writes ``attempts/<scene_id>.parquet`` (``ATTEMPTS_TABLE``, one row
per executed grasp of every variant), ``scene_runs/<scene_id>.parquet`` (``SCENE_RUNS_TABLE``, one
row per variant: the scene's object counts, how a sequential scene ended) and, apart from the
results (``graspforge.store.workspace.MEASUREMENTS_DIR``, outside the content hash),
``measurements/timings/<scene_id>.parquet`` (``TIMINGS_TABLE``: inference and simulation times). The
artifact level holds ``summary.json`` (every metric with its interval, per variant), ``report.md``
and its PNG plots and pictures under ``report/``, and ``measurements/timings.json`` (TC per variant).
World frame of the scene: metres, table top at z = 0; quaternions (w, x, y, z).
"""

from __future__ import annotations

import json
from functools import cached_property
from typing import Any

import pyarrow as pa

from graspforge.artifacts.base import ArtifactReader, fixed_size_lists, read_table, versioned
from graspforge.core.errors import InvalidInputError
from graspforge.store.workspace import MEASUREMENTS_DIR

ATTEMPTS_DIR = "attempts"
SCENE_RUNS_DIR = "scene_runs"
TIMINGS_DIR = f"{MEASUREMENTS_DIR}/timings"
TIMINGS_FILE = f"{MEASUREMENTS_DIR}/timings.json"
SUMMARY_FILE = "summary.json"
REPORT_FILE = "report.md"
REPORT_DIR = "report"


def _vec(n: int) -> pa.DataType:
    return pa.list_(pa.float32(), n)


#: One row per executed grasp.
ATTEMPTS_TABLE = versioned("attempts", 4, [
    pa.field("method", pa.string(), nullable=False),  # oracle | labels | random | model | model+go (optimised)
    pa.field("mu", pa.float32(), nullable=True),  # the ranking's affordance weight; null for oracle and random
    pa.field("variant", pa.string(), nullable=False),  # protocol, method and mu as one label, "seq model+go mu=0.1"
    pa.field("protocol", pa.string(), nullable=False),  # parallel | sequential
    pa.field("scene_id", pa.string(), nullable=False),
    pa.field("round", pa.int16(), nullable=False),  # sequential: the prediction (0: whole scene); parallel: 0
    pa.field("object_index", pa.int16(), nullable=False),  # rank of the object in the scene's placements
    pa.field("instance", pa.uint8(), nullable=False),  # its segmentation label
    pa.field("object_id", pa.string(), nullable=False),
    pa.field("rank", pa.int8(), nullable=False),  # parallel: 0 the object's best grasp, 1 the second; seq: in the round
    pa.field("type_index", pa.int8(), nullable=False),
    pa.field("grasp_type", pa.string(), nullable=False),
    pa.field("score", pa.float32(), nullable=False),  # the method's score (random: a uniform draw)
    pa.field("point", _vec(3), nullable=False),  # grasp point, m, world
    pa.field("wrist_pos", _vec(3), nullable=False),  # m, world
    pa.field("wrist_quat", _vec(4), nullable=False),  # wxyz, world (palm +x = approach)
    pa.field("theta_executed", pa.bool_(), nullable=False),  # the fingers closed toward the predicted θ
    pa.field("success", pa.bool_(), nullable=False),
    # "" | approach | no_contact | dropped | slipped | unstable_physics
    pa.field("failure_reason", pa.string(), nullable=False),
    pa.field("lifted_m", pa.float32(), nullable=False),  # largest rise of the object during the lift
    # weld: the palm short of the wrist pose after the approach; rigid: the approach's deepest penetration
    pa.field("approach_error_m", pa.float32(), nullable=False),
    pa.field("moved_approach_m", pa.float32(), nullable=False),  # object off its settled position after the approach
    pa.field("moved_closure_m", pa.float32(), nullable=False),  # ... and after closing
    pa.field("diagnosis", pa.string(), nullable=False),  # a failed oracle grasp's cause (DIAGNOSES); else ""
    pa.field("n_contacts", pa.int16(), nullable=False),  # hand–object contacts at closure
    pa.field("interpenetration_cm3", pa.float32(), nullable=False),  # hand–scene overlap at closure
    pa.field("peak_hand_acc_m_s2", pa.float32(), nullable=False),  # palm, approach and lift (20 ms means)
    pa.field("peak_object_acc_m_s2", pa.float32(), nullable=False),  # the object, lift (20 ms means)
    pa.field("has_affordance", pa.bool_(), nullable=False),  # the object has an affordance box
    pa.field("in_affordance", pa.bool_(), nullable=False),  # centroid of the contacts inside it
    pa.field("steps", pa.int32(), nullable=False),  # mj_step calls
])

#: One row per (scene, method variant): the scene as the metrics count it.
SCENE_RUNS_TABLE = versioned("scene_runs", 1, [
    pa.field("variant", pa.string(), nullable=False),
    pa.field("scene_id", pa.string(), nullable=False),
    pa.field("n_objects", pa.int16(), nullable=False),
    pa.field("n_affordance_objects", pa.int16(), nullable=False),
    pa.field("predictions", pa.int16(), nullable=False),  # rankings made (parallel: 1; sequential: rounds)
    pa.field("stop", pa.string(), nullable=False),  # sequential: clear | failures | no_grasp; parallel: ""
])

#: A measurement, not a result: one row per (scene, method variant).
TIMINGS_TABLE = versioned("timings", 3, [
    pa.field("variant", pa.string(), nullable=False),
    pa.field("scene_id", pa.string(), nullable=False),
    pa.field("inference_s", pa.float32(), nullable=False),  # wall time choosing grasps, mean per prediction
    pa.field("device", pa.string(), nullable=False),  # where inference ran (cpu, cuda:0 ...)
    pa.field("attempts", pa.int32(), nullable=False),
    pa.field("sim_cpu_s", pa.float32(), nullable=False),  # process CPU time of the attempts' simulation, summed
])


class EvaluationReader(ArtifactReader):
    """An evaluate artifact: its attempts, scene runs, summary and timings."""

    stage = "evaluate"
    schema_version = 2
    tables = (ATTEMPTS_TABLE, SCENE_RUNS_TABLE, TIMINGS_TABLE)

    @cached_property
    def attempts(self) -> pa.Table:
        """Every attempt (``ATTEMPTS_TABLE``), scene by scene."""
        return self._concat(ATTEMPTS_DIR, ATTEMPTS_TABLE)

    @cached_property
    def scene_runs(self) -> pa.Table:
        """Every (scene, variant) object counts and sequential stop (``SCENE_RUNS_TABLE``)."""
        return self._concat(SCENE_RUNS_DIR, SCENE_RUNS_TABLE)

    @cached_property
    def timings(self) -> pa.Table:
        """Every (scene, variant) inference and simulation time (``TIMINGS_TABLE``, a measurement)."""
        return self._concat(TIMINGS_DIR, TIMINGS_TABLE)

    @cached_property
    def summary(self) -> dict[str, Any]:
        """``summary.json``: per variant every metric with its 95 % interval."""
        path = self.root / SUMMARY_FILE
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise InvalidInputError(f"{self.ref}: cannot read {SUMMARY_FILE} ({exc})") from None

    def _concat(self, folder: str, schema: pa.Schema) -> pa.Table:
        parts = [read_table(self.root / rel, schema, ref=self.ref) for rel in self.files(f"{folder}/", ".parquet")]
        return pa.concat_tables(parts) if parts else schema.empty_table()


def columns(rows: list[dict[str, Any]], schema: pa.Schema) -> dict[str, Any]:
    """``write_table``'s columns of ``schema`` from ``rows`` (dicts by field name; vectors as float32 lists)."""
    out = {}
    for f in schema:
        values = [r[f.name] for r in rows]
        out[f.name] = fixed_size_lists(values, f.type) if hasattr(f.type, "list_size") else values
    return out

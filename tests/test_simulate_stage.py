"""The simulate stage through run_stage: one row per candidate, chunking, determinism, failures."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
from test_simulate import HAND, cylinder, wrap_pose

from graspforge.artifacts import SchemaVersionError
from graspforge.artifacts.base import table_version, write_table
from graspforge.artifacts.candidates import CANDIDATES_TABLE
from graspforge.artifacts.objects import ObjectsReader
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.sim import GraspResult, Protocol, SimObject
from graspforge.stages.base import FinalizeResult, Stage
from graspforge.stages.simulate import SimulateConfig, SimulateStage, summary_table
from graspforge.store.workspace import Workspace

N_GOOD, N_FAR, N_PRUNED = 3, 2, 2  # 7 candidates per object


@dataclass
class StubObjectsConfig:
    ids: list[str] = field(default_factory=lambda: ["cyl_a", "cyl_b"])


class StubObjects(Stage):
    """Stands in for the objects stage: names objects (the simulate stage below builds cylinders)."""

    name = "objects"
    schema_version = ObjectsReader.schema_version
    config_type = StubObjectsConfig

    def units(self, config, inputs):
        return list(config.ids)

    def run_unit(self, config, inputs, unit, seed, out):
        return {"id": unit}

    def finalize(self, config, inputs, units, out):
        tables = {s.metadata[b"graspforge.table"].decode(): table_version(s) for s in ObjectsReader.tables}
        return FinalizeResult(counts={"objects": len(units)}, tables=tables)


@dataclass
class StubSampleConfig:
    objects: str = "objects:latest"


class StubSample(Stage):
    """Stands in for the sample stage: per object, good wraps, far-out wraps and pruned rows."""

    name = "sample"
    schema_version = 1
    config_type = StubSampleConfig

    def input_refs(self, config):
        return {"objects": config.objects}

    def input_files(self, config):  # like the real sample stage: the hand spec it placed poses for
        return [Path(HAND.source)]

    def units(self, config, inputs):
        return ["all"]

    def run_unit(self, config, inputs, unit, seed, out):
        for oid in ("cyl_a", "cyl_b"):
            write_table(out / "candidates" / f"{oid}.parquet", candidate_rows(oid), CANDIDATES_TABLE)
        return {}

    def finalize(self, config, inputs, units, out):
        return FinalizeResult(counts={}, tables={"candidates": 1})


def candidate_rows(oid: str) -> dict[str, Any]:
    good, q = wrap_pose(0.03)
    far, _ = wrap_pose(0.03, out=0.10)
    poses = [good + [0, 0, 0.002 * k] for k in range(N_GOOD)] + [far] * N_FAR + [good] * N_PRUNED
    n = len(poses)
    pruned = [False] * (N_GOOD + N_FAR) + [True] * N_PRUNED
    t = HAND.grasp_type_names.index("medium_wrap")
    return {
        "object_id": [oid] * n, "candidate": list(range(n)), "point_index": [0] * n, "sample_index": [0] * n,
        "depth_index": [0] * n,
        "rotation_index": [0] * n, "type_index": [t] * n, "grasp_type": ["medium_wrap"] * n,
        "point": [[0.03, 0.0, 0.0]] * n, "normal": [[1.0, 0.0, 0.0]] * n, "depth_m": [0.0] * n,
        "rotation_rad": [0.0] * n, "wrist_pos": [p.tolist() for p in poses], "wrist_quat": [q.tolist()] * n,
        "pruned": pruned, "prune_reason": ["penetration" if p else "" for p in pruned],
        "open_penetration_m": [0.02 if p else 0.0 for p in pruned],
    }


class CylinderSimulate(SimulateStage):
    """The real simulate stage, its objects built here (6 cm cylinders) instead of read from a library."""

    def load_object(self, inputs, object_id: str) -> SimObject:
        return dataclasses.replace(cylinder(), id=object_id)


@pytest.fixture
def ws(tmp_path: Path) -> Workspace:
    ws = Workspace(tmp_path / "ws")
    run_stage(StubObjects(), StubObjectsConfig(), ws, executor=LocalExecutor(1))
    run_stage(StubSample(), StubSampleConfig(), ws, executor=LocalExecutor(1))
    return ws


def simulate(ws: Workspace, force: bool = False, **kw):
    return run_stage(CylinderSimulate(), SimulateConfig(**kw), ws, executor=LocalExecutor(1), force=force)


def grasps(art) -> dict[str, list]:
    return (pq.read_table(art.path / "grasps")
            .sort_by([("object_id", "ascending"), ("candidate", "ascending")]).to_pydict())


@pytest.mark.parametrize("chunk_size", [3, 100])
def test_one_row_per_candidate_and_labels(ws: Workspace, chunk_size: int) -> None:
    result = simulate(ws, chunk_size=chunk_size)
    art = result.artifact
    n = N_GOOD + N_FAR + N_PRUNED
    assert result.units_total == 2 * (-(-n // chunk_size))
    rows = grasps(art)
    assert len(rows["candidate"]) == 2 * n and rows["candidate"] == list(range(n)) * 2
    reasons = rows["failure_reason"][:n]
    assert reasons == [""] * N_GOOD + ["no_contact"] * N_FAR + ["pruned"] * N_PRUNED
    assert rows["success"][:n] == [True] * N_GOOD + [False] * (N_FAR + N_PRUNED)
    assert rows["robust"][:n] == rows["success"][:n]  # the wraps hold under every gravity direction
    assert rows["held_pz"][:n] == [True] * N_GOOD + [None] * (N_FAR + N_PRUNED)  # null = not tested
    assert all(s > 0 for s in rows["robust_steps"][:N_GOOD]) and not any(rows["robust_steps"][N_GOOD:n])
    assert all(s == 0 for s in rows["steps"][n - N_PRUNED:n]) and all(s > 0 for s in rows["steps"][:N_GOOD])
    assert all(len(t) == 20 for t in rows["theta"])
    m = art.manifest
    assert m["counts"]["candidates"] == 2 * n and m["counts"]["pruned"] == 2 * N_PRUNED
    assert m["counts"]["valid"] == 2 * N_GOOD and m["counts"]["steps"] == sum(rows["steps"])
    assert m["params"]["protocol"]["physics"]["timestep"] == 0.002  # every constant is in the manifest
    assert m["params"]["objects"].startswith("objects:") and m["tables"] == {"grasps": 3}
    cand = candidate_rows("cyl_a")  # nothing was re-centred: the label poses are the candidates'
    assert m["summary"]["recentred"] == {"moved": 0, "valid": 0, "robust": 0}
    assert all(v == [0.0, 0.0, 0.0] for v in rows["wrist_shift"])
    np.testing.assert_allclose(rows["wrist_pos"][:n], cand["wrist_pos"], atol=1e-7)
    assert m["params"]["protocol"]["robust"]["gravity_m_s2"] == 9.81 and m["summary"]["valid_criterion"] == "robust"
    assert m["counts"]["robust"] == 2 * N_GOOD and m["summary"]["robust"]["held_all"] == 2 * N_GOOD
    wrap = next(r for r in m["summary"]["table_i"] if r["grasp_type"] == "medium_wrap")
    assert wrap["valid"] == 2 * N_GOOD and wrap["proportion"] == 1.0
    assert wrap["success_rate"] == pytest.approx(N_GOOD / (N_GOOD + N_FAR)) and wrap["robust"] == 2 * N_GOOD
    assert wrap["gates"] == {"penetration": 0, "self_collision": 0, "missing_key_links": 0, "not_reproducible": 0}
    assert summary_table(m["summary"]).row_count == len(HAND.grasp_type_names) + 1


def test_a_recentred_grasp_is_written_at_its_moved_wrist() -> None:
    """The row of a candidate that ``protocol.recentre`` moved carries the moved wrist and the move."""
    from graspforge.stages.simulate import _columns

    rows = {k: np.asarray(v) for k, v in candidate_rows("cyl_a").items()}
    theta = HAND.couple(HAND.grasp_type("medium_wrap").open)
    results = [dataclasses.replace(GraspResult.pruned(theta), wrist_shift=np.array([0.004, -0.002, 0.0]) * (i == 1))
               for i in range(len(rows["candidate"]))]
    out = _columns(rows, results)
    np.testing.assert_allclose(out["wrist_pos"][1], rows["wrist_pos"][1] + [0.004, -0.002, 0.0], atol=1e-7)
    np.testing.assert_allclose(out["wrist_shift"][1], [0.004, -0.002, 0.0], atol=1e-9)
    np.testing.assert_allclose(out["wrist_pos"][0], rows["wrist_pos"][0], atol=1e-7)
    assert out["wrist_shift"][0] == [0.0, 0.0, 0.0]


def test_same_inputs_same_artifact_any_chunking(ws: Workspace) -> None:
    first = simulate(ws, chunk_size=4).artifact
    again = simulate(ws, chunk_size=4, force=True).artifact
    assert again.manifest["content_hash"] == first.manifest["content_hash"]
    other = simulate(ws, chunk_size=2).artifact
    assert other.id != first.id and grasps(other) == grasps(first)


def test_unstable_physics_is_a_row_not_a_crash(ws: Workspace) -> None:
    art = simulate(ws, protocol=Protocol(gravity=(0.0, 0.0, -1e12))).artifact
    rows = grasps(art)
    assert len(rows["candidate"]) == 2 * (N_GOOD + N_FAR + N_PRUNED)
    assert set(rows["failure_reason"]) == {"unstable_physics", "no_contact", "pruned"}
    assert not any(rows["success"]) and art.manifest["summary"]["failures"]["unstable_physics"] == 2 * N_GOOD


def test_real_object_library_end_to_end(tmp_path: Path) -> None:
    """objects (real stage, a procedural can) → candidates → simulate (the real SimulateStage)."""
    from graspforge.stages.objects import ObjectsConfig, ObjectsStage

    manifest = tmp_path / "objects_manifest.yaml"
    manifest.write_text("version: 1\nprocedural: {seed: 0, density: 400.0, friction: 0.8, test_count: 0, "
                        "categories: {can: {count: 1}}}\n")
    ws = Workspace(tmp_path / "ws")
    objects = run_stage(ObjectsStage(), ObjectsConfig(manifest=manifest, surface_samples=64), ws,
                        executor=LocalExecutor(1)).artifact
    # candidates come from a stub: the sample stage's FCL pruning is its own engineer's test
    run_stage(RealObjectSample(), StubSampleConfig(objects=objects.ref), ws, executor=LocalExecutor(1))
    art = run_stage(SimulateStage(), SimulateConfig(chunk_size=3), ws, executor=LocalExecutor(1)).artifact
    rows = grasps(art)
    assert rows["object_id"] == ["can_000"] * 5 and rows["candidate"] == list(range(5))
    assert rows["failure_reason"] == ["", "", "no_contact", "no_contact", "pruned"]
    assert rows["success"] == [True, True, False, False, False]  # the two wraps at its middle hold
    assert art.inputs["objects"] == objects.id and art.manifest["counts"]["simulated"] == 4


class RealObjectSample(StubSample):
    """Candidates around the real can: two wraps at its middle, two far out, one pruned."""

    def run_unit(self, config, inputs, unit, seed, out):
        from graspforge.artifacts.objects import ObjectsReader

        library = ObjectsReader(inputs["objects"])
        (oid,) = library.ids
        record = library.object(oid)
        radius = float(np.abs(record.vertices[:, 0]).max())
        rows = candidate_rows(oid)
        good, q = wrap_pose(radius)
        far, _ = wrap_pose(radius, out=0.10)
        rows = {k: v[:5] for k, v in rows.items()}
        good = good - [0, 0, 0.005]  # 5 mm below the centre (level with it, the fingers overlap: self_collision)
        back, _ = wrap_pose(radius, out=0.002)
        rows["wrist_pos"] = [good.tolist(), (back - [0, 0, 0.005]).tolist(), far.tolist(), far.tolist(),
                             good.tolist()]
        rows["pruned"] = [False, False, False, False, True]
        write_table(out / "candidates" / f"{oid}.parquet", rows, CANDIDATES_TABLE)
        return {}


class StaleSample(StubSample):
    """A sample artifact written by an older graspforge: its candidates table is version 0."""

    def finalize(self, config, inputs, units, out):
        return FinalizeResult(counts={}, tables={"candidates": 0})


def test_stale_candidates_artifact_is_refused_by_name(tmp_path: Path) -> None:
    ws = Workspace(tmp_path / "ws")
    run_stage(StubObjects(), StubObjectsConfig(), ws, executor=LocalExecutor(1))
    stale = run_stage(StaleSample(), StubSampleConfig(), ws, executor=LocalExecutor(1)).artifact
    with pytest.raises(SchemaVersionError) as err:
        simulate(ws, candidates=stale.ref)
    assert str(err.value) == (f"{stale.ref}: table candidates schema version 0, this graspforge reads 1; rebuild it")
    assert err.value.exit_code == 3


def test_grasps_reader_valid_mask_follows_the_configured_criterion(ws: Workspace) -> None:
    """Downstream stages ask the reader for valid grasps; the run's valid_criterion is the default."""
    from graspforge.artifacts.grasps import GraspsReader
    from graspforge.core.errors import InvalidInputError

    n = N_GOOD + N_FAR + N_PRUNED
    expected = np.array([True] * N_GOOD + [False] * (N_FAR + N_PRUNED))
    robust = GraspsReader(simulate(ws).artifact)
    assert robust.valid_criterion == "robust"
    assert np.array_equal(robust.valid_mask("cyl_a"), expected) and robust.valid_mask("cyl_b").shape == (n,)
    art = simulate(ws, valid_criterion="success").artifact
    success = GraspsReader(art)  # the wraps are robust too, so both labels agree here
    assert success.valid_criterion == "success" and art.manifest["params"]["valid_criterion"] == "success"
    assert np.array_equal(success.valid_mask("cyl_a"), expected)
    assert np.array_equal(success.valid_mask("cyl_a", criterion="robust"), expected)
    with pytest.raises(InvalidInputError, match="unknown valid criterion"):
        success.valid_mask("cyl_a", criterion="held")

"""The ``sample`` stage end to end on a tiny objects artifact: table, determinism, bad input, CLI."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from test_cli import cli

from graspforge.core.errors import InvalidInputError
from graspforge.core.transforms import quat_to_matrix
from graspforge.hand import load_hand
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.sample import SampleConfig, SampleStage
from graspforge.store.workspace import Workspace, sha256_file

TINY = """
version: 1
procedural:
  seed: 5
  density: 500.0
  friction: 0.8
  test_count: 1
  categories:
    mug: {count: 1, affordance: true}
    ball: {count: 1, affordance: false}
"""
SMOKE = {"num_points": 8, "depths": 3, "rotations": 4}
HAND = load_hand()


@pytest.fixture(scope="module")
def objects_ws(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("sample")
    (root / "objects.yaml").write_text(TINY)
    config = ObjectsConfig(manifest=root / "objects.yaml", surface_samples=128)
    run_stage(ObjectsStage(), config, Workspace(root / "ws"), executor=LocalExecutor(1))
    return root / "ws"


@pytest.fixture
def ws(objects_ws: Path, tmp_path: Path) -> Workspace:
    """A private copy of the workspace holding the objects artifact."""
    import shutil

    shutil.copytree(objects_ws, tmp_path / "ws")
    return Workspace(tmp_path / "ws")


def run(ws: Workspace, force: bool = False, **kw):
    return run_stage(SampleStage(), SampleConfig(**{**SMOKE, **kw}), ws, executor=LocalExecutor(1), force=force)


def test_table_per_object_and_counts(ws: Workspace) -> None:
    art = run(ws).artifact
    ids = Workspace(ws.root).resolve("objects:latest")
    object_ids = pq.read_table(ids.path / "objects.parquet").column("id").to_pylist()
    per_object = 8 * 3 * 4 * 5
    assert art.counts["objects"] == 2 and art.counts["candidates"] == 2 * per_object
    assert art.counts["kept"] + art.counts["pruned"] == art.counts["candidates"]
    assert art.counts["pruned_by_reason"] == {"open_hand_penetrates": art.counts["pruned"]}
    assert sum(t["pruned"] for t in art.manifest["summary"]["per_type"].values()) == art.counts["pruned"]
    assert 0 < art.counts["pruned"] < art.counts["candidates"]
    for object_id in object_ids:
        t = pq.read_table(art.path / "candidates" / f"{object_id}.parquet")
        assert t.num_rows == per_object and set(t.column("object_id").to_pylist()) == {object_id}
        ids_ = t.column("candidate").to_numpy()
        assert np.array_equal(ids_, np.arange(per_object))  # all five types: the ids are dense and ordered
        k, d, r, ty = (t.column(c).to_numpy().astype(np.int64)
                       for c in ("point_index", "depth_index", "rotation_index", "type_index"))
        assert np.array_equal(ids_, ((k * 3 + d) * 4 + r) * 5 + ty)
        assert t.column("grasp_type").to_pylist()[:5] == HAND.grasp_type_names
        point = np.stack(t.column("point").to_numpy(zero_copy_only=False)).astype(np.float64)
        normal = np.stack(t.column("normal").to_numpy(zero_copy_only=False)).astype(np.float64)
        pos = np.stack(t.column("wrist_pos").to_numpy(zero_copy_only=False)).astype(np.float64)
        quat = np.stack(t.column("wrist_quat").to_numpy(zero_copy_only=False)).astype(np.float64)
        depth = t.column("depth_m").to_numpy().astype(np.float64)
        assert np.allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-6)
        rot = quat_to_matrix(quat)
        assert np.allclose(rot[:, :, 0], -normal, atol=1e-6)  # palm +x along the inward normal
        # each type's own grasp centre lies at p + d a
        g = np.stack([HAND.grasp_centre_of(name) for name in t.column("grasp_type").to_pylist()])
        centre = pos + np.einsum("nij,nj->ni", rot, g)
        assert np.allclose(centre, point - depth[:, None] * normal, atol=1e-6)
        assert np.allclose(np.unique(depth), [-0.035, -0.03, -0.025], atol=1e-7)
        assert np.allclose(np.unique(t.column("rotation_rad").to_numpy()), np.deg2rad([0, 90, 180, 270]), atol=1e-6)
        pruned = t.column("pruned").to_numpy(zero_copy_only=False)
        pen = t.column("open_penetration_m").to_numpy()
        reasons = np.array(t.column("prune_reason").to_pylist())
        assert np.array_equal(pruned, pen > 0.002) and np.all(pen >= 0)
        assert set(reasons[pruned]) <= {"open_hand_penetrates"} and set(reasons[~pruned]) <= {""}


def test_deterministic_and_seeded(ws: Workspace) -> None:
    first = run(ws).artifact
    files = {p: (first.path / p).read_bytes() for p in first.manifest["files"]}
    again = run(ws, force=True).artifact
    assert {p: (again.path / p).read_bytes() for p in again.manifest["files"]} == files
    other = run(ws, seed=1).artifact
    assert other.id != first.id and other.counts["candidates"] == first.counts["candidates"]


def test_fps_start_changes_with_seed(ws: Workspace) -> None:
    a, b = run(ws).artifact, run(ws, seed=1).artifact
    key = next(iter(a.manifest["summary"]["per_object"]))
    first = [pq.read_table(x.path / "candidates" / f"{key}.parquet").column("sample_index").to_numpy() for x in (a, b)]
    assert first[0][0] != first[1][0]
    assert len(np.unique(first[0])) == len(np.unique(first[1])) == 8


def test_subsets_by_split_ids_and_types(ws: Workspace) -> None:
    test_only = run(ws, split="test").artifact
    assert test_only.counts["objects"] == 1
    objects = Workspace(ws.root).resolve("objects:latest")
    one = pq.read_table(objects.path / "objects.parquet").column("id").to_pylist()[0]
    art = run(ws, object_ids=[one], grasp_types=["medium_wrap", "pen_pinch"]).artifact
    t = pq.read_table(art.path / "candidates" / f"{one}.parquet")
    assert art.counts["objects"] == 1 and t.num_rows == 8 * 3 * 4 * 2
    assert set(t.column("type_index").to_pylist()) == {1, 4} and np.all(np.diff(t.column("candidate").to_numpy()) > 0)


@pytest.mark.parametrize("kw, needle", [
    ({"object_ids": ["no_such_object"]}, "no_such_object"),
    ({"grasp_types": ["power_fist"]}, "power_fist"),
    ({"num_points": 0}, "num_points"),
    ({"depths": 0}, "depths"),
    ({"rotations": 0}, "rotations"),
    ({"num_points": 10_000}, "surface samples"),
    ({"split": "validation"}, "validation"),
])
def test_bad_input_writes_nothing(ws: Workspace, kw: dict, needle: str) -> None:
    with pytest.raises(InvalidInputError, match=needle):
        run(ws, **kw)
    assert ws.artifacts("sample") == [] and not (ws.root / ".staging" / "sample").exists()


def test_cli_sample_and_show(ws: Workspace) -> None:
    result = cli(ws.root, "sample", "--num-points", "4", "--depths", "2", "--rotations", "3", "--shard", "0/1")
    assert result.exit_code == 0, result.output
    art = ws.resolve("sample:latest")
    assert art.counts["candidates"] == 2 * 4 * 2 * 3 * 5 and art.params["num_points"] == 4
    shown = cli(ws.root, "artifacts", "show", "sample:latest")
    assert shown.exit_code == 0 and "medium_wrap" in shown.output and "pruned" in shown.output
    bad = cli(ws.root, "sample", "--num-points", "0")
    assert bad.exit_code == InvalidInputError.exit_code and "num_points" in bad.output + str(bad.exception)


def test_config_is_plain_data() -> None:
    fields = {f.name: f.default for f in dataclasses.fields(SampleConfig) if f.default is not dataclasses.MISSING}
    assert fields["num_points"] == 512 and fields["depths"] == 15 and fields["rotations"] == 24
    assert SampleConfig().grasp_types == HAND.grasp_type_names


def test_the_hand_is_an_input_hashed_into_the_id(ws: Workspace, tmp_path: Path) -> None:
    from graspforge.orchestration.runner import plan_stage

    spec = Path(HAND.source)
    edited = tmp_path / "hands" / spec.name
    edited.parent.mkdir()
    edited.write_text(spec.read_text() + "\n# an edit that changes no value, only the file's bytes\n")
    default = plan_stage(SampleStage(), SampleConfig(**SMOKE), ws)
    other = plan_stage(SampleStage(), SampleConfig(**SMOKE, hand=str(edited)), ws)
    assert default.input_files == {spec.name: sha256_file(spec)}
    assert other.input_files == {spec.name: sha256_file(edited)} and other.artifact_id != default.artifact_id
    with pytest.raises(InvalidInputError):
        plan_stage(SampleStage(), SampleConfig(**SMOKE, hand="no_such_hand"), ws)

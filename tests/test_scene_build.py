"""Stage scene-build: settling physics, removals, per-scene seeds, shards, resume, the reader."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import kill_after_units, subprocess_env

from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.core.errors import ArtifactNotFoundError, InvalidInputError
from graspforge.core.transforms import quat_to_matrix
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import Shard, run_stage
from graspforge.scene.settle import SceneSimulator, Settle, Table
from graspforge.sim.model import SimObject
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.scene_build import SceneBuildConfig, SceneBuildStage
from graspforge.store.workspace import Workspace

MANIFEST = """
version: 1
procedural:
  seed: 11
  density: 500.0
  friction: 0.8
  test_count: 2
  categories:
    mug: {count: 2, affordance: true}
    box: {count: 2, affordance: false}
    can: {count: 2, affordance: false}
"""


@pytest.fixture(scope="module")
def seeded(tmp_path_factory) -> Path:
    """A workspace holding a six-object library (four train, two test), copied per test."""
    root = tmp_path_factory.mktemp("scenes")
    (root / "objects.yaml").write_text(MANIFEST)
    run_stage(ObjectsStage(), ObjectsConfig(manifest=root / "objects.yaml", surface_samples=256),
              Workspace(root / "ws"), executor=LocalExecutor(1))
    return root / "ws"


@pytest.fixture
def ws(seeded: Path, tmp_path: Path) -> Workspace:
    shutil.copytree(seeded, tmp_path / "ws")
    return Workspace(tmp_path / "ws")


def library(ws: Workspace) -> ObjectsReader:
    return ObjectsReader(ws.resolve("objects:latest"))


def config(**kw) -> SceneBuildConfig:
    return SceneBuildConfig(**{"train_scenes": 4, "test_scenes": 2, "objects_per_scene": 2, "block_size": 2, **kw})


def build(ws: Workspace, executor=None, **kw):
    return run_stage(SceneBuildStage(), config(**kw), ws, executor=executor or LocalExecutor(1))


def convex_depth(parts_a: list[np.ndarray], parts_b: list[np.ndarray]) -> float:
    """Deepest FCL (GJK/EPA) penetration between two sets of posed convex parts (m; 0 when apart)."""
    import fcl
    import trimesh

    def convex(points: np.ndarray) -> fcl.CollisionObject:
        hull = trimesh.convex.convex_hull(points)
        faces = np.hstack([np.full((len(hull.faces), 1), 3), hull.faces]).ravel()
        return fcl.CollisionObject(fcl.Convex(hull.vertices, len(hull.faces), faces), fcl.Transform())

    request = fcl.CollisionRequest(num_max_contacts=16, enable_contact=True)
    depth = 0.0
    for a in parts_a:
        for b in parts_b:
            result = fcl.CollisionResult()
            if fcl.collide(convex(a), convex(b), request, result):
                depth = max(depth, max(c.penetration_depth for c in result.contacts))
    return depth


def posed_parts(obj: SimObject, pose: np.ndarray) -> list[np.ndarray]:
    return [p @ quat_to_matrix(pose[3:]).T + pose[:3] for p in obj.parts]


def test_two_objects_dropped_on_one_spot_do_not_interpenetrate(ws: Workspace) -> None:
    lib = library(ws)
    mug, box = (SimObject.from_record(lib.object(lib.split("train")[i])) for i in (0, 2))
    sim = SceneSimulator([box, mug], Table(), Settle())
    start = np.array([[0.0, 0.0, sim.radii[0] + 0.01, 1, 0, 0, 0],
                      [0.0, 0.0, 2 * sim.radii[0] + sim.radii[1] + 0.02, 1, 0, 0, 0]])
    result = sim.settle(start)
    assert result.kept.all() and result.settled
    assert result.poses[1, 2] > result.poses[0, 2]  # the mug came to rest on the box
    depth = convex_depth(posed_parts(box, result.poses[0]), posed_parts(mug, result.poses[1]))
    assert depth <= 0.002 and result.max_penetration_m <= 0.002


def test_an_object_dropped_off_the_table_is_removed_and_counted(ws: Workspace) -> None:
    lib = library(ws)
    objs = [SimObject.from_record(lib.object(i)) for i in lib.split("train")[:2]]
    sim = SceneSimulator(objs, Table(size_m=(0.6, 0.6, 0.05)), Settle())
    start = np.array([[0.0, 0.0, sim.radii[0] + 0.01, 1, 0, 0, 0],
                      [0.5, 0.0, sim.radii[1] + 0.01, 1, 0, 0, 0]])  # beyond the edge at x = 0.3
    result = sim.settle(start)
    assert result.kept.tolist() == [True, False]
    assert result.reasons == ["", "fell_off_table"]
    assert result.removed() == {"fell_off_table": 1, "left_workspace": 0, "not_at_rest": 0}


def test_objects_at_rest_outside_the_workspace_are_removed(ws: Workspace) -> None:
    lib = library(ws)
    objs = [SimObject.from_record(lib.object(i)) for i in lib.split("train")[2:4]]  # boxes: they do not roll
    sim = SceneSimulator(objs, Table(), dataclasses.replace(Settle(), workspace_m=0.5))
    start = np.array([[0.0, 0.0, sim.radii[0] + 0.01, 1, 0, 0, 0],
                      [0.4, 0.0, sim.radii[1] + 0.01, 1, 0, 0, 0]])
    result = sim.settle(start)
    assert result.reasons == ["", "left_workspace"] and result.settled and result.passes == 2


def test_stage_builds_scenes_from_one_split_each(ws: Workspace) -> None:
    art = build(ws).artifact
    reader = ScenesReader(art)
    lib = library(ws)
    assert reader.scene_ids() == ["train_00000", "train_00001", "train_00002", "train_00003",
                                  "test_00000", "test_00001"]
    for sid in reader.scene_ids():
        scene = reader.scene(sid)
        assert {lib.row(p.object_id)["split"] for p in scene.objects} <= {scene.split}
        assert [p.instance for p in scene.objects] == list(range(2, 2 + len(scene.objects)))
        for p in scene.objects:
            assert np.all(np.abs(p.position[:2]) < 0.5) and 0 < p.position[2] < 0.3
            assert np.isclose(np.linalg.norm(p.quat), 1.0)
    rows = reader.table.to_pylist()
    removed = sum(r["fell_off_table"] + r["left_workspace"] + r["not_at_rest"] for r in rows)
    assert art.counts["dropped"] == 12 == art.counts["objects"] + removed
    assert art.counts["scenes"] == 6 and art.manifest["work_items"] == 6
    with pytest.raises(ArtifactNotFoundError, match="no scene 'train_00009'"):
        reader.scene("train_00009")


def test_scene_k_is_the_same_whatever_the_block_size_or_executor(ws: Workspace, tmp_path: Path) -> None:
    one = ScenesReader(build(ws, block_size=1).artifact)
    other_ws = Workspace(tmp_path / "other")
    shutil.copytree(ws.root / "objects", other_ws.root / "objects")
    three = ScenesReader(build(other_ws, executor=LocalExecutor(2), block_size=3).artifact)
    assert one.object_table.sort_by("scene_id").equals(three.object_table.sort_by("scene_id"))


def test_shards_then_resume_give_the_unsharded_bytes(ws: Workspace, tmp_path: Path) -> None:
    reference = build(ws).artifact
    sharded_ws = Workspace(tmp_path / "sharded")
    shutil.copytree(ws.root / "objects", sharded_ws.root / "objects")
    first = run_stage(SceneBuildStage(), config(), sharded_ws, executor=LocalExecutor(1), shard=Shard(0, 2))
    assert first.artifact is None
    published = run_stage(SceneBuildStage(), config(), sharded_ws, executor=LocalExecutor(1)).artifact
    assert published.id == reference.id and published.manifest["content_hash"] == reference.manifest["content_hash"]


SCRIPT = """
import sys
from pathlib import Path
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.stages.scene_build import SceneBuildConfig, SceneBuildStage
from graspforge.store.workspace import Workspace
if __name__ == "__main__":
    run_stage(SceneBuildStage(), SceneBuildConfig(train_scenes=6, test_scenes=0, objects_per_scene=2, block_size=1),
              Workspace(Path(sys.argv[1])), executor=LocalExecutor(1))
"""


def test_sigkill_mid_run_then_resume_is_identical(ws: Workspace, tmp_path: Path) -> None:
    cfg = {"train_scenes": 6, "test_scenes": 0, "block_size": 1}
    whole = Workspace(tmp_path / "whole")
    shutil.copytree(ws.root / "objects", whole.root / "objects")
    reference = build(whole, **cfg).artifact
    (tmp_path / "run.py").write_text(SCRIPT)
    proc = subprocess.Popen([sys.executable, str(tmp_path / "run.py"), str(ws.root)], env=subprocess_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kill_after_units(proc, ws, 2)
    assert ws.artifacts("scene-build") == []
    resumed = build(ws, **cfg)
    assert resumed.units_run < 6
    assert resumed.artifact.manifest["content_hash"] == reference.manifest["content_hash"]


def test_too_few_objects_in_a_split_is_invalid_input(ws: Workspace) -> None:
    with pytest.raises(InvalidInputError, match="the test split has 2 objects, fewer than objects_per_scene=3"):
        build(ws, objects_per_scene=3)

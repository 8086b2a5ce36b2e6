"""collide on a hand-built scene (a neighbour blocks one grasp and not its mirror; the table blocks a grasp
from below); collide and label through the runner on a tiny real pipeline (counts add up, executors agree,
every label follows its rule and traces back to its grasp)."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh
from conftest import tiny_scene_pipeline
from test_simulate import HAND, R_WRAP, wrap_pose

from graspforge.artifacts.grasps import Criterion, GraspsReader
from graspforge.artifacts.labels import LabelsReader
from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scene_grasps import REMOVAL_REASONS, SceneGraspsReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.artifacts.views import ViewsReader
from graspforge.core.errors import InvalidInputError
from graspforge.core.transforms import matrix_to_quat, quat_to_matrix
from graspforge.hand.grasp_filter import FilteredScene, ObjectGrasps, PlacedObject, SceneGraspFilter
from graspforge.hand.scene_collision import FREE, ConvexObject, SceneCollider
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.scene.labeling import NEGATIVE, POSITIVE, UNKNOWN, affordance_masks, denormalise_theta
from graspforge.scene.rgbd import Camera
from graspforge.stages.collide import CollideConfig, CollideStage
from graspforge.stages.label import LabelConfig, LabelStage
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.render import RenderConfig, RenderStage
from graspforge.stages.scene_build import SceneBuildConfig, SceneBuildStage
from graspforge.store.workspace import Workspace

CYL = trimesh.creation.cylinder(radius=0.03, height=0.15, sections=32)
BLOCK = trimesh.creation.box(extents=(0.05, 0.20, 0.15))
RZ180 = np.diag([-1.0, -1.0, 1.0])
WRAP = HAND.grasp_type_names.index("medium_wrap")
OUT = 0.07  # the wrap pose backed off until the open hand clears the cylinder, as a sampled grasp's does


def _grasps() -> ObjectGrasps:
    """The cylinder's three grasps: blocked by the neighbour, its free mirror, from below (through the table)."""
    wrist0, _ = wrap_pose(0.03, OUT)
    below = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]).T  # palm +x (approach) = object +z
    rotations = np.array([R_WRAP, RZ180 @ R_WRAP, below])
    points = np.array([[0.03, 0.0, 0.0], [-0.03, 0.0, 0.0], [0.0, 0.0, -0.075]])
    close = HAND.couple(HAND.grasp_type("medium_wrap").close)
    return ObjectGrasps(
        point_index_all=np.array([0, 1, 2]), type_index_all=np.full(3, WRAP), points=points,
        candidate=np.array([4, 9, 14]), point_index=np.array([0, 1, 2]), type_index=np.full(3, WRAP),
        robust=np.ones(3, dtype=bool), depth_m=np.zeros(3), point=points,
        wrist_pos=np.array([wrist0, RZ180 @ wrist0, [0.0, 0.0, -0.12]]),
        wrist_quat=np.array([matrix_to_quat(r) for r in rotations]), wrist_rot=rotations, theta=np.tile(close, (3, 1)))


def _scene(block_x: float) -> list[PlacedObject]:
    """The cylinder (with its grasps) and a block without grasps at ``block_x``, both on the table."""
    cyl, block = np.eye(4), np.eye(4)
    cyl[:3, 3], block[:3, 3] = [0.0, 0.0, 0.075], [block_x, 0.0, 0.075]
    return [PlacedObject(2, "cyl", cyl, ConvexObject.from_parts([CYL.vertices]), _grasps()),
            PlacedObject(3, "block", block, ConvexObject.from_parts([BLOCK.vertices]), None)]


def _filter(margin_m: float = 0.002, pregrasp_m: float = 0.05, closing_poses: int | None = None) -> SceneGraspFilter:
    """The stage's filter (its default approach step, tolerance and closing poses unless given)."""
    config = CollideConfig()
    return SceneGraspFilter(HAND, margin=margin_m, pregrasp=pregrasp_m, approach_step=config.approach_step_m,
                            approach_tolerance=config.approach_tolerance_m,
                            closing_poses=config.closing_poses if closing_poses is None else closing_poses)


def collide_scene(objects: list[PlacedObject], margin_m: float = 0.002, pregrasp_m: float = 0.05) -> FilteredScene:
    return _filter(margin_m, pregrasp_m)(objects, (0.8, 0.8))


def test_neighbour_blocks_one_grasp_and_not_its_mirror_and_the_table_blocks_one_from_below() -> None:
    found = collide_scene(_scene(block_x=0.13 + OUT))
    grasps, points, counts = found.grasps, found.points, found.counts
    assert list(grasps["candidate"]) == [9]  # only the mirror on the free side survives
    assert grasps["grasp_type"] == ["medium_wrap"] and grasps["instance"].tolist() == [2]
    np.testing.assert_allclose(grasps["point"][0], [-0.03, 0.0, 0.075])  # moved by the object's pose
    np.testing.assert_allclose(grasps["wrist_pos"][0], RZ180 @ wrap_pose(0.03, OUT)[0] + [0.0, 0.0, 0.075])
    assert counts["pregrasp_table"] + counts["open_table"] + counts["grasp_table"] == 1
    assert counts["pregrasp_object"] + counts["open_object"] + counts["grasp_object"] == 1
    assert counts["grasps_in"] == 3 and counts["kept"] == 1 and counts["objects_without_grasps"] == 1
    assert points["kept"].tolist() == [0, 1, 0] and points["valid"].tolist() == [1, 1, 1]
    # each grasp checked until its first hit: the survivor at the three poses, the closing and the approach
    survivor = 3 + len(_filter().closing) + 2 * len(_filter().sweep) - 1
    assert 1 + 1 + survivor <= found.checks <= 1 + 3 + survivor


def test_without_the_neighbour_both_side_grasps_stay() -> None:
    found = collide_scene(_scene(block_x=0.35 + OUT))
    assert sorted(found.grasps["candidate"]) == [4, 9] and found.counts["kept"] == 2


def test_the_pre_grasp_back_off_is_what_the_neighbour_blocks() -> None:
    """At the wrist pose the open hand clears the neighbour; backed off 5 cm along the approach it does not."""
    at_wrist = collide_scene(_scene(block_x=0.13 + OUT), margin_m=0.0, pregrasp_m=0.0)
    backed_off = collide_scene(_scene(block_x=0.13 + OUT), margin_m=0.0, pregrasp_m=0.05)
    assert 4 in at_wrist.grasps["candidate"] and 4 not in backed_off.grasps["candidate"]
    assert backed_off.counts["pregrasp_object"] == 1


def test_margin_removes_a_near_miss() -> None:
    """Moving the neighbour out until the grasp is just free; a 1 cm margin then removes it again."""
    x = next(x for x in np.arange(0.13 + OUT, 0.40 + OUT, 0.0025)
             if 4 in collide_scene(_scene(x), margin_m=0.0).grasps["candidate"])
    assert 4 not in collide_scene(_scene(x), margin_m=0.01).grasps["candidate"]


HAND_AT = np.array([0.0, 0.0, 0.5])  # the hand of the approach tests: palm frame = world frame moved up (no table)
BEHIND_THUMB = (0.03, 0.065, 0.11)  # palm frame: between the palm's face (x = 0.01) and the open thumb, under it
BESIDE_THUMB = (0.03, -0.015, 0.11)  # the same in front of the fingers, clear of the thumb
PLATE = (0.03, 0.05, 0.04)  # m, the box's extents


def _box(instance: int, centre: tuple[float, float, float], extents: tuple[float, float, float],
         grasped: bool) -> PlacedObject:
    """A box at ``centre`` in the palm frame of the hand at ``HAND_AT`` (palm +x = world +x, the approach); when
    ``grasped``, its one grasp is the open medium wrap at that wrist pose."""
    pose = np.eye(4)
    pose[:3, 3] = HAND_AT + centre
    open_ = HAND.couple(HAND.grasp_type("medium_wrap").open)
    grasps = ObjectGrasps(
        point_index_all=np.array([0]), type_index_all=np.array([WRAP]), points=np.zeros((1, 3)),
        candidate=np.array([0]), point_index=np.array([0]), type_index=np.array([WRAP]), robust=np.ones(1, bool),
        depth_m=np.zeros(1), point=np.zeros((1, 3)), wrist_pos=-np.asarray(centre)[None],
        wrist_quat=np.array([[1.0, 0.0, 0.0, 0.0]]), wrist_rot=np.eye(3)[None], theta=open_[None])
    box = trimesh.creation.box(extents=extents)
    return PlacedObject(instance, f"box{instance}", pose, ConvexObject.from_parts([box.vertices]),
                        grasps if grasped else None)


def test_an_approach_sweeping_the_thumb_through_its_own_object_is_removed() -> None:
    """The open hand at the wrist pose clears the box (it lies under the thumb); 5 cm back the box is in front of
    the thumb, so the straight approach drives the thumb through its edge. In front of the fingers it is kept."""
    box = _box(1, BEHIND_THUMB, PLATE, grasped=True)
    at_wrist = SceneCollider(HAND, [(box.shapes, box.pose)], table_top_z=None)
    open_ = HAND.couple(HAND.grasp_type("medium_wrap").open)
    assert at_wrist.check(HAND_AT[None], np.array([[1.0, 0.0, 0.0, 0.0]]), open_).tolist() == [FREE]
    under = collide_scene([box])
    assert under.counts["kept"] == 0 and under.counts["approach_own"] == 1
    assert sum(under.counts[r] for r in REMOVAL_REASONS) == 1
    clear = collide_scene([_box(1, BESIDE_THUMB, PLATE, grasped=True)])
    assert clear.counts["kept"] == 1 and clear.grasps["object_id"] == ["box1"]


def test_a_neighbour_the_palm_sweeps_through_removes_the_grasp() -> None:
    """A 1 cm cube 3 cm behind the palm's centre: 3 mm behind its back at the wrist pose, 3 mm in front of its
    face at the pre-grasp pose (the palm is 3 cm thick, the approach 5 cm), so only the sweep meets it."""
    scene = [_box(1, BESIDE_THUMB, PLATE, grasped=True), _box(2, (-0.03, -0.02, 0.05), (0.01, 0.01, 0.01), False)]
    found = collide_scene(scene)
    assert found.counts["kept"] == 0 and found.counts["approach_object"] == 1
    ends_only = SceneGraspFilter(HAND, margin=0.002, pregrasp=0.05, approach_step=0.05, approach_tolerance=0.002)
    assert ends_only(scene, (0.8, 0.8)).counts["kept"] == 1  # the pre-grasp and wrist poses alone keep it


def test_a_neighbour_the_closing_fingers_sweep_through_removes_the_grasp() -> None:
    """A 1 cm cube in front of the open fingertips of a wrap that closes fully: the open hand and the closed hand
    both clear it, the fingers pass through it on their way (checked at 1/5 .. 4/5 of the joint motion)."""
    grasped = _box(1, BESIDE_THUMB, PLATE, grasped=True)
    close = HAND.couple(HAND.grasp_type("medium_wrap").close)
    grasped = dataclasses.replace(grasped, grasps=dataclasses.replace(grasped.grasps, theta=close[None]))
    scene = [grasped, _box(2, (0.02, 0.0, 0.20), (0.01, 0.01, 0.01), False)]
    found = collide_scene(scene)
    assert found.counts["kept"] == 0 and found.counts["closing_object"] == 1
    assert sum(found.counts[r] for r in REMOVAL_REASONS) == 1
    assert _filter(closing_poses=0)(scene, (0.8, 0.8)).counts["kept"] == 1  # the two ends alone keep it


def test_a_re_centred_grasp_keeps_its_point_index_and_moves_its_point_and_depth() -> None:
    """The shift's part along the approach deepens the grasp, the rest moves its point."""
    quat = matrix_to_quat(np.eye(3))[None]  # approach = +x
    candidates = {"point_index": np.array([0, 0]), "type_index": np.array([1, 2]), "depth_m": np.array([0.01, 0.02]),
                  "point": np.array([[0.1, 0.0, 0.0], [0.1, 0.0, 0.0]])}
    simulated = {"candidate": np.array([1]), "robust": np.array([True]), "wrist_pos": np.zeros((1, 3)),
                 "wrist_quat": quat, "theta": np.zeros((1, 20)), "wrist_shift": np.array([[0.003, 0.004, 0.0]])}
    g = ObjectGrasps.from_simulated(candidates, np.array([False, True]), simulated)
    assert g.point_index.tolist() == [0] and g.type_index.tolist() == [2] and g.type_index_all.tolist() == [1, 2]
    np.testing.assert_allclose(g.depth_m, [0.023])
    np.testing.assert_allclose(g.point, [[0.1, 0.004, 0.0]])


MANIFEST = """
version: 1
procedural:
  seed: 3
  density: 500.0
  friction: 0.8
  test_count: 0
  categories:
    can: {count: 1, affordance: false}
    box: {count: 1, affordance: false}
    cup: {count: 1, affordance: false}
"""


@pytest.fixture(scope="module")
def pipeline_ws(tmp_path_factory) -> Workspace:
    """objects -> sample -> simulate -> scene-build (three train scenes), tiny, with the real stages."""
    return tiny_scene_pipeline(tmp_path_factory.mktemp("collide"), MANIFEST, train_scenes=3, test_scenes=0,
                               objects_per_scene=3)


def test_stage_output_adds_up_and_is_the_same_on_any_executor(pipeline_ws: Workspace, tmp_path: Path) -> None:
    ws = pipeline_ws
    first = run_stage(CollideStage(), CollideConfig(scenes_per_unit=2), ws, executor=LocalExecutor(1)).artifact
    shutil.copytree(ws.root, tmp_path / "copy")
    shutil.rmtree(tmp_path / "copy" / "collide")
    again = run_stage(CollideStage(), CollideConfig(scenes_per_unit=2), Workspace(tmp_path / "copy"),
                      executor=LocalExecutor(2)).artifact
    assert again.id == first.id and again.manifest["content_hash"] == first.manifest["content_hash"]
    reader = SceneGraspsReader(first)
    grasps = GraspsReader(ws.resolve("simulate:latest"))
    counts = reader.scene_table.to_pylist()
    assert len(counts) == 3 and first.counts["grasps_in"] > 0 and sum(row["kept"] for row in counts) > 0
    for row in counts:
        assert row["grasps_in"] == row["kept"] + sum(row[r] for r in REMOVAL_REASONS)
        kept = reader.grasps(row["scene_id"])
        assert kept.num_rows == row["kept"]
        for object_id, candidate in zip(kept.column("object_id").to_pylist(), kept.column("candidate").to_pylist()):
            assert grasps.valid_mask(object_id, Criterion.SUCCESS)[candidate]  # provenance: a valid simulated grasp
        # point and depth give the simulated wrist, re-centred grasps (simulate's wrist_shift) included
        rot = quat_to_matrix(np.array(kept.column("wrist_quat").to_pylist(), dtype=float).reshape(-1, 4))
        centre = np.array([HAND.grasp_centre_of(t) for t in kept.column("grasp_type").to_pylist()]).reshape(-1, 3)
        point = np.array(kept.column("point").to_pylist(), dtype=float).reshape(-1, 3)
        depth = kept.column("depth_m").to_numpy()
        expected = point + depth[:, None] * rot[:, :, 0] - np.einsum("nij,nj->ni", rot, centre)
        np.testing.assert_allclose(np.array(kept.column("wrist_pos").to_pylist(), dtype=float).reshape(-1, 3), expected,
                                   atol=2e-5)
        points = reader.grasp_points(row["scene_id"])
        assert sum(points.column("kept").to_pylist()) == row["kept"]
        assert sum(points.column("valid").to_pylist()) == row["grasps_in"]


def test_scenes_of_another_library_are_invalid_input(pipeline_ws: Workspace, tmp_path: Path) -> None:
    (tmp_path / "other.yaml").write_text(MANIFEST.replace("seed: 3", "seed: 4"))
    shutil.copytree(pipeline_ws.root, tmp_path / "copy")
    ws = Workspace(tmp_path / "copy")  # the shared workspace's "latest" artifacts stay the tiny pipeline's
    other = run_stage(ObjectsStage(), ObjectsConfig(manifest=tmp_path / "other.yaml", surface_samples=256), ws,
                      executor=LocalExecutor(1)).artifact
    scenes = run_stage(SceneBuildStage(), SceneBuildConfig(objects=other.ref, train_scenes=1, test_scenes=0,
                                                           objects_per_scene=2), ws, executor=LocalExecutor(1))
    with pytest.raises(InvalidInputError, match="built from objects"):
        run_stage(CollideStage(), CollideConfig(scenes=scenes.artifact.ref, grasps="simulate:latest"), ws)


@pytest.fixture(scope="module")
def labelled(pipeline_ws: Workspace):
    """render (2 views of 320 x 240, 20,000 points) -> collide -> label on the tiny pipeline."""
    ws, one = pipeline_ws, LocalExecutor(1)
    render = run_stage(RenderStage(), RenderConfig(views=2, points=20000, camera=Camera(width=320, height=240)), ws,
                       executor=one).artifact
    collide = run_stage(CollideStage(), CollideConfig(), ws, executor=one).artifact
    label = run_stage(LabelStage(), LabelConfig(render=render.ref, collide=collide.ref), ws, executor=one).artifact
    return ws, ViewsReader(render), SceneGraspsReader(collide), LabelsReader(label)


def test_labels_follow_the_rules_on_every_view(labelled) -> None:
    ws, views, collide, labels = labelled
    scenes, objects = ScenesReader(ws.resolve("scene-build:latest")), ObjectsReader(ws.resolve("objects:latest"))
    assert len(labels.views()) == 6 and labels.grasp_types == HAND.grasp_type_names
    positives = 0
    for scene_id, view in labels.views():
        cloud, lab = views.cloud(scene_id, view), labels.view(scene_id, view)
        assert lab.graspness.shape == (len(cloud.points), 5) and lab.affordance.shape == (len(cloud.points),)
        scene = scenes.scene(scene_id)
        boxes = affordance_masks([(p.instance, p.matrix, objects.affordance(p.object_id)) for p in scene.objects],
                                 cloud.points.astype(float), cloud.labels)
        for instance, inside in boxes.items():
            mine = cloud.labels == instance
            if inside is None:  # unknown affordance: no negatives, no positives
                assert (lab.affordance[mine] == UNKNOWN).all()
            else:  # positives only inside the box, the rest of the object negative
                assert (lab.affordance[mine] == np.where(inside[mine], POSITIVE, NEGATIVE)).all()
        assert (lab.affordance[cloud.labels == 1] == NEGATIVE).all()  # the table
        assert (lab.graspness[cloud.labels < 2] == UNKNOWN).all()
        kept = collide.grasps(scene_id)
        points = collide.grasp_points(scene_id).to_pydict()
        grasp_point = {(i, k, t): np.array(p) for i, k, t, p in zip(points["instance"], points["point_index"],
                                                                     points["type_index"], points["point"])}
        for row, point_row, t in zip(lab.grasp_row, lab.target_point, lab.target_type):
            grasp = kept.slice(int(row), 1).to_pylist()[0]
            assert grasp["type_index"] == t and grasp["instance"] == cloud.labels[point_row]
            # within r of the winning grasp's grasp point (its candidate's: a re-centred grasp's own point
            # has moved with its wrist), on the same object
            at = grasp_point[(grasp["instance"], grasp["point_index"], t)]
            assert np.linalg.norm(at - cloud.points[point_row]) <= 0.005 + 1e-6
        for k in range(len(lab.target_point)):  # the target is the traced grasp's θ, depth and orientation
            grasp = kept.slice(int(lab.grasp_row[k]), 1).to_pylist()[0]
            theta = denormalise_theta(HAND, lab.theta[k].astype(float), np.array(lab.target_type[k]))
            np.testing.assert_allclose(theta, grasp["theta"], atol=1e-4)
            np.testing.assert_allclose(lab.quat[k], grasp["wrist_quat"], atol=1e-6)
            assert lab.depth_m[k] == pytest.approx(grasp["depth_m"])
        negatives = np.argwhere(lab.graspness == NEGATIVE)
        failed = [(i, p, t) for i, p, t, k in zip(points["instance"], points["point"], points["type_index"],
                                                  points["kept"]) if k == 0]
        for n, t in negatives[:50]:  # each negative lies within r of a failed grasp point of its type and object
            near = [np.linalg.norm(np.array(p) - cloud.points[n]) for i, p, tt in failed
                    if tt == t and i == cloud.labels[n]]
            assert near and min(near) <= 0.005 + 1e-6
        positives += len(lab.target_point)
    assert positives > 0 and labels.artifact.counts["targets"] == positives


def test_robust_criterion_moves_only_robust_grasps(pipeline_ws: Workspace) -> None:
    art = run_stage(CollideStage(), CollideConfig(criterion=Criterion.ROBUST, scenes_per_unit=3), pipeline_ws,
                    executor=LocalExecutor(1)).artifact
    reader = SceneGraspsReader(art)
    assert art.manifest["summary"]["criterion"] == "robust"
    assert all(all(reader.grasps(s).column("robust").to_pylist()) for s in reader.scene_ids())


def test_a_simulate_manifest_without_its_valid_criterion_is_invalid_input(pipeline_ws: Workspace) -> None:
    simulated = pipeline_ws.resolve("simulate:latest")
    assert GraspsReader(simulated).valid_criterion is Criterion.SUCCESS
    stripped = dataclasses.replace(simulated, manifest={**simulated.manifest, "summary": {}})
    with pytest.raises(InvalidInputError, match="names no valid criterion"):
        GraspsReader(stripped).valid_criterion
    with pytest.raises(InvalidInputError, match="unknown valid criterion 'held'"):
        GraspsReader(simulated).valid_mask("any", "held")
    with pytest.raises(ValueError, match="held"):
        CollideConfig(criterion="held")

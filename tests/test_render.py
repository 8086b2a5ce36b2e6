"""Stage render: points on the posed meshes, labels, mesh normals, open formats, seeds, show scene."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh
from test_cli import cli
from test_scene_build import MANIFEST

from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.artifacts.views import ViewsReader
from graspforge.core.transforms import quat_to_matrix
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.scene import TABLE
from graspforge.scene.camera import Intrinsics, look_at
from graspforge.scene.rgbd import Camera
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.render import RenderConfig, RenderStage
from graspforge.stages.scene_build import SceneBuildConfig, SceneBuildStage
from graspforge.store.workspace import Workspace

SMALL = {"views": 2, "points": 600, "block_size": 2, "camera": Camera(width=160, height=120, fovy_deg=30.0)}


@pytest.fixture(scope="module")
def seeded(tmp_path_factory) -> Path:
    """A workspace with a six-object library and three settled scenes of three objects (copied per test)."""
    root = tmp_path_factory.mktemp("render")
    (root / "objects.yaml").write_text(MANIFEST)
    ws = Workspace(root / "ws")
    run_stage(ObjectsStage(), ObjectsConfig(manifest=root / "objects.yaml", surface_samples=256), ws,
              executor=LocalExecutor(1))
    run_stage(SceneBuildStage(), SceneBuildConfig(train_scenes=2, test_scenes=1, objects_per_scene=2, block_size=2),
              ws, executor=LocalExecutor(1))
    return root / "ws"


@pytest.fixture
def ws(seeded: Path, tmp_path: Path) -> Workspace:
    shutil.copytree(seeded, tmp_path / "ws")
    return Workspace(tmp_path / "ws")


def render(ws: Workspace, executor=None, **kw):
    return run_stage(RenderStage(), RenderConfig(**{**SMALL, **kw}), ws, executor=executor or LocalExecutor(1))


def posed_meshes(ws: Workspace, scene_id: str) -> dict[int, trimesh.Trimesh]:
    """Each label's mesh in the world frame: the table box and the scene's objects."""
    scenes = ScenesReader(ws.resolve("scene-build:latest"))
    objects = ObjectsReader(ws.resolve("objects:latest"))
    scene = scenes.scene(scene_id)
    table = trimesh.creation.box(extents=scene.table_size_m)
    table.apply_translation([0.0, 0.0, -scene.table_size_m[2] / 2])
    meshes = {TABLE: table}
    for p in scene.objects:
        record = objects.object(p.object_id)
        meshes[p.instance] = trimesh.Trimesh(record.vertices @ quat_to_matrix(p.quat).T + p.position, record.faces)
    return meshes


def test_noiseless_points_lie_on_the_mesh_of_their_label(ws: Workspace) -> None:
    art = render(ws).artifact
    reader = ViewsReader(art)
    assert art.counts == {"scenes": 3, "views": 6, "points": 3600}
    for row in reader.table.to_pylist():
        meshes = posed_meshes(ws, row["scene_id"])
        cloud = reader.cloud(row["scene_id"], row["view"])
        assert len(cloud.points) == row["n_points"] == 600
        distance = np.stack([trimesh.proximity.closest_point_naive(m, cloud.points)[1] for m in meshes.values()])
        labels = np.array(list(meshes))
        own = distance[np.searchsorted(labels, cloud.labels), np.arange(len(cloud.points))]
        assert own.max() <= 0.001  # on the posed mesh of its label, within 1 mm
        assert np.all(own <= distance.min(axis=0) + 1e-4)  # and no other mesh is nearer
        assert (cloud.labels >= 2).any() and (cloud.labels == TABLE).any()
        # mesh normals: unit, facing the camera that saw the point
        assert np.allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-5)
        to_camera = np.array(row["eye_m"]) - cloud.points
        assert np.mean(np.einsum("ij,ij->i", cloud.normals, to_camera) > 0) >= 0.99
        assert np.all(np.abs(cloud.points[:, :2]) <= 0.5) and cloud.points[:, 2].min() >= -0.01


def test_cloud_pixels_back_project_with_the_stored_intrinsics(ws: Workspace) -> None:
    reader = ViewsReader(render(ws).artifact)
    row = reader.view("train_00001", 1)
    cloud = reader.cloud("train_00001", 1)
    k, cam_to_world = reader.intrinsics_matrix("train_00001", 1), reader.cam_to_world("train_00001", 1)
    world_to_cam = np.linalg.inv(cam_to_world)
    p = cloud.points.astype(np.float64) @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
    uv = p @ k.T
    assert np.allclose(uv[:, 0] / uv[:, 2], cloud.pixels[:, 1], atol=1e-3)
    assert np.allclose(uv[:, 1] / uv[:, 2], cloud.pixels[:, 0], atol=1e-3)
    depth = reader.depth_m("train_00001", 1)  # the PNG: millimetres
    assert np.allclose(depth[cloud.pixels[:, 0], cloud.pixels[:, 1]], p[:, 2], atol=0.0006)
    labels = reader.labels("train_00001", 1)
    assert np.array_equal(labels[cloud.pixels[:, 0], cloud.pixels[:, 1]], cloud.labels)
    assert reader.rgb("train_00001", 1).shape == (row["height"], row["width"], 3)


def test_a_views_cloud_reopens_with_plain_zarr_and_pyarrow(ws: Workspace) -> None:
    import pyarrow.parquet as pq
    import zarr
    from PIL import Image

    root = render(ws).artifact.path
    rows = pq.read_table(root / "views").to_pylist()
    assert len(rows) == 6
    row = next(r for r in rows if r["scene_id"] == "test_00000" and r["view"] == 1)
    group = zarr.open_group(str(root / "clouds.zarr"), mode="r")["test_00000"]["view1"]
    points, labels = group["points"][...], group["labels"][...]
    assert points.shape == (row["n_points"], 3) and points.dtype == np.float32 and labels.dtype == np.uint8
    assert np.asarray(Image.open(root / row["depth_png"])).dtype == np.uint16
    assert np.array(row["cam_to_world"]).reshape(4, 4)[3].tolist() == [0.0, 0.0, 0.0, 1.0]


def test_views_are_the_same_whatever_the_block_size_and_noise_is_seeded(ws: Workspace, tmp_path: Path) -> None:
    one = ViewsReader(render(ws, block_size=1).artifact)
    other = Workspace(tmp_path / "other")
    for stage in ("objects", "scene-build"):
        shutil.copytree(ws.root / stage, other.root / stage)
    two = ViewsReader(render(other, executor=LocalExecutor(2), block_size=3).artifact)
    for sid in ("train_00000", "test_00000"):
        assert np.array_equal(one.cloud(sid, 1).points, two.cloud(sid, 1).points)
        assert np.array_equal(one.rgb(sid, 0), two.rgb(sid, 0))
    noisy = ViewsReader(render(ws, depth_noise_scale=1.0).artifact)
    clean, rough = one.cloud("train_00000", 0), noisy.cloud("train_00000", 0)
    assert np.array_equal(clean.pixels, rough.pixels) and np.array_equal(clean.labels, rough.labels)
    offset = np.linalg.norm(rough.points - clean.points, axis=1)
    assert 0.0005 < np.median(offset) < 0.01  # Kinect-scale noise (about 2-5 mm at 1-1.5 m)
    again = ViewsReader(render(ws, depth_noise_scale=1.0, block_size=1).artifact)
    assert np.array_equal(again.cloud("train_00000", 0).points, rough.points)


def test_look_at_puts_the_target_on_the_optical_axis() -> None:
    eye, target = np.array([0.8, -0.3, 1.1]), np.array([0.05, 0.02, 0.03])
    for roll in (0.0, 0.6):
        t = look_at(eye, target, roll)
        p = np.linalg.inv(t) @ np.append(target, 1.0)
        assert np.allclose(p[:2], 0.0, atol=1e-12) and p[2] > 0
    up = np.linalg.inv(look_at(eye, target, 0.0))[:3, :3] @ [0.0, 0.0, 1.0]
    assert up[1] < 0 and abs(up[0]) < 1e-12  # world up is image up (-y) at zero roll
    intr = Intrinsics.from_fovy(640, 480, 45.0)
    assert (intr.cx, intr.cy) == (319.5, 239.5) and intr.fx == intr.fy == pytest.approx(579.41125, abs=1e-4)


def test_show_scene_writes_rgb_depth_and_cloud_panels(ws: Workspace, tmp_path: Path) -> None:
    from PIL import Image

    render(ws)
    out = tmp_path / "scene.png"
    result = cli(ws.root, "show", "scene", "train_00000", "--view", "1", "--out", str(out))
    assert result.exit_code == 0, result.output
    image = np.asarray(Image.open(out))
    assert image.shape[1] == 3 * 160 and image.shape[0] > 120
    panels = image[-120:].reshape(120, 3, 160, 3)
    assert all(len(np.unique(panels[:, i].reshape(-1, 3), axis=0)) > 10 for i in range(2))  # RGB, depth
    cloud_colors = {tuple(c) for c in panels[:, 2].reshape(-1, 3)}
    assert (150, 140, 130) in cloud_colors and len(cloud_colors) >= 3  # white, the table, objects
    assert cli(ws.root, "show", "scene", "train_00000", "--view", "7", "--out", str(out)).exit_code == 6
    assert cli(ws.root, "show", "scene", "train_00000", "--color", "rainbow", "--out", str(out)).exit_code == 3


def test_shard_then_resume_gives_the_unsharded_bytes(ws: Workspace, tmp_path: Path) -> None:
    from graspforge.orchestration.runner import Shard

    reference = render(ws).artifact
    other = Workspace(tmp_path / "other")
    for stage in ("objects", "scene-build"):
        shutil.copytree(ws.root / stage, other.root / stage)
    config = RenderConfig(**SMALL)
    assert run_stage(RenderStage(), config, other, executor=LocalExecutor(1), shard=Shard(1, 2)).artifact is None
    resumed = run_stage(RenderStage(), config, other, executor=LocalExecutor(1))
    assert resumed.units_run == 1  # the shard's unit was kept
    assert resumed.artifact.manifest["content_hash"] == reference.manifest["content_hash"]

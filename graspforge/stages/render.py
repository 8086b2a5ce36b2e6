"""Stage ``render``: RGB-D views of every settled scene and their point clouds (paper §IV-B).

Inputs: a ``scene-build`` artifact (``scenes``) and the ``objects`` artifact it was built from
(``bind`` fills it in from the scenes' manifest). Per scene, ``views`` cameras on the spherical
shell of ``graspforge.scene.camera.Viewpoints`` look at a point between two random objects; each
view is captured by ``graspforge.scene.capture`` (rendered headless with MuJoCo: RGB, metric
depth and segmentation labels, depth optionally noised). The depth is back-projected with the intrinsics,
cropped to the workspace cube and ``points`` of the cropped points are kept at random, each with
its segmentation label and the outward normal of the mesh triangle it lies on. A unit is a block
of ``block_size`` scenes of one split (``<split>.<block:05d>``); view k of scene S draws from
(seed, split, scene index, k) only. Layout: ``graspforge.artifacts.views``; docs/scenes.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graspforge.artifacts.base import table_version, write_table
from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.artifacts.views import (
    CLOUD_ARRAYS,
    CLOUDS_ZARR,
    DEPTH_SCALE_M,
    IMAGES_DIR,
    ROOT_ATTRIBUTES,
    VIEWS_DIR,
    VIEWS_TABLE,
)
from graspforge.core.errors import InvalidInputError
from graspforge.core.zarrio import write_arrays, write_root_group
from graspforge.objectlib.types import ObjectRecord
from graspforge.scene.camera import Viewpoint, Viewpoints, sample_viewpoint
from graspforge.scene.capture import CaptureSettings, capture
from graspforge.scene.cloud import Crop, MeshSurface
from graspforge.scene.rgbd import Camera, SceneRenderer, scene_model
from graspforge.scene.types import Scene
from graspforge.stages.base import FinalizeResult, Inputs, Stage, Upstream, inherit_inputs
from graspforge.store.workspace import UnitRecord, Workspace

SPLITS = ("train", "test")


@dataclass
class RenderConfig:
    """Parameters of the render stage."""

    scenes: str = field(default="scene-build:latest", metadata={
        "identity": False, "help": "The scene-build artifact whose scenes are rendered."})
    objects: str = field(default="", metadata={
        "identity": False, "help": "The objects artifact; empty: the one the scenes were built from."})
    views: int = field(default=4, metadata={"help": "Views per scene (paper: 4)."})
    points: int = field(default=40000, metadata={"help": "Points kept per view at random (paper: 40,000)."})
    depth_noise_scale: float = field(default=0.0, metadata={
        "help": "Depth noise: 0 = off; s = Gaussian of std s x (1.2 mm + 1.9 mm (z - 0.4 m)^2) (Kinect model)."})
    block_size: int = field(default=4, metadata={"help": "Scenes per unit of work."})
    seed: int = field(default=0, metadata={
        "help": "Seed; view k of a scene derives its own from (seed, split, scene, k)."})
    camera: Camera = field(default_factory=Camera, metadata={"help": "Image size, field of view, clip planes."})
    viewpoints: Viewpoints = field(default_factory=Viewpoints, metadata={"help": "Camera ranges on the shell."})
    crop: Crop = field(default_factory=Crop, metadata={"help": "The workspace cube clouds are cropped to."})

    def __post_init__(self) -> None:
        if self.views < 1 or self.points < 1 or self.block_size < 1:
            raise ValueError("views, points and block_size must be >= 1")
        if self.depth_noise_scale < 0:
            raise ValueError(f"depth_noise_scale must be >= 0, got {self.depth_noise_scale}")


def view_rngs(seed: int, split: str, scene_index: int, view: int) -> list[np.random.Generator]:
    """The random generators of one view (viewpoint, point sample, depth noise): functions of
    (seed, split, scene index, view) only, so turning noise on changes nothing else."""
    sequence = np.random.SeedSequence(entropy=seed, spawn_key=(SPLITS.index(split), scene_index, view))
    return [np.random.default_rng(s) for s in sequence.spawn(3)]


class RenderStage(Stage):
    name = "render"
    work_item = "view"
    schema_version = 1
    config_type = RenderConfig
    shardable = True

    def bind(self, config: RenderConfig, workspace: Workspace, input_ids: dict[str, str]) -> RenderConfig:
        return inherit_inputs(config, workspace, input_ids, (("objects", "scenes", "objects"),))

    def input_refs(self, config: RenderConfig) -> dict[str, str]:
        return {"scenes": config.scenes, "objects": config.objects}

    def validate(self, config: RenderConfig, inputs: Inputs) -> None:
        scenes = ScenesReader(inputs["scenes"])
        objects = ObjectsReader(inputs["objects"])
        if scenes.objects_id != objects.artifact.id:
            raise InvalidInputError(f"{scenes.ref}: built from objects:{scenes.objects_id[:12]}, "
                                    f"not from the given {objects.ref}")

    def _scene_ids(self, inputs: Inputs) -> dict[str, list[str]]:
        reader = ScenesReader(inputs["scenes"])
        return {split: reader.scene_ids(split) for split in SPLITS}

    def units(self, config: RenderConfig, inputs: Inputs) -> list[str]:
        return [f"{split}.{b:05d}" for split, ids in self._scene_ids(inputs).items()
                for b in range(math.ceil(len(ids) / config.block_size))]

    def _unit_scenes(self, config: RenderConfig, inputs: Inputs, unit: str) -> list[str]:
        split, block = unit.split(".")
        start = int(block) * config.block_size
        return self._scene_ids(inputs)[split][start:start + config.block_size]

    def work_items(self, config: RenderConfig, inputs: Inputs, units: list[str]) -> int:
        """Views in ``units``."""
        return config.views * sum(len(self._unit_scenes(config, inputs, u)) for u in units)

    def estimate_work(self, config: RenderConfig, upstream: Upstream) -> tuple[int, int] | None:
        if "scenes" not in upstream:
            return None
        scenes = upstream["scenes"].items
        return math.ceil(scenes / config.block_size), scenes * config.views

    def run_unit(self, config: RenderConfig, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> dict[str, Any]:
        scenes = ScenesReader(inputs["scenes"])
        objects = ObjectsReader(inputs["objects"])
        rows: list[dict[str, Any]] = []
        for scene_id in self._unit_scenes(config, inputs, unit):
            rows.extend(render_scene(config, scenes.scene(scene_id), objects, out))
        write_table(out / VIEWS_DIR / f"{unit.replace('.', '-')}.parquet",
                    {f.name: [r[f.name] for r in rows] for f in VIEWS_TABLE}, VIEWS_TABLE)
        return {
            "scenes": len(rows) // config.views,
            "views": len(rows),
            "points": sum(r["n_points"] for r in rows),
            "short_views": sum(r["n_points"] < config.points for r in rows),
            "max_surface_distance_m": max((r["max_surface_distance_m"] for r in rows), default=0.0),
        }

    def finalize(self, config: RenderConfig, inputs: Inputs, units: dict[str, UnitRecord],
                 out: Path) -> FinalizeResult:
        results = [units[k].result for k in sorted(units)]
        write_root_group(out / CLOUDS_ZARR, ROOT_ATTRIBUTES)
        views = sum(r["views"] for r in results)
        counts = {"scenes": sum(r["scenes"] for r in results), "views": views,
                  "points": sum(r["points"] for r in results)}
        summary = {
            "views_with_fewer_points": sum(r["short_views"] for r in results),
            "mean_points_per_view": counts["points"] / views if views else 0.0,
            "max_surface_distance_m": max((r["max_surface_distance_m"] for r in results), default=0.0),
            "intrinsics": dataclasses.asdict(config.camera.intrinsics),
        }
        return FinalizeResult(counts=counts, summary=summary, tables={"views": table_version(VIEWS_TABLE)})


_RECORDS: dict[tuple[str, str], tuple[ObjectRecord, MeshSurface]] = {}


def _record(objects: ObjectsReader, object_id: str) -> tuple[ObjectRecord, MeshSurface]:
    """The object's record and its mesh indexed in the object frame (kept per process: scenes share objects)."""
    key = (objects.artifact.id, object_id)
    if key not in _RECORDS:
        record = objects.object(object_id)
        _RECORDS[key] = record, MeshSurface(record.vertices, record.faces)
    return _RECORDS[key]


def render_scene(config: RenderConfig, scene: Scene, objects: ObjectsReader, out: Path) -> list[dict[str, Any]]:
    """Render, back-project and write every view of ``scene`` under ``out``; return its ``VIEWS_TABLE`` rows."""
    split = scene.split
    indexed = {p.object_id: _record(objects, p.object_id) for p in scene.objects}
    records = {object_id: record for object_id, (record, _) in indexed.items()}
    surfaces = {p.instance: (indexed[p.object_id][1], p) for p in scene.objects}
    positions = np.array([p.position for p in scene.objects]).reshape(-1, 3)
    rngs = [view_rngs(config.seed, split, scene.index, k) for k in range(config.views)]
    views = [sample_viewpoint(view_rng, positions, config.viewpoints) for view_rng, _, _ in rngs]
    model = scene_model(scene, records, views, config.camera)
    rows = []
    scene_group = out / CLOUDS_ZARR / scene.scene_id
    write_root_group(scene_group, {"scene_id": scene.scene_id,
                                   "objects": {str(p.instance): p.object_id for p in scene.objects}})
    settings = CaptureSettings(config.camera, config.crop, config.points, config.depth_noise_scale)
    with SceneRenderer(model, config.camera) as renderer:
        for k, (view, (_, sample_rng, noise_rng)) in enumerate(zip(views, rngs)):
            shot = capture(renderer, model.cameras[k], view.cam_to_world, settings, scene, surfaces, sample_rng,
                           noise_rng)
            cloud = {"points": shot.points, "normals": shot.normals, "labels": shot.labels, "pixels": shot.pixels}
            write_arrays(scene_group / f"view{k}",
                         {name: np.asarray(cloud[name], dtype=dtype) for name, (dtype, _) in CLOUD_ARRAYS.items()})
            files = _write_images(out, scene.scene_id, k, shot.rgb, shot.depth_m, shot.label_image)
            rows.append(_row(config, scene, k, view, shot.n_depth_pixels, shot.n_workspace_points, len(shot.points),
                             shot.max_surface_distance_m, files))
    return rows


def _write_images(out: Path, scene_id: str, view: int, rgb: np.ndarray, depth_m: np.ndarray,
                  labels: np.ndarray) -> dict[str, str]:
    """RGB, 16-bit millimetre depth and 8-bit label PNGs; their artifact-relative paths."""
    from PIL import Image

    folder = out / IMAGES_DIR / scene_id
    folder.mkdir(parents=True, exist_ok=True)
    depth_mm = np.clip(np.round(depth_m / DEPTH_SCALE_M), 0, 65535).astype(np.uint16)
    files = {}
    for kind, array in (("rgb", rgb), ("depth", depth_mm), ("labels", labels)):
        rel = f"{IMAGES_DIR}/{scene_id}/view{view}_{kind}.png"
        Image.fromarray(array).save(out / rel, compress_level=3)
        files[f"{kind}_png"] = rel
    return files


def _row(config: RenderConfig, scene: Scene, k: int, view: Viewpoint, n_depth: int, n_inside: int, n_points: int,
         max_distance: float, files: dict[str, str]) -> dict[str, Any]:
    i = config.camera.intrinsics
    return {
        "scene_id": scene.scene_id, "split": scene.split, "scene_index": scene.index, "view": k,
        "width": i.width, "height": i.height, "fx": i.fx, "fy": i.fy, "cx": i.cx, "cy": i.cy,
        "znear_m": config.camera.znear_m, "zfar_m": config.camera.zfar_m,
        "cam_to_world": view.cam_to_world.ravel().tolist(), "eye_m": view.eye.tolist(),
        "target_m": view.target.tolist(), "radius_m": view.radius_m, "elevation_deg": view.elevation_deg,
        "azimuth_deg": view.azimuth_deg, "roll_deg": view.roll_deg, "depth_noise_scale": config.depth_noise_scale,
        "n_depth_pixels": n_depth, "n_workspace_points": n_inside, "n_points": n_points,
        "max_surface_distance_m": max_distance, "cloud": f"{CLOUDS_ZARR}/{scene.scene_id}/view{k}", **files,
    }


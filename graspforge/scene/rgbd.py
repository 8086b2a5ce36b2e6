"""RGB, metric depth and segmentation of a settled scene through MuJoCo's offscreen renderer.

Headless: ``import graspforge`` makes EGL (surfaceless) MuJoCo's default GL backend. The scene
model holds the table, each object as a fixed body whose visual geom is its full mesh (the
convex collision parts sit in a hidden geom group), the views' cameras and a light from above;
shadows are off.

Depth: ``mujoco.Renderer``'s depth mode reads the (reversed-z) depth buffer and converts it to
metric z along the optical axis with the model's near and far clip planes
(``vis.map.znear``/``zfar`` × ``stat.extent``, computed in float64), which ``scene_model`` sets
to ``Camera.znear_m``/``zfar_m``. Pixels with no surface get depth 0 and label ``BACKGROUND``.
"""

from __future__ import annotations

import colorsys
import hashlib
from dataclasses import dataclass, field
from typing import Self

import mujoco
import numpy as np

from graspforge.objectlib.types import ObjectRecord
from graspforge.scene import BACKGROUND, TABLE
from graspforge.scene.camera import Intrinsics, Viewpoint, mujoco_quat
from graspforge.scene.types import Scene
from graspforge.sim.builder import ModelBuilder
from graspforge.sim.model import SimObject

TABLE_BODY = "table"


@dataclass
class Camera:
    """The pinhole camera of every view."""

    width: int = field(default=640, metadata={"help": "Image width (pixels)."})
    height: int = field(default=480, metadata={"help": "Image height (pixels)."})
    fovy_deg: float = field(default=45.0, metadata={
        "help": "Vertical field of view (degrees); square pixels, principal point at the image centre."})
    znear_m: float = field(default=0.05, metadata={"help": "Near clip plane (m)."})
    zfar_m: float = field(default=5.0, metadata={"help": "Far clip plane (m)."})

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8 or not 1.0 <= self.fovy_deg <= 170.0:
            raise ValueError("camera: width and height must be >= 8 pixels, fovy_deg within [1, 170]")
        if not 0 < self.znear_m < self.zfar_m:
            raise ValueError(f"camera: need 0 < znear_m < zfar_m, got {self.znear_m}, {self.zfar_m}")

    @property
    def intrinsics(self) -> Intrinsics:
        return Intrinsics.from_fovy(self.width, self.height, self.fovy_deg)


def object_rgba(object_id: str) -> tuple[float, float, float, float]:
    """A colour of its own for each object id (the same in every scene)."""
    h = int.from_bytes(hashlib.sha256(object_id.encode()).digest()[:4], "little")
    r, g, b = colorsys.hsv_to_rgb((h % 360) / 360.0, 0.55 + 0.3 * ((h >> 9) % 8) / 7, 0.85)
    return (r, g, b, 1.0)


@dataclass
class SceneModel:
    """A compiled scene for rendering: ``geom_labels`` (ngeom,) uint8 maps each geom to its segmentation label."""

    model: mujoco.MjModel
    geom_labels: np.ndarray
    cameras: list[str]


def scene_model(scene: Scene, records: dict[str, ObjectRecord], views: list[Viewpoint], camera: Camera) -> SceneModel:
    """The table, ``scene``'s objects (full meshes from ``records`` by object id) and one camera per view."""
    builder = ModelBuilder(name=scene.scene_id, offscreen=(camera.width, camera.height))
    builder.add_table(size=scene.table_size_m, top_z=0.0, name=TABLE_BODY)
    for p in scene.objects:
        record = records[p.object_id]
        builder.add_object(SimObject.from_record(record), name=f"object{p.instance}", pos=p.position, quat=p.quat,
                           free=False, visual=(record.vertices, record.faces), rgba=object_rgba(p.object_id))
    builder.add_light(pos=(0.0, 0.0, 3.0), direction=(0.0, 0.0, -1.0), name="top")
    names = []
    for k, view in enumerate(views):
        names.append(builder.add_camera(f"view{k}", pos=view.eye, quat=mujoco_quat(view.cam_to_world),
                                        fovy_deg=camera.fovy_deg))
    model = builder.compile()
    model.vis.map.znear = camera.znear_m / model.stat.extent
    model.vis.map.zfar = camera.zfar_m / model.stat.extent
    body_labels = np.full(model.nbody, BACKGROUND, dtype=np.uint8)
    body_labels[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TABLE_BODY)] = TABLE
    for p in scene.objects:
        body_labels[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"object{p.instance}")] = p.instance
    return SceneModel(model, body_labels[model.geom_bodyid], names)


@dataclass
class RGBD:
    """One rendered view: ``rgb`` (H, W, 3) uint8, ``depth_m`` (H, W) float32 (z along the optical
    axis, 0 = no surface), ``labels`` (H, W) uint8 segmentation labels."""

    rgb: np.ndarray
    depth_m: np.ndarray
    labels: np.ndarray


class SceneRenderer:
    """Owns a ``mujoco.Renderer`` (an EGL context) for one scene model; use as a context manager."""

    def __init__(self, scene: SceneModel, camera: Camera) -> None:
        self.scene = scene
        self.data = mujoco.MjData(scene.model)
        mujoco.mj_forward(scene.model, self.data)
        self.renderer = mujoco.Renderer(scene.model, camera.height, camera.width)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._lut = np.concatenate([[BACKGROUND], scene.geom_labels]).astype(np.uint8)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.renderer.close()

    def render(self, camera: str) -> RGBD:
        """RGB, metric depth and labels of the view from ``camera``."""
        r = self.renderer
        r.update_scene(self.data, camera=camera)
        rgb = r.render().copy()
        r.enable_depth_rendering()
        depth = r.render().copy()
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        seg = r.render()
        r.disable_segmentation_rendering()
        geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        labels = self._lut[geom + 1]
        depth[labels == BACKGROUND] = 0.0
        return RGBD(rgb, depth, labels)

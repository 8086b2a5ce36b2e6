"""``objects show``: a PNG of one object with its affordance box, via MuJoCo's offscreen renderer."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from graspforge.objectlib.types import ObjectRecord
from graspforge.sim import snapshot
from graspforge.sim.builder import ModelBuilder


def object_model(record: ObjectRecord) -> mujoco.MjModel:
    """A tiny scene: the object mesh at the origin (object frame), its translucent red affordance box, a light."""
    builder = ModelBuilder(record.id, offscreen=(1920, 1440))
    builder.spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    builder.spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    builder.add_light(pos=(0.3, -0.3, 0.6), direction=(-0.5, 0.5, -1.0))
    builder.spec.add_mesh(name="object", uservert=np.asarray(record.vertices, dtype=float).ravel(),
                          userface=np.asarray(record.faces, dtype=np.int32).ravel())
    world = builder.spec.worldbody
    world.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="object", rgba=[0.75, 0.75, 0.8, 1.0],
                   contype=0, conaffinity=0)
    if record.affordance is not None:
        a = record.affordance
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, pos=a.center, quat=a.rotation, size=a.extents / 2,
                       rgba=[1.0, 0.0, 0.0, 0.3], contype=0, conaffinity=0, group=1)
    return builder.compile()


def render_object_png(record: ObjectRecord, out: Path, size: tuple[int, int] = (640, 480)) -> Path:
    """Render ``record`` (object frame, looking at its centre of mass) with its affordance box to the PNG ``out``."""
    model = object_model(record)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    width, height = size
    rgb = snapshot.render_rgb(
        model,
        data,
        lookat=tuple(float(x) for x in (record.vertices.max(axis=0) + record.vertices.min(axis=0)) / 2),
        distance=1.4 * float(np.linalg.norm(record.bbox_extents)),
        azimuth=135.0,
        elevation=-25.0,
        width=width,
        height=height,
    )
    return snapshot.save_png(out, rgb)

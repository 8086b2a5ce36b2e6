"""``objects show``: a PNG of one object with its affordance box, via MuJoCo's offscreen renderer."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from graspforge import render  # sets MUJOCO_GL=egl / EGL_PLATFORM=surfaceless before mujoco is imported
from graspforge.objectlib.types import ObjectRecord


def _floats(a: np.ndarray) -> str:
    return " ".join(f"{x:.7g}" for x in np.asarray(a).ravel())


def object_mjcf(record: ObjectRecord) -> str:
    """A tiny MJCF scene: the object mesh at the origin (object frame), its translucent red affordance box, a light."""
    box = ""
    if record.affordance is not None:
        a = record.affordance
        box = (
            f'<geom type="box" pos="{_floats(a.center)}" quat="{_floats(a.rotation)}" size="{_floats(a.extents / 2)}" '
            'rgba="1 0 0 0.3" contype="0" conaffinity="0" group="1"/>'
        )
    return f"""<mujoco model="{record.id}">
  <visual><global offwidth="1920" offheight="1440"/><headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/></visual>
  <asset>
    <mesh name="object" vertex="{_floats(record.vertices)}" face="{" ".join(str(int(i)) for i in record.faces.ravel())}"/>
  </asset>
  <worldbody>
    <light pos="0.3 -0.3 0.6" dir="-0.5 0.5 -1" directional="true"/>
    <geom type="mesh" mesh="object" rgba="0.75 0.75 0.8 1" contype="0" conaffinity="0"/>
    {box}
  </worldbody>
</mujoco>"""


def render_object_png(record: ObjectRecord, out: Path, size: tuple[int, int] = (640, 480)) -> Path:
    """Render ``record`` (object frame, looking at its centre of mass) with its affordance box to the PNG ``out``."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(object_mjcf(record))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    width, height = size
    rgb = render.render_rgb(
        model,
        data,
        lookat=tuple(float(x) for x in (record.vertices.max(axis=0) + record.vertices.min(axis=0)) / 2),
        distance=1.4 * float(np.linalg.norm(record.bbox_extents)),
        azimuth=135.0,
        elevation=-25.0,
        width=width,
        height=height,
    )
    return render.save_png(out, rgb)

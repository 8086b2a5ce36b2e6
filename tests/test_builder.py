"""The MjSpec model builder: parts compose, objects rest on the table, cameras render, bad input is named."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from graspforge.core.errors import InvalidInputError
from graspforge.hand import HandIndex, load_hand
from graspforge.sim.builder import COLLISION_GROUP, VISUAL_GROUP, ModelBuilder, SimObject
from graspforge.sim.protocol import Physics

HAND = load_hand()


def _box(name: str = "box") -> tuple[SimObject, trimesh.Trimesh]:
    mesh = trimesh.creation.box(extents=(0.06, 0.04, 0.1))
    return SimObject.from_mesh(name, mesh, density=500.0, friction=0.8), mesh


def test_hand_objects_table_and_camera_compose() -> None:
    obj, mesh = _box()
    b = ModelBuilder("scene")
    b.add_table(size=(0.6, 0.6, 0.04))
    b.add_object(obj, name="a", pos=(0.0, 0.0, 0.2), visual=(mesh.vertices, mesh.faces))
    b.add_object(obj, name="b", pos=(0.1, 0.0, 0.2), free=False)
    b.add_camera("view0", pos=(0.0, 0.0, 1.0), quat=(1.0, 0.0, 0.0, 0.0), fovy_deg=45.0)
    b.add_hand(HAND)
    m = b.compile()
    assert m.ncam == 1 and m.nu == 15 and m.nmocap == 1
    assert m.body("a").jntnum[0] == 1 and m.body("b").jntnum[0] == 0  # free vs fixed
    assert m.geom("a_visual").contype[0] == 0 and m.geom("a_visual").group[0] == VISUAL_GROUP
    assert m.geom("a_g0").group[0] == COLLISION_GROUP and m.geom("b_g0").group[0] == 0
    assert m.body("a").mass[0] == pytest.approx(obj.mass)
    HandIndex.from_model(HAND, m)  # the hand's names resolve beside the scene's


def test_dropped_object_comes_to_rest_on_the_table() -> None:
    obj, _ = _box()
    b = ModelBuilder("drop", physics=Physics())
    b.add_table(size=(0.6, 0.6, 0.04), top_z=0.0)
    b.add_object(obj, name="a", pos=(0.0, 0.0, 0.15))
    m = b.compile()
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=1000)  # 2 s
    assert d.qpos[2] == pytest.approx(0.05, abs=0.002)  # box half height above the top, no sinking
    assert np.abs(d.qvel).max() < 1e-2


def test_weld_holds_an_object_against_gravity_until_released() -> None:
    obj, _ = _box()
    b = ModelBuilder("weld")
    b.add_object(obj, name="a", weld="a_fix")
    m = b.compile()
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=250)
    assert abs(d.qpos[2]) < 1e-3
    d.eq_active[m.equality("a_fix").id] = 0
    mujoco.mj_step(m, d, nstep=250)
    assert d.qpos[2] < -0.1  # falls once released


def test_weld_holds_an_object_where_it_starts_off_the_origin() -> None:
    obj, _ = _box()
    pos, quat = np.array([0.3, -0.1, 0.2]), np.array([np.cos(0.4), 0.0, np.sin(0.4), 0.0])  # turned 0.8 rad about y
    b = ModelBuilder("weld_off_origin")
    b.add_object(obj, name="a", pos=pos, quat=quat, weld="a_fix")
    m = b.compile()
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=250)
    np.testing.assert_allclose(d.qpos[:3], pos, atol=1e-3)  # not pulled toward the world origin
    assert abs(abs(float(np.dot(d.qpos[3:7], quat))) - 1.0) < 1e-4


def test_camera_sees_the_object_it_looks_at() -> None:
    obj, mesh = _box()
    b = ModelBuilder("cam", offscreen=(64, 48))
    b.add_light(pos=(0.0, 0.0, 2.0), direction=(0.0, 0.0, -1.0))
    b.add_object(obj, name="a", free=False, visual=(mesh.vertices, mesh.faces))
    b.add_camera("top", pos=(0.0, 0.0, 0.5), quat=(1.0, 0.0, 0.0, 0.0), fovy_deg=45.0)  # looks down -z
    m = b.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    with mujoco.Renderer(m, 48, 64) as r:
        r.enable_depth_rendering()
        r.update_scene(d, camera="top")
        depth = r.render()
    assert depth[24, 32] == pytest.approx(0.5 - 0.05, abs=1e-3)  # the box's top face, 5 cm above its centre


def test_bad_physics_flag_and_bad_object_are_named() -> None:
    with pytest.raises(InvalidInputError, match="warmstrat"):
        ModelBuilder("x", physics=Physics(flags={"warmstrat": "disable"}))
    obj, _ = _box("flat")
    flat = SimObject(obj.id, (np.zeros((3, 3)),), obj.mass, obj.inertia, obj.friction)
    with pytest.raises(InvalidInputError, match="flat"):
        ModelBuilder("x").add_object(flat, name="a")

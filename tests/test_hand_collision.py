"""FCL geometry agrees with MuJoCo's contacts; the batched check agrees with the single one."""

from __future__ import annotations

import fcl
import mujoco
import numpy as np
import pytest

from graspforge.core.transforms import matrix_to_quat
from graspforge.hand import HandCollision, HandIndex, forward_kinematics, load_hand
from graspforge.sim.builder import ModelBuilder

HAND = load_hand()
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
BOX_HALF = np.array([0.02, 0.03, 0.015])
SPHERE_R = 0.02


def _obj(kind: str, pos: np.ndarray, rot: np.ndarray) -> tuple[mujoco.MjModel, fcl.CollisionObject]:
    """The hand plus a fixed box or sphere geom "obj" at ``pos``/``rot``, and the same shape in FCL."""
    builder = ModelBuilder()
    builder.add_hand(HAND)
    if kind == "box":
        builder.spec.worldbody.add_geom(name="obj", type=mujoco.mjtGeom.mjGEOM_BOX, size=BOX_HALF, pos=pos,
                                        quat=matrix_to_quat(rot))
        return builder.compile(), fcl.CollisionObject(fcl.Box(*(2 * BOX_HALF)), fcl.Transform(rot, pos))
    builder.spec.worldbody.add_geom(name="obj", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[SPHERE_R, 0.0, 0.0], pos=pos)
    return builder.compile(), fcl.CollisionObject(fcl.Sphere(SPHERE_R), fcl.Transform(pos))


def _cases():
    """(kind, grasp type, link, gap): the object placed ``gap`` metres off a link's inner side."""
    for kind in ("box", "sphere"):
        for gtype, link in (("medium_wrap", "palm"), ("pen_pinch", "index_distal"),
                            ("precision_sphere", "middle_middle")):
            for gap in (-0.004, -0.0005, 0.003):  # penetrating, touching, free
                yield kind, gtype, link, gap


@pytest.mark.parametrize("kind,gtype,link,gap", list(_cases()))
def test_fcl_agrees_with_mujoco(kind: str, gtype: str, link: str, gap: float) -> None:
    theta = HAND.grasp_type(gtype).close
    wrist_pos = np.array([0.1, -0.2, 0.3])
    wrist_quat = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])
    frames = forward_kinematics(HAND, wrist_pos, wrist_quat, theta)
    li = HAND.link_index(link)
    g = HAND.links[li].geoms[0]
    # a point on the link's palmar (+x) surface, then out along that normal
    half = g.radius if g.type == "capsule" else g.half_size[0]
    extent = SPHERE_R if kind == "sphere" else BOX_HALF[0]
    normal = frames[li, :3, 0]
    surface = frames[li, :3, :3] @ g.centre + frames[li, :3, 3] + half * normal
    centre = surface + (extent + gap) * normal
    model, obj = _obj(kind, centre, frames[li, :3, :3])  # a box is aligned with the link: face on the surface
    data = mujoco.MjData(model)
    index = HandIndex.from_model(HAND, model)
    index.set_hand(model, data, wrist_pos, wrist_quat, theta)
    mujoco.mj_forward(model, data)
    mj_links = index.touching_links(model, data, [model.geom("obj").id])
    hc = HandCollision(HAND).set_pose(wrist_pos, wrist_quat, theta)
    fcl_touch = hc.collide(obj)
    assert fcl_touch == bool(mj_links)
    assert hc.colliding_links(obj) == mj_links
    assert (li in mj_links) == (gap < 0)
    assert (hc.distance(obj) > 0) == (not fcl_touch)
    assert (hc.penetration(obj) > 0) == fcl_touch


def test_collide_many_matches_single_checks() -> None:
    hc = HandCollision(HAND)
    theta = HAND.grasp_type("precision_sphere").open
    obj = fcl.CollisionObject(fcl.Sphere(0.04), fcl.Transform(np.array([0.01, 0.02, -0.03])))
    rng = np.random.default_rng(1)
    pos = rng.uniform(-0.15, 0.15, (300, 3))
    quat = rng.normal(size=(300, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    batched = hc.collide_many(obj, pos, quat, theta)
    single = np.array([hc.set_pose(p, q, theta).collide(obj) for p, q in zip(pos, quat)])
    assert 0 < batched.sum() < len(batched)
    np.testing.assert_array_equal(batched, single)
    np.testing.assert_allclose(obj.getTranslation(), [0.01, 0.02, -0.03])

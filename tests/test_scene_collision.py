"""SceneCollider: agrees with HandCollision and with MuJoCo's contacts; table, margin and ignore rules."""

from __future__ import annotations

import fcl
import mujoco
import numpy as np
import pytest
import trimesh

from graspforge.core.errors import InvalidInputError
from graspforge.core.transforms import matrix_to_quat, quat_to_matrix
from graspforge.hand import HandCollision, HandIndex, load_hand
from graspforge.hand.scene_collision import FREE, OBJECT, TABLE, ConvexObject, SceneCollider, convex_shape
from graspforge.sim.builder import ModelBuilder, SimObject

HAND = load_hand()
BOX = trimesh.creation.box(extents=(0.06, 0.08, 0.10))


def _random_poses(n: int, seed: int, spread: float = 0.12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-spread, spread, (n, 3))
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    theta = np.array([HAND.grasp_types[i % 5].close for i in range(n)])
    return pos, quat, theta


def _pose(pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = quat_to_matrix(np.asarray(quat, dtype=float))
    t[:3, 3] = pos
    return t


def test_agrees_with_hand_collision_on_random_poses() -> None:
    pose = _pose((0.01, -0.02, 0.0), matrix_to_quat(trimesh.transformations.rotation_matrix(0.4, [1, 1, 0])[:3, :3]))
    collider = SceneCollider(HAND, [(ConvexObject.from_parts([BOX.vertices]), pose)], table_top_z=None)
    obj = fcl.CollisionObject(convex_shape(BOX.vertices), fcl.Transform(pose[:3, :3], pose[:3, 3]))
    pos, quat, theta = _random_poses(300, seed=3)
    got = collider.check(pos, quat, theta)
    hc = HandCollision(HAND)
    want = np.array([hc.set_pose(p, q, th).collide(obj) for p, q, th in zip(pos, quat, theta)])
    assert 30 < want.sum() < 270  # both outcomes are exercised
    np.testing.assert_array_equal(got == OBJECT, want)
    assert collider.narrow_checks < 300 * 17  # the AABB phase spared most primitive checks


def test_penetrating_poses_agree_with_mujoco_contacts() -> None:
    pose = _pose((0.0, 0.0, 0.0))
    collider = SceneCollider(HAND, [(ConvexObject.from_parts([BOX.vertices]), pose)], table_top_z=None)
    b = ModelBuilder("check", gravity=(0.0, 0.0, 0.0))
    b.add_hand(HAND)
    b.add_object(SimObject.from_mesh("box", BOX, density=500.0, friction=0.8), name="box", free=False)
    model = b.compile()
    data = mujoco.MjData(model)
    index = HandIndex.from_model(HAND, model)
    box_geoms = np.flatnonzero(model.geom_bodyid == model.body("box").id)
    hc = HandCollision(HAND)
    obj = fcl.CollisionObject(convex_shape(BOX.vertices), fcl.Transform())
    pos, quat, theta = _random_poses(200, seed=5)
    compared = 0
    for p, q, th, hit in zip(pos, quat, theta, collider.check(pos, quat, theta)):
        hc.set_pose(p, q, th)
        if 0 < hc.penetration(obj) < 1e-3 or (hit == FREE and hc.distance(obj) < 1e-3):
            continue  # grazing poses: MuJoCo's contact margin decides, not the geometry
        index.set_hand(model, data, p, q, HAND.couple(th))
        mujoco.mj_forward(model, data)
        assert (hit == OBJECT) == bool(index.touching_links(model, data, box_geoms))
        compared += 1
    assert compared > 150


def test_table_is_the_half_space_below_its_top() -> None:
    collider = SceneCollider(HAND, [], table_top_z=0.0, table_size_xy=(0.8, 0.8))
    down = matrix_to_quat(np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]))  # palm x (approach) = -z
    open_ = HAND.grasp_type("medium_wrap").open
    heights = np.array([0.30, 0.02, -0.05])
    got = collider.check(np.c_[np.zeros((3, 2)), heights], np.tile(down, (3, 1)), np.tile(open_, (3, 1)))
    assert got.tolist() == [FREE, TABLE, TABLE]
    off_table = collider.check(np.array([[2.0, 0.0, -0.05]]), down[None], open_[None])
    assert off_table.tolist() == [FREE]  # beyond the table's edge nothing is below its top


def test_margin_and_ignored_object() -> None:
    collider0 = SceneCollider(HAND, [(ConvexObject.from_parts([BOX.vertices]), _pose())], table_top_z=None, margin=0.0)
    collider5 = SceneCollider(HAND, [(ConvexObject.from_parts([BOX.vertices]), _pose())], table_top_z=None,
                              margin=0.005)
    hc = HandCollision(HAND)
    obj = fcl.CollisionObject(convex_shape(BOX.vertices), fcl.Transform())
    pos, quat, theta = _random_poses(400, seed=11)
    dist = np.array([hc.set_pose(p, q, th).distance(obj) for p, q, th in zip(pos, quat, theta)])
    near = (dist > 0.0005) & (dist < 0.0045)
    assert near.sum() >= 3
    assert (collider0.check(pos[near], quat[near], theta[near]) == FREE).all()
    assert (collider5.check(pos[near], quat[near], theta[near]) == OBJECT).all()
    hits = collider0.check(pos, quat, theta) == OBJECT
    assert hits.any()
    ignored = collider0.check(pos[hits], quat[hits], theta[hits], ignore=np.zeros(hits.sum(), dtype=int))
    assert (ignored == FREE).all()


def test_a_negative_margin_hits_only_a_deeper_penetration() -> None:
    """A block pressed ``depth`` into the palm's front face hits at margin 0, at margin -2 mm only when deeper than
    2 mm; a margin that shrinks the thinnest primitive away is refused."""
    palm = HAND.links[0].geoms[0]
    face = palm.centre[0] + palm.half_size[0]
    block = ConvexObject.from_parts([trimesh.creation.box(extents=(0.02, 0.04, 0.05)).vertices])
    open_ = HAND.grasp_type("medium_wrap").open

    def hit(depth: float, margin: float) -> int:
        collider = SceneCollider(HAND, [(block, _pose((face + 0.01 - depth, -0.02, 0.045)))], table_top_z=None,
                                 margin=margin)
        return int(collider.check(np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0, 0.0]]), open_)[0])

    assert [hit(0.001, 0.0), hit(0.001, -0.002), hit(0.003, -0.002)] == [OBJECT, FREE, OBJECT]
    assert hit(-0.001, 0.0) == FREE
    thinnest = min(g.radius for link in HAND.links for g in link.geoms if g.type == "capsule")
    with pytest.raises(InvalidInputError, match="margin"):
        SceneCollider(HAND, [], margin=-thinnest)

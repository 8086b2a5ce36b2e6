"""The hand in MuJoCo (MjSpec): loads cleanly, matches the numpy/torch kinematics, coupling, self-contacts, a wrap."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from graspforge.core.transforms import quat_to_matrix
from graspforge.hand import HandIndex, HandLayer, forward_kinematics, load_hand
from graspforge.sim.builder import ModelBuilder

HAND = load_hand()
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _model(gravity: tuple[float, float, float] = (0.0, 0.0, -9.81), cylinder_x: float | None = None
           ) -> tuple[mujoco.MjModel, mujoco.MjData, HandIndex]:
    """The hand alone, or with a fixed 6 cm cylinder (axis across the palm) at ``x = cylinder_x``."""
    builder = ModelBuilder(gravity=gravity)
    builder.add_hand(HAND)
    if cylinder_x is not None:
        builder.spec.worldbody.add_geom(name="obj", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.03, 0.08, 0.0],
                                        pos=[cylinder_x, 0.0, 0.128], quat=[np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])
    model = builder.compile()
    return model, mujoco.MjData(model), HandIndex.from_model(HAND, model)


def _rotation_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = (np.einsum("...ij,...ij->...", a, b) - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))


def test_loads_and_steps_without_warnings() -> None:
    model, data, index = _model()
    assert model.nu == 15 and model.nmocap == 1
    assert model.body_subtreemass[index.palm_body_id] == pytest.approx(1.15, abs=0.01)
    for _ in range(200):
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning)


def test_kinematics_match_mujoco() -> None:
    model, data, index = _model()
    layer = HandLayer(HAND).to(torch.float64)
    rng = np.random.default_rng(0)
    n = 100
    pos = rng.uniform(-0.5, 0.5, (n, 3))
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    theta = HAND.couple(rng.uniform(HAND.lower, HAND.upper, (n, HAND.n_joints)))
    rot_t, pos_t = (x.numpy() for x in layer(torch.tensor(pos), torch.tensor(quat), torch.tensor(theta)))
    frames_np = forward_kinematics(HAND, pos, quat, theta)
    for k in range(n):
        index.set_hand(model, data, pos[k], quat[k], theta[k])
        mujoco.mj_kinematics(model, data)
        mj_pos = data.xpos[index.link_body_ids]
        mj_rot = quat_to_matrix(data.xquat[index.link_body_ids])
        assert np.abs(pos_t[k] - mj_pos).max() < 1e-5
        assert _rotation_angle(rot_t[k], mj_rot).max() < 1e-5
        assert np.abs(frames_np[k, :, :3, 3] - mj_pos).max() < 1e-5
        assert _rotation_angle(frames_np[k, :, :3, :3], mj_rot).max() < 1e-5


@pytest.mark.parametrize("name", HAND.grasp_type_names)
def test_poses_free_of_mujoco_self_contacts(name: str) -> None:
    model, data, index = _model()
    g = HAND.grasp_type(name)
    for theta in (g.open, g.close):
        index.set_hand(model, data, np.zeros(3), IDENTITY, theta)
        mujoco.mj_forward(model, data)
        hand_hand = [c for c in data.contact[: data.ncon]
                     if index.geom_link[c.geom1] >= 0 and index.geom_link[c.geom2] >= 0]
        assert hand_hand == []


def _close(model, data, index, g, steps: int = 600) -> None:
    index.set_hand(model, data, np.zeros(3), IDENTITY, g.open)
    mujoco.mj_forward(model, data)
    for k in range(steps):
        a = min(1.0, k / (steps / 2))
        target = (1 - a) * g.open + a * g.close
        data.ctrl[index.actuator_ids] = target[index.actuator_joint]
        mujoco.mj_step(model, data)


def test_coupling_holds_after_closing_on_nothing() -> None:
    model, data, index = _model(gravity=(0.0, 0.0, 0.0))
    for g in HAND.grasp_types:
        _close(model, data, index, g)
        theta = index.theta(data)
        for c in HAND.couplings:
            assert abs(theta[c.joint] - c.ratio * theta[c.master]) < np.deg2rad(1.0)
        assert np.abs(theta - g.close).max() < np.deg2rad(3.0), g.name


def test_medium_wrap_encloses_a_6cm_cylinder() -> None:
    """Cylinder (axis across the palm) just in front of the palm face: thumb opposes the fingers."""
    centre_x = HAND.palm_face_offset + 0.03 + 0.005
    model, data, index = _model(gravity=(0.0, 0.0, 0.0), cylinder_x=centre_x)
    _close(model, data, index, HAND.grasp_type("medium_wrap"))
    touching = {HAND.link_names[i] for i in index.touching_links(model, data, [model.geom("obj").id])}
    assert "thumb_distal" in touching
    assert sum(any(f"{f}_{p}" in touching for p in ("proximal", "middle", "distal"))
               for f in ("index", "middle", "ring", "little")) >= 3


@pytest.mark.parametrize("mode", [True, "thumb", False])
def test_self_collision_modes_pick_the_hand_pairs_mujoco_collides(mode: bool | str) -> None:
    """MuJoCo's contype/conaffinity rule over the compiled geoms: ``"thumb"`` lets exactly the thumb's links
    meet the other fingers' (not finger with finger, not the palm), True every link pair, False none; every
    hand geom still collides with an object."""
    builder = ModelBuilder()
    builder.add_hand(HAND, self_collision=mode)
    obj = builder.spec.worldbody.add_geom(name="obj", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0])
    model = builder.compile()
    link = HandIndex.from_model(HAND, model).geom_link
    finger = np.array([HAND.links[li].finger if li >= 0 else "object" for li in link])
    ct, ca = model.geom_contype, model.geom_conaffinity

    def collides(a: int, b: int) -> bool:
        return bool(ct[a] & ca[b] or ct[b] & ca[a])

    hand_geoms = np.flatnonzero(link >= 0)
    obj_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, obj.name)
    assert all(collides(g, obj_id) for g in hand_geoms)
    thumb = HAND.fingers[0]
    for i, a in enumerate(hand_geoms):
        for b in hand_geoms[i + 1:]:
            if link[a] == link[b]:
                continue
            thumb_pair = (finger[a] == thumb) != (finger[b] == thumb) and "" not in (finger[a], finger[b])
            expected = {True: True, False: False, "thumb": thumb_pair}[mode]
            assert collides(a, b) == expected, (HAND.links[link[a]].name, HAND.links[link[b]].name)

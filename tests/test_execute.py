"""Grasp execution in a scene (graspforge.sim.execute): a wrap lifts a cylinder off the table, a miss
does not, the table stops the hand, the scene is restored, and the interpenetration volume of a known
hand–box overlap."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
import trimesh
from test_simulate import HAND, R_WRAP, wrap_pose

from graspforge.core.transforms import matrix_to_quat
from graspforge.sim import Protocol, SimObject
from graspforge.sim.execute import MIN_JERK_PEAK, Execution, PlacedObject, SceneExecutor, min_jerk

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
CYL_Z = 0.045  # a 9 cm cylinder standing on the table


def cylinder() -> SimObject:
    return SimObject.from_mesh("cyl", trimesh.creation.cylinder(radius=0.03, height=0.09, sections=32),
                               density=500.0, friction=1.0)


def wrap() -> tuple[np.ndarray, np.ndarray]:
    """A medium wrap of the standing cylinder, world frame: the cylinder's axis across the palm, the
    fingers' span 4 cm above the table and moved 2 cm toward the fingers' base, so the open thumb
    clears the cylinder's top on the approach."""
    pos, quat = wrap_pose(0.03)
    return pos + [0.0, 0.0, 0.04] + R_WRAP @ [0.0, 0.0, -0.02], quat


@pytest.fixture(scope="module")
def executor() -> SceneExecutor:
    box = SimObject.from_mesh("box", trimesh.creation.box(extents=(0.05, 0.05, 0.05)), density=500.0, friction=0.8)
    objects = [PlacedObject(cylinder(), np.array([0.0, 0.0, CYL_Z]), IDENTITY),
               PlacedObject(box, np.array([0.25, 0.25, 0.025]), IDENTITY)]
    return SceneExecutor(HAND, objects, (0.8, 0.8, 0.04), Protocol(), Execution(wrist="weld"))


def test_a_wrap_lifts_the_cylinder_and_the_scene_is_restored_for_the_next_attempt(executor: SceneExecutor) -> None:
    pos, quat = wrap()
    first = executor.attempt(0, "medium_wrap", pos, quat)
    assert first.success and first.failure_reason == "" and first.lifted_m >= 0.20
    assert first.n_contacts >= 2 and first.approach_error_m < 0.01
    assert first.steps <= Protocol().steps(0.3 + 0.25 + 0.15) + 1000
    miss = executor.attempt(0, "medium_wrap", pos + [0.15, 0.0, 0.0], quat)  # 15 cm short along the approach
    assert not miss.success and miss.failure_reason == "no_contact"
    again = executor.attempt(0, "medium_wrap", pos, quat)
    assert dataclasses.replace(again, contacts_object=None) == dataclasses.replace(first, contacts_object=None)


def test_the_table_stops_the_hand(executor: SceneExecutor) -> None:
    """Palm +x (the approach) pointing down: a wrist pose 6 cm into the table is never reached."""
    down = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]).T  # palm +x = world -z
    quat = matrix_to_quat(down)
    free = executor.attempt(1, "medium_wrap", np.array([-0.25, 0.25, 0.10]), quat)
    blocked = executor.attempt(1, "medium_wrap", np.array([-0.25, 0.25, -0.06]), quat)
    assert free.approach_error_m < 0.005
    assert blocked.approach_error_m > 0.04  # the palm (its back 2 cm behind the wrist) rests on the table top


def test_interpenetration_of_a_box_through_the_palm_matches_its_volume() -> None:
    """The palm box spans x [-0.02, 0.01], y [-0.056, 0.05], z [0, 0.095] (hand at the origin); a box
    object over x [-0.05, 0.0012], y [-0.0413, 0.0013], z [0.0191, 0.0712] overlaps it in
    21.2 x 42.6 x 52.1 mm = 47.05 cm^3 (clear of the thumb base and the fingers)."""
    lo, hi = np.array([-0.05, -0.0413, 0.0191]), np.array([0.0012, 0.0013, 0.0712])
    box = SimObject.from_mesh("box", trimesh.creation.box(extents=hi - lo), density=500.0, friction=0.8)
    ex = SceneExecutor(HAND, [PlacedObject(box, (lo + hi) / 2, IDENTITY)], (0.8, 0.8, 0.04), Protocol(),
                       Execution(wrist="weld"))
    far = np.array([0.0, 0.0, 0.3])
    ex.index.set_hand(ex.model, ex.data, far, IDENTITY, HAND.couple(HAND.grasp_type("medium_wrap").open))
    ex.data.qpos[:3] = (lo + hi) / 2 + far  # the box (first free joint) moved with the hand, above the table
    import mujoco

    mujoco.mj_forward(ex.model, ex.data)
    analytic = (0.0012 + 0.02) * (0.0013 + 0.0413) * (0.0712 - 0.0191) * 1e6
    assert ex.interpenetration_cm3() == pytest.approx(analytic, rel=0.10)
    ex.data.qpos[:3] += [0.3, 0.0, 0.0]
    mujoco.mj_forward(ex.model, ex.data)
    assert ex.interpenetration_cm3() == 0.0


def test_hold_target_keeps_the_object_where_it_settled_until_the_lift() -> None:
    """With ``welds``, ``hold_target`` holds the target through approach and closing (as simulate holds its
    object) and releases it for the lift (``"release"``: as simulate does); a weld of an object off the origin
    holds it at its own pose."""
    start = np.array([0.1, 0.05, CYL_Z])
    quat = matrix_to_quat(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))  # 90 deg about z
    ex = SceneExecutor(HAND, [PlacedObject(cylinder(), start, quat)], (0.8, 0.8, 0.04), Protocol(),
                       Execution(wrist="weld"), welds=True)
    pos, wrist_quat = wrap()
    held = ex.attempt(0, "medium_wrap", pos + start - [0.0, 0.0, CYL_Z], wrist_quat, hold_target=True)
    assert held.success and held.moved_closure_m < 0.005  # a weld is a stiff spring: millimetres, not the origin
    # let go as simulate lets its object go (gravity off, damped, then free), then lifted: the model is left as it was
    released = ex.attempt(0, "medium_wrap", pos + start - [0.0, 0.0, CYL_Z], wrist_quat, hold_target="release")
    assert released.success and released.steps > held.steps
    assert ex.model.opt.gravity.tolist() == [0.0, 0.0, -9.81] and not ex.model.dof_damping[:6].any()
    free = ex.attempt(0, "medium_wrap", pos + start - [0.0, 0.0, CYL_Z] + [0.0, 0.03, 0.0], wrist_quat)
    assert free.moved_closure_m > 0.02  # off-centre, the closing fingers push the free cylinder


def test_the_kinematic_closing_lifts_too_and_stops_the_fingers_at_the_table() -> None:
    """execution.closing kinematic: the wrap lifts the cylinder; with the fingers' span 5 mm above the table
    they stop short of the table top, which a closing blind to the table would sweep them through."""
    objects = [PlacedObject(cylinder(), np.array([0.0, 0.0, CYL_Z]), IDENTITY)]
    ex = SceneExecutor(HAND, objects, (0.8, 0.8, 0.04), Protocol(), Execution(closing="kinematic", wrist="weld"))
    pos, quat = wrap()
    r = ex.attempt(0, "medium_wrap", pos, quat)
    assert r.success and r.lifted_m >= 0.20
    m, d, idx = ex.model, ex.data, ex.index
    table = set(np.flatnonzero(idx.geom_link < 0)) - set(ex.object_geoms[0])

    def into_table() -> float:
        mujoco.mj_collision(m, d)
        c = d.contact
        return max([-c.dist[i] for i in range(d.ncon) if {c.geom1[i], c.geom2[i]} & table
                    and max(idx.geom_link[c.geom1[i]], idx.geom_link[c.geom2[i]]) >= 0], default=0.0)

    theta_open, theta_close = ex._types["medium_wrap"]
    low = ex.attempt(0, "medium_wrap", pos - [0.0, 0.0, 0.035], quat, until_closure=True)
    # the wrist weld is as stiff as a contact: commanded 35 mm into the table, the hand presses ~13 mm in
    assert low.failure_reason == "not_lifted" and into_table() < 0.02
    d.qpos[idx.qpos_adr] = theta_open
    mujoco.mj_kinematics(m, d)
    at_open = into_table()  # the hand as the press left it, fingers open (what already touches the table)
    ex._scene_closer.close_kinematic(m, d, theta_open, theta_close)
    assert into_table() <= at_open  # every finger stopped one step short of the table
    d.qpos[idx.qpos_adr] = theta_open
    ex.closer.close_kinematic(m, d, theta_open, theta_close)  # the objects' closer: blind to the table
    assert into_table() > at_open + 0.01


def test_the_hand_target_moves_every_step_within_its_acceleration_bound() -> None:
    """The approach and the lift follow a minimum-jerk profile, one target per step: the target's
    acceleration (its second difference) peaks at 5.77 L / T^2, under ``max_acceleration_m_s2`` for
    the defaults; a lift too fast for the bound is refused."""
    ex, dt = Execution(), Protocol().physics.timestep
    for length, seconds in ((ex.pregrasp_m, ex.approach_s), (ex.lift_m, ex.lift_s)):
        n = round(seconds / dt)
        path = length * np.r_[0.0, 0.0, min_jerk(n), 1.0, 1.0]
        acc = np.abs(np.diff(path, n=2)) / dt**2
        assert acc.max() <= ex.max_acceleration_m_s2
        assert acc.max() == pytest.approx(MIN_JERK_PEAK * length / seconds**2, rel=0.01)
        assert np.all(np.diff(path) >= 0) and path[-1] == length
    with pytest.raises(ValueError, match="lift peaks at"):
        Execution(lift_s=0.5)


def test_the_hand_reaches_the_approach_and_lift_targets_and_an_attempt_reproduces(executor: SceneExecutor) -> None:
    """An approach into free space ends with the palm at the wrist pose, its measured peak acceleration the
    profile's; a held object rises with the hand; two attempts from the restored scene are equal bit for bit."""
    down = matrix_to_quat(np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]).T)  # palm +x = world -z
    free = executor.attempt(1, "medium_wrap", np.array([-0.25, 0.25, 0.15]), down)
    bound = Execution().max_acceleration_m_s2
    assert free.approach_error_m < 0.001 and free.failure_reason == "no_contact"
    assert 0.8 * MIN_JERK_PEAK * 0.05 / 0.4**2 < free.peak_hand_acc_m_s2 <= 1.05 * bound
    pos, quat = wrap()
    first = executor.attempt(0, "medium_wrap", pos, quat)
    assert first.success
    d, idx = executor.data, executor.index
    assert first.lifted_m >= Execution().success_height_m
    assert abs(d.mocap_pos[idx.mocap_id, 2] - d.xpos[idx.palm_body_id, 2]) < 0.005  # the palm follows its target
    again = executor.attempt(0, "medium_wrap", pos, quat)
    assert np.array_equal(again.contacts_object, first.contacts_object)
    assert dataclasses.replace(again, contacts_object=None) == dataclasses.replace(first, contacts_object=None)


def hand_model(model: mujoco.MjModel, index) -> dict[str, np.ndarray]:
    """What makes the hand in a compiled model: its bodies (the palm's parent the mocap body or not),
    joints, geoms and actuators, in the hand spec's order."""
    bodies, geoms = index.link_body_ids, np.flatnonzero(index.geom_link >= 0)
    mocap = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hand_mocap")
    joints, actuators = model.dof_jntid[index.dof_adr], index.actuator_ids
    return {
        "palm_on_mocap": np.array([model.body_parentid[bodies[0]] == mocap]),
        "palm_joints": np.array([model.body_jntnum[bodies[0]]]),
        "body": np.c_[model.body_mass[bodies], model.body_inertia[bodies], model.body_gravcomp[bodies],
                      model.body_pos[bodies[1:]].tolist() + [[0.0] * 3], model.body_quat[bodies]],
        "joint": np.c_[model.jnt_type[joints], model.jnt_range[joints], model.dof_armature[index.dof_adr],
                       model.dof_damping[index.dof_adr]],
        "geom": np.c_[model.geom_type[geoms], model.geom_size[geoms], model.geom_pos[geoms], model.geom_friction[geoms],
                      model.geom_solref[geoms], model.geom_solimp[geoms], model.geom_margin[geoms],
                      model.geom_contype[geoms], model.geom_conaffinity[geoms], model.geom_condim[geoms]],
        "actuator": np.c_[model.actuator_gainprm[actuators, :3], model.actuator_biasprm[actuators, :3],
                          model.actuator_forcerange[actuators]],
    }


def test_the_rigid_wrist_is_the_hand_simulate_labels_with() -> None:
    """execution.wrist rigid builds the hand exactly as simulate's model does (graspforge.sim.model.WRIST):
    the palm the mocap body's child without joints, every hand body, joint, geom and actuator alike; the
    weld differs."""
    from graspforge.sim.model import WRIST, GraspModel

    protocol, placed = Protocol(), [PlacedObject(cylinder(), np.array([0.0, 0.0, CYL_Z]), IDENTITY)]
    labelling = GraspModel.build(HAND, cylinder(), protocol)
    rigid = SceneExecutor(HAND, placed, (0.8, 0.8, 0.04), protocol, Execution(wrist="rigid"))
    weld = SceneExecutor(HAND, placed, (0.8, 0.8, 0.04), protocol, Execution(wrist="weld"))
    assert labelling.index.wrist == rigid.index.wrist == WRIST == "rigid" and weld.index.wrist == "weld"
    expected = hand_model(labelling.model, labelling.index)
    assert expected["palm_on_mocap"].all() and not expected["palm_joints"].any()
    got = hand_model(rigid.model, rigid.index)
    for name, value in expected.items():
        assert np.array_equal(got[name], value), name
    assert not np.array_equal(hand_model(weld.model, weld.index)["palm_on_mocap"], expected["palm_on_mocap"])


def test_the_rigid_hand_reaches_its_targets_lifts_and_reproduces() -> None:
    """With the rigid wrist the palm is at the wrist pose when the approach ends, the wrap lifts the
    cylinder, and with the success height out of reach the lift runs its whole profile: the table ends
    lift_m below the hand, the held cylinder lift_m higher relative to it; the hand's measured peak
    acceleration is the profile's; two attempts are equal bit for bit."""
    ex_args = (HAND, [PlacedObject(cylinder(), np.array([0.0, 0.0, CYL_Z]), IDENTITY)], (0.8, 0.8, 0.04), Protocol())
    ex = SceneExecutor(*ex_args, Execution(wrist="rigid"))
    pos, quat = wrap()
    pos = pos + [0.0, 0.0, 0.02]  # the palm 12 mm clear of the table: the rigid hand goes where it is sent
    first = ex.attempt(0, "medium_wrap", pos, quat, until_closure=True)
    assert np.array_equal(ex.data.xpos[ex.index.palm_body_id], pos) and first.approach_error_m == 0.0
    first = ex.attempt(0, "medium_wrap", pos, quat)
    assert first.success and first.lifted_m >= 0.20 and first.n_contacts >= 2
    bound = Execution().max_acceleration_m_s2
    assert 0.95 * MIN_JERK_PEAK * 0.05 / 0.4**2 < first.peak_hand_acc_m_s2 <= bound
    again = ex.attempt(0, "medium_wrap", pos, quat)
    assert np.array_equal(again.contacts_object, first.contacts_object)
    assert dataclasses.replace(again, contacts_object=None) == dataclasses.replace(first, contacts_object=None)
    whole = SceneExecutor(*ex_args, Execution(wrist="rigid", success_height_m=0.3))
    held = whole.attempt(0, "medium_wrap", pos, quat)
    assert whole.data.qpos[whole._table_qpos] == pytest.approx(-Execution().lift_m, abs=1e-9)
    assert held.failure_reason == "slipped" and held.lifted_m == pytest.approx(Execution().lift_m, abs=0.01)
    assert whole.model.opt.gravity[2] == Protocol().gravity[2]  # the lift's frame acceleration is undone


def test_a_rigid_hand_driven_into_the_table_fails_its_approach() -> None:
    """Palm +x (the approach) pointing down: a wrist pose 6 cm over the table, which the open thumb reaches
    below, fails as ``approach`` at the step the hand went deeper than max_approach_penetration_m, before
    the approach's end and the closing; one 10 cm over the table does not."""
    box = SimObject.from_mesh("box", trimesh.creation.box(extents=(0.05, 0.05, 0.05)), density=500.0, friction=0.8)
    ex = SceneExecutor(HAND, [PlacedObject(box, np.array([0.25, 0.25, 0.025]), IDENTITY)], (0.8, 0.8, 0.04),
                       Protocol(), Execution(wrist="rigid"))
    down = matrix_to_quat(np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]).T)
    free = ex.attempt(0, "medium_wrap", np.array([-0.25, 0.25, 0.10]), down)
    blocked = ex.attempt(0, "medium_wrap", np.array([-0.25, 0.25, 0.06]), down)
    assert free.failure_reason == "no_contact" and free.approach_error_m == 0.0
    bound = Execution().max_approach_penetration_m
    assert blocked.failure_reason == "approach" and bound < blocked.approach_error_m < bound + 0.002
    assert 1 < blocked.steps < Protocol().steps(Execution().approach_s) and blocked.n_contacts == 0

"""The grasp protocol core (graspforge.sim) on hand-built objects: good, missed, too big, unstable,
the physical-validity gates and the robustness re-test."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
import trimesh

from graspforge.core.transforms import quat_multiply
from graspforge.hand import HandSpec, load_hand
from graspforge.hand.kinematics import matrix_to_quat
from graspforge.hand.sampling import approach_frames, wrist_positions
from graspforge.hand.spec import GraspType
from graspforge.sim import (
    ROBUST_DIRECTIONS,
    Actuators,
    Gates,
    GraspResult,
    GraspSimulator,
    Phases,
    Physics,
    Protocol,
    Recentre,
    Reproduce,
    Robust,
    Shake,
    SimObject,
    Success,
)
from graspforge.sim.run import perturbations
from graspforge.sim.schedule import Schedule

HAND = load_hand()
#: Palm axes in the object frame for an approach along -x onto a z-axis cylinder: palm +x (approach)
#: = object -x, palm +y (across the palm) = cylinder axis, palm +z (fingers) = object +y.
R_WRAP = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]).T
Q_WRAP = matrix_to_quat(R_WRAP)


def cylinder(radius: float = 0.03, height: float = 0.15) -> SimObject:
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=32)
    return SimObject.from_mesh("cylinder", mesh, density=500.0, friction=1.0)


def wrap_pose(radius: float, out: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Wrist pose (object frame) putting the object's axis across the palm, at mid-height.

    The axis lies in front of the palm's inner face by radius + 5 mm (x) and 10 mm past the
    index finger's base (z = 0.105 m); ``out`` moves the hand back along the approach.
    """
    centre_in_palm = np.array([HAND.palm_face_offset + radius + 0.005 + out, 0.0, 0.105])
    return -R_WRAP @ centre_in_palm, Q_WRAP


@pytest.fixture(scope="module")
def cylinder_sim() -> GraspSimulator:
    return GraspSimulator(HAND, cylinder(), Protocol())


def test_medium_wrap_around_cylinder_succeeds(cylinder_sim: GraspSimulator) -> None:
    r = cylinder_sim.simulate("medium_wrap", *wrap_pose(0.03))
    assert r.success and r.failure_reason == ""
    assert r.n_contacts >= 3 and r.contact_coverage > 0.25
    assert any(n.startswith("thumb") for n in r.touched_links)  # opposed by the thumb
    assert sum(n.startswith(("index", "middle", "ring", "little")) for n in r.touched_links) >= 3
    assert r.displacement_m < 0.05 and np.rad2deg(r.rotation_rad) < 15
    assert 0 <= r.penetration_m < 0.003
    # joint limits are soft (MuJoCo's default solref 0.02 s): the loaded thumb presses 0.053 rad past its -6 deg
    # stop, the press's targets at the close pose at once and the rigid wrist not yielding to it
    assert r.theta.shape == (20,) and HAND.within_limits(r.theta, tol=0.06)
    assert r.robust and r.held == (True,) * 6  # held under gravity along each of +-x, +-y, +-z
    assert r.self_penetration_m <= Protocol().gates.max_self_penetration_m
    # the whole protocol ran: press (>= its minimum) + release + hold (>= hold_min) + the full shake
    p = Protocol()
    minimum = p.steps(p.phases.close_settle_min_s) + p.steps(p.phases.release_s) + p.steps(p.phases.hold_min_s)
    assert r.steps >= minimum + len(p.shake_trajectory()) + r.robust_steps
    assert r.robust_steps >= 5 * p.steps(p.robust.hold_min_s)  # -z is the hold's own run, not stepped again


def test_phase_names_every_step_of_the_protocol_in_order(cylinder_sim: GraspSimulator, monkeypatch) -> None:
    """``GraspSimulator.phase`` (what benchmarks split the engine's time by): each step of a success runs
    in one of the protocol's phases, in the protocol's order; the shake's steps are its trajectory's."""
    sim, step = cylinder_sim, mujoco.mj_step
    seen: list[str] = []

    def spy(model: mujoco.MjModel, data: mujoco.MjData, nstep: int = 1) -> None:
        seen.extend([sim.phase] * nstep)
        step(model, data, nstep=nstep)

    monkeypatch.setattr(mujoco, "mj_step", spy)
    r = sim.simulate("medium_wrap", *wrap_pose(0.03))
    assert r.success and r.robust and len(seen) == r.steps
    runs = [p for i, p in enumerate(seen) if i == 0 or seen[i - 1] != p]
    assert runs == ["close", "release", "settle", "hold", "shake", "robust"]
    assert seen.count("shake") == len(sim.protocol.shake_trajectory())
    assert seen.count("robust") == r.robust_steps
    assert set(GraspSimulator.PHASES) >= set(runs) | {"kinematic"}


def test_each_phase_method_runs_in_protocol_order(monkeypatch) -> None:
    """A success runs every phase method of ``PHASES`` once, in order, with ``phase`` naming it; a pose
    that touches nothing ends after the kinematic closing."""
    calls: list[tuple[str, str]] = []  # (method, sim.phase while it runs)
    for name in GraspSimulator.PHASES:
        def spy(self, *args, _name=name, _method=getattr(GraspSimulator, name)):
            calls.append((_name, self.phase))
            return _method(self, *args)
        monkeypatch.setattr(GraspSimulator, name, spy)
    sim = GraspSimulator(HAND, cylinder(), Protocol())
    assert sim.simulate("medium_wrap", *wrap_pose(0.03)).robust
    assert calls == [(name, name) for name in GraspSimulator.PHASES]
    calls.clear()
    assert sim.simulate("medium_wrap", *wrap_pose(0.03, out=0.10)).failure_reason == "no_contact"
    assert calls == [("kinematic", "kinematic")]


@pytest.mark.parametrize("protocol", [Protocol(), Protocol(
    physics=Physics(timestep=0.001), duration_scale=2.0, shake=Shake(cycles=2),
    phases=Phases(release_s=0.1, settle_max_s=0.4, hold_min_s=0.2, hold_max_s=0.7, check_steps=7),
    robust=Robust(hold_min_s=0.03, hold_max_s=0.4), success=Success(max_rotation_deg=10, settle_max_rotation_deg=20))])
def test_the_schedule_is_the_protocol_in_steps(protocol: Protocol) -> None:
    """``Schedule``: every duration in steps of the timestep (duration_scale applied), thresholds in radians."""
    ph, rb, ok = protocol.phases, protocol.robust, protocol.success
    s = GraspSimulator(HAND, cylinder(), protocol).schedule
    scale = protocol.duration_scale / protocol.physics.timestep
    assert dataclasses.asdict(s) == {
        "check_steps": ph.check_steps,
        "press_min_steps": round(ph.close_settle_min_s * scale), "press_max_steps": round(ph.close_settle_s * scale),
        "release_steps": round(ph.release_s * scale), "settle_max_steps": round(ph.settle_max_s * scale),
        "hold_min_steps": round(ph.hold_min_s * scale), "hold_max_steps": round(ph.hold_max_s * scale),
        "shake_pulses": round(protocol.shake.cycles * protocol.duration_scale),
        "robust_hold_min_steps": round(rb.hold_min_s * scale), "robust_hold_max_steps": round(rb.hold_max_s * scale),
        "max_displacement_m": ok.max_displacement_m, "max_rotation_rad": pytest.approx(np.deg2rad(ok.max_rotation_deg)),
        "settle_max_rotation_rad": pytest.approx(np.deg2rad(ok.settle_max_rotation_deg)),
        "rest_speed_m_s": ph.rest_speed, "rest_angular_speed_rad_s": ph.rest_angular_speed,
        "hold_direction": list(ROBUST_DIRECTIONS).index("-z"),  # both re-test holds within the hold's
    }
    if protocol.duration_scale == 1.0:
        assert (s.press_min_steps, s.press_max_steps, s.release_steps, s.settle_max_steps, s.hold_min_steps,
                s.hold_max_steps, s.shake_pulses, s.robust_hold_min_steps, s.robust_hold_max_steps) == (
                    25, 75, 75, 150, 10, 250, 1, 10, 250)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.release_steps = 1


def test_a_success_must_also_succeed_from_a_perturbed_pose(cylinder_sim: GraspSimulator) -> None:
    pose = wrap_pose(0.03)
    single = cylinder_sim.simulate("medium_wrap", *pose)  # default: no re-run
    on = GraspSimulator(HAND, cylinder(), dataclasses.replace(Protocol(), reproduce=Reproduce(trials=1)))
    rerun = on.simulate("medium_wrap", *pose)  # 1 re-run, 2 mm / 2 deg: the centred wrap holds there too
    assert rerun.success and single.success and rerun.steps > single.steps  # the re-run is paid in steps
    np.testing.assert_array_equal(rerun.theta, single.theta)  # the label is the main run's
    # moved 8 cm the hand misses the object: the success is rejected, and not tested for robustness
    far = GraspSimulator(HAND, cylinder(), dataclasses.replace(
        Protocol(), reproduce=Reproduce(trials=1, offset_m=0.08, angle_deg=0.0)))
    r = far.simulate("medium_wrap", *pose)
    assert not r.success and r.failure_reason == "not_reproducible"
    assert not r.robust and r.held == (None,) * 6 and r.robust_steps == 0


def test_perturbations_are_deterministic_and_of_the_stated_size() -> None:
    pos, quat = wrap_pose(0.03)
    a = perturbations("medium_wrap", pos, quat, 3, 0.002, np.deg2rad(2.0))
    b = perturbations("medium_wrap", pos.copy(), quat.copy(), 3, 0.002, np.deg2rad(2.0))
    other = perturbations("medium_wrap", pos + 1e-3, quat, 3, 0.002, np.deg2rad(2.0))
    for (da, qa), (db, qb), (do, _) in zip(a, b, other):
        np.testing.assert_array_equal(da, db)
        np.testing.assert_array_equal(qa, qb)
        assert np.linalg.norm(da) == pytest.approx(0.002) and not np.allclose(da, do)
        assert np.rad2deg(2 * np.arccos(qa[0])) == pytest.approx(2.0) and np.linalg.norm(qa) == pytest.approx(1.0)
    assert len({tuple(d) for d, _ in a}) == 3  # three different directions


def test_quat_multiply_is_mujocos_hamilton_product() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 4))
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    expected = np.empty(4)
    mujoco.mju_mulQuat(expected, a, b)
    got = quat_multiply(a, b)
    np.testing.assert_allclose(got * np.sign(got[0] * expected[0]), expected, atol=1e-12)


def test_same_grasp_10cm_out_has_no_contact(cylinder_sim: GraspSimulator) -> None:
    r = cylinder_sim.simulate("medium_wrap", *wrap_pose(0.03, out=0.10))
    assert not r.success and r.failure_reason == "no_contact"
    assert r.n_contacts == 0 and r.touched_links == [] and r.displacement_m == 0.0


def test_results_do_not_depend_on_order(cylinder_sim: GraspSimulator) -> None:
    good, far = wrap_pose(0.03), wrap_pose(0.03, out=0.10)
    a = cylinder_sim.simulate("medium_wrap", *good)
    cylinder_sim.simulate("medium_wrap", *far)
    b = cylinder_sim.simulate("medium_wrap", *good)
    assert_same_result(a, b)


def test_pruned_row_costs_nothing() -> None:
    r = GraspResult.pruned(HAND.grasp_type("medium_wrap").open)
    assert (r.success, r.failure_reason, r.steps, r.n_contacts) == (False, "pruned", 0, 0)


@pytest.mark.parametrize("grasp_type", ["medium_wrap", "precision_sphere"])
def test_sphere_too_large_for_the_hand_fails(grasp_type: str) -> None:
    radius = 0.12
    sphere = SimObject.from_mesh("big_sphere", trimesh.creation.icosphere(subdivisions=2, radius=radius),
                                 density=500.0, friction=1.0)
    r = GraspSimulator(HAND, sphere, Protocol()).simulate(grasp_type, *wrap_pose(radius))
    assert not r.success and r.failure_reason not in ("", "pruned")


@pytest.mark.parametrize("protocol", [
    Protocol(gravity=(0.0, 0.0, -1e12)),
    Protocol(physics=Physics(integrator="Euler", timestep=0.01),
             actuators=Actuators(kp_scale=1e6, force_limit_scale=1e6)),
], ids=["absurd-gravity", "absurd-gains"])
def test_unstable_physics_is_a_recorded_failure(protocol: Protocol, tmp_path, monkeypatch) -> None:
    import logging

    monkeypatch.chdir(tmp_path)
    messages: list[str] = []
    handler = logging.Handler(logging.DEBUG)
    handler.emit = lambda record: messages.append(record.getMessage())
    logger = logging.getLogger("graspforge")
    old_level = logger.level
    logger.setLevel(logging.DEBUG)  # setLevel, not a bare attribute: it clears the enabled-for cache
    logger.addHandler(handler)
    try:
        sim = GraspSimulator(HAND, cylinder(), protocol)
        r = sim.simulate("medium_wrap", *wrap_pose(0.03))
    finally:
        logger.removeHandler(handler)
        logger.setLevel(old_level)
    assert not r.success and r.failure_reason == "unstable_physics" and r.steps > 0
    assert any("unstable" in m for m in messages)  # MuJoCo's warning reaches the log ...
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()  # ... instead of a stray file in the cwd
    assert np.isfinite(r.theta).all() and np.isfinite([r.displacement_m, r.rotation_rad, r.penetration_m]).all()
    # the simulator is reusable afterwards: the next candidate starts from a clean state, so it
    # ends exactly as it does on a fresh simulator
    after = sim.simulate("medium_wrap", *wrap_pose(0.03, out=0.10))
    fresh = GraspSimulator(HAND, cylinder(), protocol).simulate("medium_wrap", *wrap_pose(0.03, out=0.10))
    assert_same_result(after, fresh)


def assert_same_result(a: GraspResult, b: GraspResult) -> None:
    """Two results are the same label, bit for bit."""
    for f in dataclasses.fields(GraspResult):
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y, f.name


@pytest.mark.parametrize("axes", ["together", "sequential"])
def test_shake_profile_is_smooth_and_bounded(axes: str) -> None:
    """Each palm axis gets one pulse of peak A: all at once (together, the default) or one after another."""
    p = Protocol(shake=Shake(axes=axes))
    path = p.shake_trajectory()
    dt = p.physics.timestep
    n_axis = round(1 / p.shake.frequency_hz / dt)
    assert path.shape == ((1 if axes == "together" else 3) * n_axis, 3)
    assert np.abs(path).max(axis=0) == pytest.approx([p.shake.amplitude_m] * 3, rel=1e-3)
    assert np.allclose(path[-1], 0.0, atol=1e-9)
    if axes == "together":
        assert np.array_equal(path[:, 0], path[:, 1]) and np.array_equal(path[:, 0], path[:, 2])
    else:
        assert np.count_nonzero(path, axis=1).max() == 1  # one axis at a time
    accel = np.diff(np.vstack([np.zeros(3), path]), n=2, axis=0) / dt**2
    assert np.abs(accel).max() < 83.2 * p.shake.amplitude_m * p.shake.frequency_hz**2 * 1.01
    assert len(Protocol(shake=Shake(axes=axes), duration_scale=2.0).shake_trajectory()) == 2 * len(path)


def test_shake_bounds_the_motion_per_pulse_set() -> None:
    """The shake's checks measure from the pose the shake starts in, with the success thresholds times the
    pulses per axis (2 at duration_scale 2); the release, settle and hold keep them (``motion_hook``)."""
    for scale in (2.0, 1.0):
        p = Protocol(duration_scale=scale)
        sim = GraspSimulator(HAND, cylinder(), p)
        calls: list[tuple[str, float]] = []  # (phase, scale) per check
        sim.motion_hook = lambda phase, disp, rot, s: calls.append((phase, s))
        assert sim.simulate("medium_wrap", *wrap_pose(0.03)).success
        shake = [c for c in calls if c[0] == "shake"]
        others = [c for c in calls if c[0] != "shake"]
        assert len(shake) == -(-len(p.shake_trajectory()) // p.phases.check_steps)
        assert {c[1] for c in others} == {1.0} and {c[1] for c in shake} == {scale}
        assert sim.schedule.shake_pulses == round(scale)


def degrees(pose: dict[str, list[float]]) -> np.ndarray:
    """(20,) rad from per-finger [ABD, IN, OUT, TIP] degrees."""
    return np.deg2rad([v for finger in HAND.fingers for v in pose[finger]])


FLAT = {"thumb": [-57, -6, 2, 2], "index": [0, 2, 2, 2], "middle": [0, 2, 2, 2], "ring": [0, 2, 2, 2],
        "little": [0, 2, 2, 2]}


def hand_with(grasp_type: GraspType) -> HandSpec:
    """The hand with one extra grasp type (for poses no real grasp type has)."""
    return dataclasses.replace(HAND, grasp_types=(*HAND.grasp_types, grasp_type))


def test_key_link_gate_rejects_a_pinch_held_by_palm_and_one_finger() -> None:
    """The index alone presses a box against the palm: it holds, but a pinch needs the thumb's
    and the index finger's distal links on the object."""
    close = dict(FLAT, index=[0, 50, 50, 50])
    pinch = HAND.grasp_type("pen_pinch")
    hand = hand_with(GraspType("index_press", degrees(FLAT), degrees(close), pinch.contact_links,
                               key_links=pinch.key_links))
    box = SimObject.from_mesh("box", trimesh.creation.box((0.03, 0.03, 0.03)), density=300.0, friction=1.0)
    pose = (-np.array([0.025, 0.037, 0.095]), np.array([1.0, 0.0, 0.0, 0.0]))  # box against the palm face
    without = GraspSimulator(hand, box, Protocol(gates=Gates(key_links=False))).simulate("index_press", *pose)
    assert without.success and set(without.touched_links) <= {"palm", "index_proximal", "index_middle", "index_distal"}
    r = GraspSimulator(hand, box, Protocol(recentre=Recentre(trials=0))).simulate("index_press", *pose)
    assert not r.success and not r.robust and r.failure_reason == "missing_key_links"
    assert r.steps < without.steps  # the gate ends the candidate at closure


def test_the_re_test_direction_of_the_hold_is_not_run_again(cylinder_sim: GraspSimulator) -> None:
    """Gravity along -z from the settled state is the hold's own run (a prefix of it): it is recorded as
    held without stepping, and the result is the one that stepping it gives, less its steps."""
    assert cylinder_sim.schedule.hold_direction == list(ROBUST_DIRECTIONS).index("-z")
    skipped = cylinder_sim.simulate("medium_wrap", *wrap_pose(0.03))
    stepping = GraspSimulator(HAND, cylinder(), Protocol())
    stepping.schedule = dataclasses.replace(stepping.schedule, hold_direction=None)
    full = stepping.simulate("medium_wrap", *wrap_pose(0.03))
    assert skipped.robust and skipped.held == full.held == (True,) * 6
    assert np.array_equal(skipped.theta, full.theta) and skipped.displacement_m == full.displacement_m
    assert 0 < skipped.robust_steps < full.robust_steps
    assert full.steps - skipped.steps == full.robust_steps - skipped.robust_steps
    # another hold gravity, or a re-test that holds longer than the hold, is stepped
    assert Schedule.of(Protocol(robust=Robust(hold_max_s=0.6))).hold_direction is None
    assert Schedule.of(Protocol(gravity=(0.0, -9.81, 0.0))).hold_direction == list(ROBUST_DIRECTIONS).index("-y")


def test_recentring_moves_the_wrist_until_the_missing_key_link_touches() -> None:
    """A pen pinch 5 mm beside a thin rod closes with the thumb alone on it; re-centred, the wrist moves
    a few mm toward the rod and the pinch holds, labelled at the moved pose."""
    rod = SimObject.from_mesh("rod", trimesh.creation.cylinder(radius=0.008, height=0.12, sections=24),
                              density=500.0, friction=1.0)
    rot = approach_frames(np.array([[1.0, 0.0, 0.0]]), np.deg2rad([90.0]))  # onto the rod's side, along -x
    wrist = wrist_positions(np.array([[0.008, -0.005, 0.0]]), rot, np.zeros(1), HAND.grasp_centre_of("pen_pinch"))
    pose = (wrist[0, 0, 0], matrix_to_quat(rot[0, 0]))
    off = Protocol(recentre=Recentre(trials=0))
    missed = GraspSimulator(HAND, rod, off).simulate("pen_pinch", *pose)
    assert missed.failure_reason == "missing_key_links" and not missed.wrist_shift.any()
    assert "index_distal" not in missed.touched_links
    r = GraspSimulator(HAND, rod, Protocol()).simulate("pen_pinch", *pose)
    assert r.success and {"thumb_distal", "index_distal"} <= set(r.touched_links)
    assert 0.001 < np.linalg.norm(r.wrist_shift) <= Protocol().recentre.max_shift_m and r.steps > missed.steps
    # the label is the moved pose's: simulated there without re-centring, the same grasp
    direct = GraspSimulator(HAND, rod, off).simulate("pen_pinch", pose[0] + r.wrist_shift, pose[1])
    assert direct.success and np.array_equal(direct.theta, r.theta) and direct.steps < r.steps
    # a move longer than max_shift_m is not made
    capped = GraspSimulator(HAND, rod, Protocol(recentre=Recentre(max_shift_m=0.001))).simulate("pen_pinch", *pose)
    assert capped.failure_reason == "missing_key_links" and not capped.wrist_shift.any()


def test_palm_up_carry_is_a_success_but_not_robust() -> None:
    """A plate lying on the upturned palm, fingers straight: gravity -z and the shake keep it
    there, gravity +z lifts it off."""
    hand = hand_with(GraspType("carry", degrees(FLAT), degrees(FLAT), ("palm",), key_links=(("palm",),)))
    plate = SimObject.from_mesh("plate", trimesh.creation.box((0.08, 0.06, 0.02)), density=500.0, friction=1.0)
    rot = np.stack([[0, 0, 1], [0, -1, 0], [1, 0, 0]], axis=1).astype(float)  # palm +x (its face) = world +z
    centre = np.array([HAND.palm_face_offset + 0.01 - 0.0005, 0.0, 0.05])  # plate 0.5 mm into the palm face
    # The plate touches the palm at one contact point (MuJoCo's convex pair): released under gravity from
    # its 0.5 mm overlap it rocks on it and never rests, so it is let go as simulate 12 did (gravity off).
    floating = Protocol(phases=Phases(release_gravity=False, release_damping=(20.0, 0.2)))
    r = GraspSimulator(hand, plate, floating).simulate("carry", -rot @ centre, matrix_to_quat(rot))
    assert r.success and r.failure_reason == "" and r.touched_links == ["palm"]
    assert not r.robust
    held = dict(zip(ROBUST_DIRECTIONS, r.held))
    assert held["+z"] is False  # the first direction tested (default order) fails: the rest are not run
    assert [d for d, h in held.items() if h is not None] == ["+z"] and r.robust_steps > 0


def test_self_collision_gate_rejects_crossed_fingers(cylinder_sim: GraspSimulator) -> None:
    """The wrap with index and middle abducted toward each other: they overlap at closure."""
    wrap = HAND.grasp_type("medium_wrap")
    crossed = HAND.couple(wrap.close.copy())
    index_abd, middle_abd = HAND.joint_names.index("index_ABD"), HAND.joint_names.index("middle_ABD")
    crossed[index_abd], crossed[middle_abd] = np.deg2rad(-15), np.deg2rad(15)
    hand = hand_with(GraspType("crossed", wrap.open, crossed, wrap.contact_links, key_links=wrap.key_links))
    # the closing moves them through each other (hand self-collision is off)
    r = GraspSimulator(hand, cylinder(), Protocol()).simulate("crossed", *wrap_pose(0.03))
    assert not r.success and r.failure_reason == "self_collision" and r.self_penetration_m > 0.005
    off = Protocol(gates=Gates(max_self_penetration_m=None))
    without_gate = GraspSimulator(hand, cylinder(), off).simulate("crossed", *wrap_pose(0.03))
    assert without_gate.failure_reason != "self_collision"


def test_penetration_gate_is_configurable(cylinder_sim: GraspSimulator) -> None:
    r = cylinder_sim.simulate("medium_wrap", *wrap_pose(0.03))
    assert r.success and r.penetration_m > 0
    strict = GraspSimulator(HAND, cylinder(), Protocol(gates=Gates(max_penetration_m=r.penetration_m / 2)))
    assert strict.simulate("medium_wrap", *wrap_pose(0.03)).failure_reason == "penetration"


@pytest.mark.parametrize("gravity", [True, False])
def test_the_release_lets_gravity_act_as_configured_and_damps_only_while_it_runs(monkeypatch, gravity) -> None:
    """phases.release_gravity: gravity acts from the weld's release on (the default), or from the hold; the
    object is damped (release_damping, here set) during the release only."""
    sim = GraspSimulator(HAND, cylinder(), Protocol(phases=Phases(release_gravity=gravity,
                                                                  release_damping=(20.0, 0.2))))
    ov = sim.gm.object_dof_adr
    seen: list[tuple[str, bool, bool, bool]] = []  # (phase, object damped, gravity on, weld on) per batch
    step = GraspSimulator._step

    def recording(self, t, n):
        seen.append((self.phase, bool(self.model.dof_damping[ov:ov + 6].any()),
                     bool(self.model.opt.gravity.any()), bool(self.data.eq_active[self.gm.fix_eq])))
        step(self, t, n)

    monkeypatch.setattr(GraspSimulator, "_step", recording)
    r = sim.simulate("medium_wrap", *wrap_pose(0.03))
    assert r.success and r.robust
    p = sim.protocol.phases
    released = [s for s in seen if s[0] in ("release", "settle")]
    batches = -(-sim.protocol.steps(p.release_s) // p.check_steps)
    assert [s[1] for s in released if s[0] == "release"] == [True] * batches
    assert not any(s[1] for s in seen if s[0] != "release")  # the hold, shake and robust re-test ran undamped
    assert all(s[2] is gravity and not s[3] for s in released)
    assert all(s[2] for s in seen if s[0] == "hold") and all(not s[2] for s in seen if s[0] == "close")
    assert not sim.model.dof_damping[ov:ov + 6].any()


def test_the_release_bounds_the_rotation_by_its_own_threshold() -> None:
    """success.settle_max_rotation_deg bounds the rotation while the object is released and settles, and
    only then: the cylinder wrap turns a little in the fingers as it settles, so a release bound below that
    turn fails it as slipped_while_closing, while the same bound on the hold alone lets it through the
    release and fails it in the hold or the shake."""
    def outcome(success: Success) -> str:
        r = GraspSimulator(HAND, cylinder(), Protocol(success=success)).simulate("medium_wrap", *wrap_pose(0.03))
        return r.failure_reason or "success"

    tiny = 1e-3  # degrees: less than any settling turn
    assert outcome(Success()) == "success"
    assert outcome(Success(settle_max_rotation_deg=tiny)) == "slipped_while_closing"
    assert outcome(Success(max_rotation_deg=tiny)) in ("fell_during_hold", "fell_during_shake")
    with pytest.raises(ValueError, match="settle_max_rotation_deg"):
        Success(settle_max_rotation_deg=0.0)


def test_closing_condim_applies_while_closing_only() -> None:
    """protocol.closing_condim: condim-3 contacts while the fingers close on the welded object, the model's
    own (contact.condim) from the release on, whatever the candidate's outcome."""
    sim = GraspSimulator(HAND, cylinder(), Protocol())
    seen: dict[str, set[int]] = {"closing": set(), "held": set()}
    step = sim._step

    def spy(t, n):
        step(t, n)
        dims = {int(c) for c in sim.data.contact.dim[:sim.data.ncon]}
        seen["closing" if sim.data.eq_active[sim.gm.fix_eq] else "held"] |= dims

    sim._step = spy
    r = sim.simulate("medium_wrap", *wrap_pose(0.03))
    assert r.success and seen["closing"] == {3} and seen["held"] == {6}
    assert (sim.model.geom_condim == 6).all()  # restored
    sim.simulate("medium_wrap", *wrap_pose(0.03, out=0.10))  # no contact: ends while closing
    assert (sim.model.geom_condim == 6).all()


KINEMATIC = Protocol()


def test_kinematic_closing_stops_each_finger_one_step_short_of_the_object() -> None:
    """The kinematic closing: the joints move without dynamics and stop before they touch; the wrap
    then presses (targets at the close pose) and holds, and a pose without contact runs no physics."""
    sim = GraspSimulator(HAND, cylinder(), KINEMATIC)
    m, d, idx = sim.model, sim.data, sim.gm.index
    theta_open, theta_close, _, _ = sim.grasp_types["medium_wrap"]
    sim.place(*wrap_pose(0.03), theta_open)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_collision(m, d)
    at_open = sim.closer.touching_links(d)  # palm and thumb base: the wrap pose holds the can against them
    touched = sim.closer.close_kinematic(m, d, theta_open, theta_close)
    fingers = {HAND.links[i].name.split("_")[0] for i in np.flatnonzero(touched)} - {"palm"}
    assert "thumb" in fingers and len(fingers) >= 3  # opposed by the thumb
    mujoco.mj_collision(m, d)
    assert np.array_equal(sim.closer.touching_links(d), at_open)  # every moving link stopped short of the object
    theta = idx.theta(d)
    assert HAND.within_limits(theta) and np.array_equal(theta, HAND.couple(theta))
    blocked = np.abs(theta - theta_close)[idx.actuator_joint] > KINEMATIC.phases.kinematic_step_rad
    assert blocked.sum() >= 3  # the fingers on the cylinder did not reach the close pose
    r = sim.simulate("medium_wrap", *wrap_pose(0.03))
    assert r.success and r.robust and r.penetration_m < 0.002
    far = sim.simulate("medium_wrap", *wrap_pose(0.03, out=0.10))
    assert far.failure_reason == "no_contact" and far.steps == 0


def test_kinematic_recentring_refines_the_move_without_dynamics() -> None:
    """A pen pinch 5 mm beside a thin rod, the index short of it: the re-run's wrist move is refined by
    kinematic closings until both distal links reach the rod, and the one re-run holds there."""
    rod = SimObject.from_mesh("rod", trimesh.creation.cylinder(radius=0.008, height=0.12, sections=24),
                              density=500.0, friction=1.0)
    rot = approach_frames(np.array([[1.0, 0.0, 0.0]]), np.deg2rad([90.0]))
    wrist = wrist_positions(np.array([[0.008, 0.005, 0.0]]), rot, np.zeros(1), HAND.grasp_centre_of("pen_pinch"))
    pose = (wrist[0, 0, 0], matrix_to_quat(rot[0, 0]))
    one_rerun = dataclasses.replace(KINEMATIC, recentre=Recentre(trials=1))
    sim = GraspSimulator(HAND, rod, one_rerun)
    r = sim.simulate("pen_pinch", *pose)
    assert r.success and {"thumb_distal", "index_distal"} <= set(r.touched_links)
    assert 0.001 < np.linalg.norm(r.wrist_shift) <= one_rerun.recentre.max_shift_m
    m, d = sim.model, sim.data
    theta_open, theta_close, _, _ = sim.grasp_types["pen_pinch"]
    sim.place(pose[0] + r.wrist_shift, pose[1], theta_open)
    touched = {HAND.links[i].name for i in np.flatnonzero(sim.closer.close_kinematic(m, d, theta_open, theta_close))}
    assert {"thumb_distal", "index_distal"} <= touched  # the kinematic closing at the labelled pose reaches both
    ungated = Recentre(trials=1, kinematic_trials=0, kinematic_gate=False)
    unrefined = GraspSimulator(HAND, rod, dataclasses.replace(KINEMATIC, recentre=ungated)).simulate("pen_pinch", *pose)
    assert np.linalg.norm(r.wrist_shift - unrefined.wrist_shift) > 0.001  # the refinement moved it on
    # unrefined, the kinematic closing at the first move still misses the index; pressed there, the pinch
    # holds all the same (one of the rare re-runs the gate gives up: bench figures in docs/simulate.md).
    # Gated, that re-run is not made and the candidate keeps its first run's outcome, at fewer steps.
    assert unrefined.success and unrefined.wrist_shift.any()
    gated = GraspSimulator(HAND, rod, dataclasses.replace(KINEMATIC, recentre=Recentre(trials=1, kinematic_trials=0)))
    skipped = gated.simulate("pen_pinch", *pose)
    assert skipped.failure_reason == "missing_key_links" and not skipped.wrist_shift.any()
    assert skipped.steps < unrefined.steps
    missed = GraspSimulator(HAND, rod, dataclasses.replace(KINEMATIC, recentre=Recentre(trials=0))).simulate(
        "pen_pinch", *pose)
    assert missed.failure_reason == "missing_key_links" and not missed.wrist_shift.any()


def test_shake_acceleration_moves_a_body_at_rest_through_the_trajectory() -> None:
    """The rigid wrist's shake: semi-implicit Euler on the acceleration reproduces the pulse train."""
    p = Protocol()
    path, accel = p.shake_trajectory(), p.shake_acceleration()
    dt = p.physics.timestep
    assert accel.shape == path.shape
    x, v, xs = np.zeros(3), np.zeros(3), []
    for a in accel:  # MuJoCo's update: velocity first, then position with the new velocity
        v = v + a * dt
        x = x + v * dt
        xs.append(x)
    assert np.allclose(xs, path, atol=1e-12)
    assert np.abs(accel).max() < 83.2 * p.shake.amplitude_m * p.shake.frequency_hz**2 * 1.01


def test_the_palm_is_rigid_on_the_mocap_body() -> None:
    """The palm is the mocap body's child: no dofs of its own and no wrist weld, placed at the wrist pose."""
    sim = GraspSimulator(HAND, cylinder(), Protocol())
    pos, quat = wrap_pose(0.03)
    sim.place(pos, quat, HAND.couple(HAND.grasp_type("medium_wrap").open))
    mujoco.mj_kinematics(sim.model, sim.data)
    palm = sim.gm.index.palm_body_id
    assert np.allclose(sim.data.xpos[palm], pos) and np.allclose(sim.data.xquat[palm], quat)
    assert sim.model.nv == len(HAND.joints) + 6  # the hand's joints and the object's free joint
    assert mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_EQUALITY, "wrist_weld") == -1


def test_a_key_link_group_on_fingers_that_touched_nothing_is_not_pressed() -> None:
    """``gates.kinematic_key_links`` (off by default): a finger that touched nothing in the kinematic closing
    rests at the close pose, so its key links rarely touch in the press; the candidate ends
    ``missing_key_links`` at 0 steps, as the pressed run ends after its press."""
    closer = GraspSimulator(HAND, cylinder(), Protocol()).closer
    link = {lk.name: i for i, lk in enumerate(HAND.links)}
    touched = np.zeros(len(HAND.links), dtype=bool)
    touched[link["thumb_distal"]] = True
    assert not closer.can_touch(touched, [{link["thumb_distal"]}, {link["index_distal"]}])
    touched[link["index_proximal"]] = True  # the index touched: its distal link may reach in the press
    assert closer.can_touch(touched, [{link["thumb_distal"]}, {link["index_distal"]}])
    rod = SimObject.from_mesh("rod", trimesh.creation.cylinder(radius=0.008, height=0.12, sections=24),
                              density=500.0, friction=1.0)
    rot = approach_frames(np.array([[1.0, 0.0, 0.0]]), np.deg2rad([90.0]))
    wrist = wrist_positions(np.array([[0.008, 0.005, 0.0]]), rot, np.zeros(1), HAND.grasp_centre_of("pen_pinch"))
    pose = (wrist[0, 0, 0], matrix_to_quat(rot[0, 0]))
    no_rerun = dataclasses.replace(Protocol(), recentre=Recentre(trials=0))
    gated = GraspSimulator(HAND, rod, dataclasses.replace(
        no_rerun, gates=Gates(kinematic_key_links=True))).simulate("pen_pinch", *pose)
    pressed = GraspSimulator(HAND, rod, no_rerun).simulate("pen_pinch", *pose)
    assert gated.failure_reason == pressed.failure_reason == "missing_key_links"
    assert gated.steps == 0 < pressed.steps
    assert "index_distal" not in gated.touched_links + pressed.touched_links

"""Grasp execution in a whole scene (the evaluation protocol, paper §VI-B; docs/evaluate.md).

``SceneExecutor`` holds one MuJoCo model of a settled scene: the table as a body of its own, every
object free, and the hand attached as ``execution.wrist`` says: ``rigid`` (default), as simulate attaches
it (``graspforge.sim.model.WRIST``: the palm is the mocap body's child, where the mocap puts it), the
table then on a vertical slide joint; ``weld``, the palm on a free joint welded to a mocap target, so the
table and the objects stop it. ``attempt`` runs one grasp from a fresh copy of the scene:

1. the open hand (its type's open pose) at a pre-grasp pose backed off ``pregrasp_m`` along the
   approach (palm +x); the mocap target then moves to the wrist pose along a minimum-jerk profile,
   one target per physics step, over ``approach_s``. Nothing stops a rigid hand: one penetrating the
   table or an object deeper than ``max_approach_penetration_m`` fails the attempt (``approach``);
2. the fingers close with simulate's closing control (``graspforge.sim.run.FingerCloser``,
   ``execution.closing``): kinematic, each finger stops one step short of any object or the table,
   then presses; ramp, the targets ramp and any object's contact blocks a finger. With a predicted
   ``theta`` the fingers close toward it, then press toward the type's close pose;
3. the hand rises ``lift_m`` along a minimum-jerk profile over ``lift_s`` and holds: the welded palm follows its
   rising mocap target; the rigid hand's lift runs in the hand's frame, as simulate's shake does: the hand stays
   still, the table moves down the profile (position and velocity set every step) and gravity is the world's minus
   the hand's acceleration, exact for a translation (a mocap body has no velocity, so friction would not carry an
   object with a hand the mocap moves). Success = the target object's centre of mass at least ``success_height_m``
   above its start (relative to the table) within ``lift_steps`` steps of the lift; a failed lift is ``slipped``
   when the hand still touches the object at the window's end, else ``dropped``.

At closure the hand–scene interpenetration volume (``interpenetration_cm3``) is measured on a voxel
grid; during the approach and the lift the hand's and the object's peak accelerations are recorded.
World frame: metres, z up, table top at z = 0; quaternions (w, x, y, z).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

from graspforge.core.transforms import quat_to_matrix
from graspforge.hand import HandIndex, HandSpec
from graspforge.sim.builder import ModelBuilder, SimObject
from graspforge.sim.model import scale_actuators
from graspforge.sim.overlap import VoxelOverlap
from graspforge.sim.protocol import Protocol, knob
from graspforge.sim.run import UNSTABLE_WARNINGS, FingerCloser

#: Colour of the grasped object in ``SceneExecutor.picture`` (the others keep the builder's).
TARGET_RGBA = (0.95, 0.55, 0.1, 1.0)
#: Why an attempt failed ("" is a success): the approaching rigid hand penetrated the table or an object; no
#: hand–object contact at closure; short of the success height at the end of the lift window and out of the
#: hand (dropped) or still in it (slipped: it slid down in the hand as the hand rose); NaN or MuJoCo's
#: instability warnings.
ATTEMPT_FAILURES = ("approach", "no_contact", "dropped", "slipped", "unstable_physics")


#: Peak of the minimum-jerk profile's second derivative: a move of L metres over T seconds peaks at
#: ``MIN_JERK_PEAK * L / T**2`` m/s^2 (at a quarter and three quarters of the way).
MIN_JERK_PEAK = 10.0 / math.sqrt(3.0)


def min_jerk(n: int) -> np.ndarray:
    """(n,) float64 in (0, 1]: the minimum-jerk profile s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 at
    tau = k / n, k = 1 .. n: zero velocity and acceleration at both ends (the target of step k)."""
    tau = np.arange(1, n + 1, dtype=float) / n
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


@dataclass
class Execution:
    """Constants of one grasp attempt in a scene (the closing's timing is ``Protocol.phases``')."""

    pregrasp_m: float = knob(0.05, "The open hand starts this far back along the approach from the wrist pose (m).")
    approach_s: float = knob(0.4, "Time the hand takes from the pre-grasp pose to the wrist pose (s), "
                                  "along a minimum-jerk profile.")
    lift_m: float = knob(0.22, "The hand's mocap target rises this much after closing (m), 2 cm over the "
                               "success height.")
    lift_s: float = knob(1.5, "Time the target takes to rise (s), along a minimum-jerk profile; then it holds.")
    lift_steps: int = knob(1000, "Success must come within this many simulation steps of the lift's start.")
    success_height_m: float = knob(0.20, "Success: the object's centre of mass this far above its start (m).")
    max_acceleration_m_s2: float = knob(2.0,
        "Bound on the hand target's acceleration: approach and lift must be slow enough for it "
        "(a minimum-jerk move of L m over T s peaks at 5.77 L / T^2 m/s^2).")
    wrist: Literal["weld", "rigid"] = knob("rigid",
        "How the palm follows the hand's mocap target: rigid, simulate's attachment (graspforge.sim.model.WRIST), "
        "the palm where the target puts it: a penetrating approach fails the attempt, the lift runs in the hand's "
        "frame; weld, a free palm welded to it (4 ms), which the table and the objects stop and push.")
    max_approach_penetration_m: float = knob(0.002,
        "The rigid hand may penetrate the table or an object this deep during the approach (m), as simulate's "
        "penetration gate allows; deeper fails the attempt (approach).")
    voxel_m: float = knob(0.005, "Pitch of the voxel grid the interpenetration volume is counted on (m).")
    closing: Literal["ramp", "kinematic"] = knob("kinematic",
        "How the fingers close on the free object: kinematic, simulate's labelling closing "
        "(each finger stops one step short of any object or the table, then the press); ramp, the "
        "targets ramp over protocol.phases.close_ramp_s and the objects' contacts stop the fingers.")

    def __post_init__(self) -> None:
        if min(self.approach_s, self.lift_s, self.lift_m, self.success_height_m, self.voxel_m) <= 0:
            raise ValueError("execution: approach_s, lift_s, lift_m, success_height_m and voxel_m must be > 0")
        if self.pregrasp_m < 0 or self.lift_steps < 1 or self.max_approach_penetration_m < 0:
            raise ValueError("execution: pregrasp_m >= 0, max_approach_penetration_m >= 0 and lift_steps >= 1 "
                             "required")
        for name, length, seconds in (("approach", self.pregrasp_m, self.approach_s),
                                      ("lift", self.lift_m, self.lift_s)):
            peak = MIN_JERK_PEAK * length / seconds**2
            if peak > self.max_acceleration_m_s2:
                raise ValueError(f"execution: the {name} peaks at {peak:.2f} m/s^2, over max_acceleration_m_s2 "
                                 f"{self.max_acceleration_m_s2:g}: lengthen its time")


@dataclass(frozen=True)
class PlacedObject:
    """A scene object: its physics, and its pose (object frame -> world: ``position`` (3,) m, ``quat`` (4,))."""

    sim: SimObject
    position: np.ndarray
    quat: np.ndarray


@dataclass
class AttemptResult:
    """The outcome of one attempt.

    ``lifted_m``: the largest rise of the target's centre of mass above the table during the lift window;
    ``approach_error_m``: with the weld, the distance of the palm from the wrist pose when the approach
    ended (the hand was stopped by the table or an object when large); with the rigid wrist, the
    deepest penetration of the hand into the table or an object during the approach (past
    ``max_approach_penetration_m`` the approach stops there and the attempt fails ``approach``);
    ``moved_approach_m`` / ``moved_closure_m``:
    how far the target's centre of mass is from its settled position when the approach ended / the
    fingers closed (the grasp's pose was computed for the settled pose); ``contacts_object`` (C, 3)
    m: hand–target contact points at closure in the target's object frame;
    ``interpenetration_cm3``: hand–scene overlap at closure; ``steps``: mj_step calls;
    ``peak_hand_acc_m_s2`` / ``peak_object_acc_m_s2``: the largest linear acceleration of the palm
    during the approach and the lift, and of the target object during the lift (m/s^2, world frame,
    each the mean over a window of ``phases.check_steps`` steps).
    """

    success: bool
    failure_reason: str
    lifted_m: float
    approach_error_m: float
    moved_approach_m: float
    moved_closure_m: float
    n_contacts: int
    contacts_object: np.ndarray
    interpenetration_cm3: float
    steps: int
    peak_hand_acc_m_s2: float = 0.0
    peak_object_acc_m_s2: float = 0.0


class _Unstable(Exception):
    """The physics became invalid during an attempt."""


class SceneExecutor:
    """One scene in MuJoCo (table body, free objects, the hand); ``attempt`` restores the scene first."""

    def __init__(self, hand: HandSpec, objects: Sequence[PlacedObject], table_size_m: Sequence[float],
                 protocol: Protocol, execution: Execution, *, welds: bool = False) -> None:
        """``welds``: give each object a weld to the world where it settled, off unless an attempt
        holds its target in place (``attempt(..., hold_target=True)``)."""
        self.hand, self.protocol, self.execution = hand, protocol, execution
        builder = ModelBuilder("evaluate_scene", physics=protocol.physics, gravity=protocol.gravity,
                               contact=protocol.contact)
        builder.spec.option.noslip_iterations = protocol.noslip_iterations
        self.table_size = np.asarray(table_size_m, dtype=float)
        self._rigid = execution.wrist == "rigid"
        table = builder.add_table(size=self.table_size, top_z=0.0, slide=self._rigid)
        names = [builder.add_object(o.sim, name=f"obj{k}", pos=o.position, quat=o.quat,
                                    friction=protocol.object_friction, weld=f"obj{k}_fix" if welds else None)
                 for k, o in enumerate(objects)]
        builder.add_hand(hand, self_collision=protocol.hand_self_collision, wrist=execution.wrist)
        self.model = m = builder.compile()
        scale_actuators(hand, m, protocol)
        self.data = mujoco.MjData(m)
        self.index = HandIndex.from_model(hand, m)
        self.object_bodies = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in names], dtype=int)
        self.object_geoms = [np.flatnonzero(m.geom_bodyid == b) for b in self.object_bodies]
        self._welds = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"{n}_fix") for n in names]
                               if welds else [], dtype=int)
        self._overlap = VoxelOverlap(m, np.flatnonzero(self.index.geom_link >= 0), self.object_bodies,
                                     [o.sim.parts for o in objects], self.table_size, execution.voxel_m)
        object_geoms = np.concatenate([[], *self.object_geoms]).astype(int)
        self.closer = FingerCloser(hand, m, self.index, protocol.phases, object_geoms)
        # the kinematic closing stops a finger at the table too (the ramp's fingers are stopped by its contacts)
        scene_geoms = np.flatnonzero(self.index.geom_link < 0)
        self._scene_closer = FingerCloser(hand, m, self.index, protocol.phases, scene_geoms)
        self._types = {g.name: (hand.couple(g.open), hand.couple(g.close)) for g in hand.grasp_types}
        self._scene_geoms = self.index.geom_link < 0  # (ngeom,) bool: the table's and the objects' geoms
        self._gravity = np.asarray(protocol.gravity, dtype=float)
        if self._rigid:
            slide = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{table}_slide")
            self._table_qpos, self._table_dof = int(m.jnt_qposadr[slide]), int(m.jnt_dofadr[slide])
        else:  # the welded palm's free joint: its linear velocity (qvel) for the peak accelerations
            self._palm_dof = int(m.jnt_dofadr[m.body_jntadr[self.index.palm_body_id]])
        # linear velocity addresses (qvel) of every object's free joint, for the peak accelerations
        self._object_dof = {int(b): int(m.jnt_dofadr[m.body_jntadr[b]]) for b in self.object_bodies}
        self._object_dofs = np.concatenate([np.arange(a, a + 6) for a in self._object_dof.values()])
        self._object_damping = m.dof_damping[self._object_dofs].copy()  # as built: what ``_let_go`` restores
        self._peaks = np.zeros(2)
        self.steps = 0

    # --- one attempt ---------------------------------------------------------------------------

    def attempt(self, target: int, grasp_type: str, wrist_pos: np.ndarray, wrist_quat: np.ndarray, *,
                theta: np.ndarray | None = None, until_closure: bool = False,
                hold_target: bool | Literal["release"] = False) -> AttemptResult:
        """Execute one grasp on object ``target`` (index into the scene's objects); wrist pose in the
        world frame (``wrist_pos`` (3,) m, ``wrist_quat`` (4,) wxyz, palm +x = approach);
        ``theta`` (J,) rad: the fingers close toward these joint angles, then press toward the type's
        close pose (None: they close toward the close pose); ``until_closure``: stop once the fingers
        have closed (the state ``picture`` shows); ``hold_target`` (an executor with ``welds``): the
        target is welded where it settled through the approach and the closing, as simulate holds its
        object, and released for the lift (``"release"``: let go as simulate lets it go, ``_let_go``)."""
        m, d, ex, idx = self.model, self.data, self.execution, self.index
        theta_open, theta_close = self._types[grasp_type]
        wrist_pos = np.asarray(wrist_pos, dtype=float)
        wrist_quat = np.asarray(wrist_quat, dtype=float) / np.linalg.norm(wrist_quat)
        approach = quat_to_matrix(wrist_quat)[:, 0]
        mujoco.mj_resetData(m, d)
        m.opt.gravity[:] = self._gravity
        if len(self._welds):
            d.eq_active[self._welds] = 0
            d.eq_active[self._welds[target]] = int(bool(hold_target))
        elif hold_target:
            raise ValueError("hold_target needs an executor built with welds=True")
        pregrasp = wrist_pos - ex.pregrasp_m * approach
        idx.set_hand(m, d, pregrasp, wrist_quat, theta_open)
        mujoco.mj_forward(m, d)
        self.steps = 0
        self._peaks = np.zeros(2)
        body = self.object_bodies[target]
        start = d.xpos[body].copy()
        out = AttemptResult(False, "unstable_physics", 0.0, 0.0, 0.0, 0.0, 0, np.zeros((0, 3)), 0.0, 0)
        try:
            out.approach_error_m = self._approach(pregrasp, wrist_pos)
            out.moved_approach_m = out.moved_closure_m = float(np.linalg.norm(d.xpos[body] - start))
            if self._rigid and out.approach_error_m > ex.max_approach_penetration_m:
                out.failure_reason = "approach"
                return self._finish(out)
            self._close(theta_open, theta_close, None if theta is None else np.asarray(theta, dtype=float))
            out.moved_closure_m = float(np.linalg.norm(d.xpos[body] - start))
            if hold_target:
                self._let_go(target, simulated=hold_target == "release")
            contacts = self._target_contacts(target)
            out.n_contacts = len(contacts)
            rot, pos = d.xmat[body].reshape(3, 3), d.xpos[body]
            out.contacts_object = (contacts - pos) @ rot
            out.interpenetration_cm3 = self.interpenetration_cm3()
            if until_closure:
                out.failure_reason = "not_lifted"
            elif not len(contacts):
                out.failure_reason = "no_contact"
            else:
                out.lifted_m = (self._lift_rigid if self._rigid else self._lift)(body, float(start[2]))
                out.success = out.lifted_m >= ex.success_height_m
                held = len(self._target_contacts(target)) > 0
                out.failure_reason = "" if out.success else "slipped" if held else "dropped"
        except _Unstable:
            out.success, out.failure_reason = False, "unstable_physics"
        finally:  # the objects' damping as built (``_let_go`` damps one for a while)
            m.opt.gravity[:], m.dof_damping[self._object_dofs] = self._gravity, self._object_damping
        return self._finish(out)

    def _let_go(self, target: int, simulated: bool) -> None:
        """Release the held ``target``'s weld; ``simulated``: as simulate releases (``phases.release_gravity``,
        ``release_damping``) for ``release_s``, then free until ``settle_max_s``."""
        m, d, ph, steps = self.model, self.data, self.protocol.phases, self.protocol.steps
        d.eq_active[self._welds[target]] = 0
        if simulated:
            adr = self._object_dof[int(self.object_bodies[target])]  # its free joint's 6 dofs
            m.opt.gravity[:] = self._gravity * ph.release_gravity
            m.dof_damping[adr:adr + 6] = np.repeat(ph.release_damping, 3)
            self._step(steps(ph.release_s))
            m.dof_damping[self._object_dofs] = self._object_damping
            self._step(steps(ph.settle_max_s) - steps(ph.release_s))
            m.opt.gravity[:] = self._gravity

    def _finish(self, out: AttemptResult) -> AttemptResult:
        """``out`` with the attempt's step count and peak accelerations."""
        out.steps = self.steps
        out.peak_hand_acc_m_s2, out.peak_object_acc_m_s2 = (float(v) for v in self._peaks)
        return out

    def _close(self, theta_open: np.ndarray, theta_close: np.ndarray, theta: np.ndarray | None) -> None:
        """The fingers close from ``theta_open`` with ``execution.closing``, toward ``theta_close`` ((J,) rad),
        or toward a predicted ``theta`` and then press toward ``theta_close``."""
        m, d, idx = self.model, self.data, self.index
        ph, steps = self.protocol.phases, self.protocol.steps
        goal = theta_close if theta is None else theta
        if self.execution.closing == "kinematic":  # the loose object does not move while the fingers close to it
            self._scene_closer.close_kinematic(m, d, theta_open, goal)
            d.qvel[idx.dof_adr] = 0.0
            self.closer.press(d, theta_close, steps(ph.close_settle_min_s), steps(ph.close_settle_s), self._step)
            return
        self.closer.close(d, theta_open, goal, steps(ph.close_ramp_s), steps(ph.close_settle_s), self._step)
        if theta is not None:
            self.closer.press(d, theta_close, steps(ph.close_settle_min_s), steps(ph.close_settle_s), self._step)

    def picture(self, target: int, grasp_type: str, wrist_pos: np.ndarray, wrist_quat: np.ndarray, *,
                theta: np.ndarray | None = None, size: tuple[int, int] = (480, 360)) -> np.ndarray:
        """(H, W, 3) uint8: the scene rendered at the grasp's closure (``attempt``'s arguments), looking at
        the target object, drawn in ``TARGET_RGBA`` (``size`` (width, height) px; MuJoCo's offscreen renderer)."""
        self.attempt(target, grasp_type, wrist_pos, wrist_quat, theta=theta, until_closure=True)
        camera = mujoco.MjvCamera()
        camera.lookat[:] = self.data.xpos[self.object_bodies[target]]
        camera.distance, camera.azimuth, camera.elevation = 0.55, 135.0, -35.0
        geoms = self.object_geoms[target]
        rgba = self.model.geom_rgba[geoms].copy()
        self.model.geom_rgba[geoms] = TARGET_RGBA
        renderer = mujoco.Renderer(self.model, height=size[1], width=size[0])
        try:
            renderer.update_scene(self.data, camera)
            return renderer.render().copy()
        finally:
            renderer.close()
            self.model.geom_rgba[geoms] = rgba

    def _step(self, n: int) -> None:
        self.steps += n
        mujoco.mj_step(self.model, self.data, nstep=n)
        self._check()

    def _check(self) -> None:
        if self.data.warning.number[UNSTABLE_WARNINGS].any() or not math.isfinite(self.data.qpos.sum()):
            raise _Unstable

    def _approach(self, start: np.ndarray, end: np.ndarray) -> float:
        """The approach from ``start`` to ``end`` (world, m) over ``approach_s``; its error (m): the welded
        palm's distance from ``end`` when it ended, or the rigid hand's deepest penetration (``_approach_rigid``)."""
        n = self.protocol.steps(self.execution.approach_s)
        if self._rigid:
            return self._approach_rigid(start, end, n)
        self._move(start, end, n, body=None)
        return float(np.linalg.norm(self.data.xpos[self.index.palm_body_id] - end))

    def _approach_rigid(self, start: np.ndarray, end: np.ndarray, n: int) -> float:
        """Move the mocap (a rigid hand) from ``start`` to ``end`` (world, m) along ``min_jerk(n)``, one
        target per physics step; returns the deepest penetration (m) of the hand into the table or an
        object, stopping at the first step past ``max_approach_penetration_m``. Updates the hand's peak
        acceleration."""
        m, d, k, dt = self.model, self.data, self.protocol.phases.check_steps, self.model.opt.timestep
        mocap, bound = d.mocap_pos[self.index.mocap_id], self.execution.max_approach_penetration_m
        path = start + min_jerk(n)[:, None] * (end - start)
        velocity = np.diff(np.vstack([start, path]), axis=0) / dt  # (n, 3) the hand's over each step
        deepest, before, last = 0.0, np.zeros(3), -1
        for i in range(n):
            mocap[:] = path[i]
            mujoco.mj_step(m, d)
            self.steps += 1
            dist = self.index.contacts_with(d, self._scene_geoms)[1]  # the contacts of the state just stepped
            deepest = max(deepest, -float(dist.min())) if len(dist) else deepest
            if i % k == k - 1 or i == n - 1 or deepest > bound:
                self._check()
                self._peaks[0] = max(self._peaks[0], math.dist(velocity[i], before) / ((i - last) * dt))
                before, last = velocity[i], i
            if deepest > bound:
                break
        return deepest

    def _lift_rigid(self, body: int, z0: float) -> float:
        """Raise a rigid hand ``lift_m`` along ``min_jerk`` over ``lift_s``, then hold, in the hand's frame: the
        table moves down the profile (its slide joint's position and velocity set before every step) and
        gravity is the world's minus the hand's acceleration (the second difference of the profile), so
        everything not held by the hand falls with the table. Stops at ``lift_steps`` steps or once ``body``
        (an object's body id) rose ``success_height_m`` above ``z0`` relative to the table; returns its
        largest rise (m), checked every ``phases.check_steps``. Updates the peak accelerations (world frame)."""
        m, d, ex, k = self.model, self.data, self.execution, self.protocol.phases.check_steps
        n, dt = self.protocol.steps(ex.lift_s), m.opt.timestep
        # (lift_steps + 2,) the hand's height over its start (m) before step i at [i + 1], [0] one step earlier
        rise = np.r_[0.0, 0.0, ex.lift_m * min_jerk(n), np.full(max(ex.lift_steps - n, 0), ex.lift_m)]
        q, v, od = self._table_qpos, self._table_dof, self._object_dof[body]
        gravity = m.opt.gravity
        hand_before, object_before = 0.0, d.qvel[od:od + 3].copy()
        best, last = 0.0, -1
        for i in range(ex.lift_steps):
            h, h_next = rise[i + 1], rise[i + 2]
            hand_v = (h_next - h) / dt  # the hand's velocity (m/s, up) over this step
            d.qpos[q], d.qvel[v] = -h, -hand_v
            gravity[:] = self._gravity
            gravity[2] -= (h_next - 2.0 * h + rise[i]) / dt**2
            mujoco.mj_step(m, d)
            self.steps += 1
            if i % k == k - 1 or i == ex.lift_steps - 1:
                self._check()
                window = (i - last) * dt
                obj_v = d.qvel[od:od + 3] + (0.0, 0.0, hand_v)  # the object's velocity in the world
                self._peaks[0] = max(self._peaks[0], abs(hand_v - hand_before) / window)
                self._peaks[1] = max(self._peaks[1], math.dist(obj_v, object_before) / window)
                hand_before, object_before, last = hand_v, obj_v, i
                best = max(best, float(d.xpos[body, 2] - d.qpos[q]) - z0)
                if best >= ex.success_height_m:
                    break
        return best

    def _move(self, start: np.ndarray, end: np.ndarray, n: int, *, body: int | None = None, z0: float = 0.0,
              done: float | None = None) -> float:
        """Move the mocap target from ``start`` to ``end`` (world, m) along ``min_jerk(n)``, one target per
        physics step. Without ``done`` that is all; with it (the lift) the target then holds until
        ``lift_steps`` steps have run, or until ``body`` (an object's body id) rose ``done`` m above ``z0``.
        Updates the peak accelerations (the object's only with ``body``); returns the largest rise (m) of
        ``body`` above ``z0``, checked every ``phases.check_steps`` (0 without ``body``)."""
        m, d, k = self.model, self.data, self.protocol.phases.check_steps
        mocap = d.mocap_pos[self.index.mocap_id]
        path = start + min_jerk(n)[:, None] * (end - start)
        total = n if done is None else self.execution.lift_steps
        dofs = [self._palm_dof] + ([] if body is None else [self._object_dof[body]])
        before = [d.qvel[a:a + 3].copy() for a in dofs]
        dt, best, last = m.opt.timestep, 0.0, -1
        for i in range(total):
            mocap[:] = path[min(i, n - 1)]
            mujoco.mj_step(m, d)
            self.steps += 1
            if i % k == k - 1 or i == total - 1:
                self._check()
                for j, a in enumerate(dofs):  # the mean acceleration over the window: contact chatter averages out
                    v = d.qvel[a:a + 3]
                    self._peaks[j] = max(self._peaks[j], math.dist(v, before[j]) / ((i - last) * dt))
                    before[j][:] = v
                last = i
                if body is not None:
                    best = max(best, float(d.xpos[body, 2]) - z0)
                    if done is not None and best >= done:
                        break
        return best

    def _lift(self, body: int, z0: float) -> float:
        """Raise the mocap target ``lift_m``; ``body``'s largest rise (m) above ``z0`` until success or lift_steps."""
        ex = self.execution
        start = self.data.mocap_pos[self.index.mocap_id].copy()
        return self._move(start, start + np.array([0.0, 0.0, ex.lift_m]), self.protocol.steps(ex.lift_s),
                          body=body, z0=z0, done=ex.success_height_m)

    def _target_contacts(self, target: int) -> np.ndarray:
        """(C, 3) m world: positions of the hand–``target`` contacts that penetrate (distance < 0)."""
        d = self.data
        ncon = d.ncon
        if ncon == 0:
            return np.zeros((0, 3))
        g1, g2 = d.contact.geom1[:ncon], d.contact.geom2[:ncon]
        geoms, link = self.object_geoms[target], self.index.geom_link
        mask = ((np.isin(g1, geoms) & (link[g2] >= 0)) | (np.isin(g2, geoms) & (link[g1] >= 0)))
        mask &= d.contact.dist[:ncon] < 0
        return d.contact.pos[:ncon][mask].copy()

    def interpenetration_cm3(self) -> float:
        """Hand–scene overlap volume (cm^3) in the current state (``VoxelOverlap``, ``voxel_m`` pitch)."""
        return self._overlap.volume_cm3(self.data)

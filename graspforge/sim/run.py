"""The grasp protocol on one hand + object model, one method per phase (paper §IV-A): the kinematic
closing, the press and the gates, the release, the settle, the hold, the shake; then two re-tests of a
success: the protocol from a perturbed wrist pose (reproducibility), gravity along +-x, +-y, +-z (robustness).

``GraspSimulator.simulate`` runs one candidate. The hot loop is MuJoCo's: ``mj_step`` runs
``phases.check_steps`` steps in C between cheap numpy checks (early exits, NaN and MuJoCo
instability warnings). Each candidate starts from ``mj_resetData``, so results do not depend
on the order candidates are simulated in.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from typing import Literal

import mujoco
import numpy as np

from graspforge.core.console import log
from graspforge.core.transforms import quat_multiply
from graspforge.hand import HandSpec
from graspforge.sim.builder import SimObject
from graspforge.sim.closer import FingerCloser
from graspforge.sim.model import WRIST, GraspModel
from graspforge.sim.motion import UNSTABLE_WARNINGS, ObjectMotion, Pose, UnstablePhysics
from graspforge.sim.protocol import ROBUST_DIRECTIONS, Protocol
from graspforge.sim.result import FAILURE_REASONS, GATE_REASONS, GraspResult, SimulatedType, Trace
from graspforge.sim.schedule import Schedule

__all__ = ["FAILURE_REASONS", "GATE_REASONS", "UNSTABLE_WARNINGS", "FingerCloser", "GraspResult", "GraspSimulator",
           "SimulatedType", "Trace", "perturbations"]

#: What MuJoCo's integration state is saved and restored as (the closure and settled states).
STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _log_mujoco_warning(message: str) -> None:
    """MuJoCo's warnings go to the log (debug, ``-v``), not to stderr and a MUJOCO_LOG.TXT in the
    working directory: an unstable candidate is already recorded as ``unstable_physics``."""
    log.debug("mujoco: %s", message)


mujoco.set_mju_user_warning(_log_mujoco_warning)


#: A phase method: it runs its phase on the candidate traced in ``Trace``; returns the failure reason ("" to go on).
Phase = Callable[[Trace, SimulatedType], str]
#: ``GraspSimulator.motion_hook(phase, displacement_m, rotation_rad, scale)``: the object's motion at every check.
MotionHook = Callable[[str, float, float, float], None]


class GraspSimulator:
    """Runs the protocol for any number of candidates of one object (one MjData, reset per candidate)."""

    #: The protocol's phases in order, each a method of this name: the kinematic closing (no steps), the
    #: press and the gates (the object welded), the release and the settle (gravity per
    #: ``phases.release_gravity``), the hold, the shake (a candidate's run), then the robust re-test of a
    #: success. ``phase`` names the one running.
    PHASES = ("kinematic", "close", "release", "settle", "hold", "shake", "robust")

    def __init__(self, hand: HandSpec, obj: SimObject, protocol: Protocol, *,
                 wrist: Literal["rigid", "weld"] = WRIST) -> None:
        """``wrist``: how the palm is attached (``graspforge.sim.model.WRIST``, as evaluate attaches it)."""
        self.hand, self.protocol = hand, protocol
        self.gm = GraspModel.build(hand, obj, protocol, wrist=wrist)
        self.model = self.gm.model
        self.data = mujoco.MjData(self.model)
        #: The protocol's step counts and thresholds, compiled once.
        self.schedule = s = Schedule.of(protocol)
        self.grasp_types = {g.name: SimulatedType.of(hand, g, protocol.gates.key_links) for g in hand.grasp_types}
        self.closer = FingerCloser(hand, self.model, self.gm.index, protocol.phases, self.gm.object_geoms)
        self.motion = ObjectMotion(self.gm, self.data, s.rest_speed_m_s, s.rest_angular_speed_rad_s)
        #: The protocol phase running now (or run last), one of ``PHASES``: nothing branches on it.
        self.phase = ""
        #: Called at every success check when set (``MotionHook``): what benchmarks record motion with.
        self.motion_hook: MotionHook | None = None
        self._run_phases: list[tuple[str, Phase]] = [(name, getattr(self, name)) for name in self.PHASES[:-1]]
        self._closure = np.empty(mujoco.mj_stateSize(self.model, STATE))  # the closure, then the settled state
        self._self_pairs = _self_collision_pairs(hand, self.model, self.gm.index.geom_link)
        self._group_geoms: dict[frozenset[int], list[int]] = {}  # a key-link group's hand geoms (_key_link_move)
        self._object_geoms = self.gm.object_geoms.tolist()
        self._shake_accel = protocol.shake_acceleration()
        names = list(ROBUST_DIRECTIONS)
        self._robust_gravity = [(names.index(k), protocol.robust.gravity_m_s2 * np.array(ROBUST_DIRECTIONS[k]))
                                for k in protocol.robust.order]
        ov = self.gm.object_dof_adr
        self._object_dofs = slice(ov, ov + 6)
        self._undamped = self.model.dof_damping[self._object_dofs].copy()
        self._release_damping = np.repeat(protocol.phases.release_damping, 3)
        self._condim = self.model.geom_condim.copy()

    # --- one candidate -------------------------------------------------------------------------

    def simulate(self, grasp_type: str, wrist_pos: np.ndarray, wrist_quat: np.ndarray) -> GraspResult:
        """Run every phase for one candidate (wrist pose in the object frame: ``wrist_pos`` (3,) m,
        ``wrist_quat`` (4,) unit wxyz), re-centred, re-run and re-tested as the protocol says. Unstable
        physics is a failure row."""
        grasp = self.grasp_types[grasp_type]
        wrist_pos, wrist_quat = np.asarray(wrist_pos, dtype=np.float64), np.asarray(wrist_quat, dtype=np.float64)
        trace = Trace(theta=grasp.theta_open.copy())
        reason = self._run(trace, wrist_pos, wrist_quat, grasp)
        trace, reason, shift = self._recentre(trace, reason, wrist_pos, wrist_quat, grasp)
        wrist_pos = wrist_pos + shift
        if trace.ref is not None and reason != "unstable_physics":
            trace.disp, trace.rot = self.motion.moved(trace.ref)
        if reason == "" and self.protocol.reproduce.trials:
            closure = self._closure.copy()
            reason = self._reproduce(trace, grasp_type, wrist_pos, wrist_quat)
            self._closure[:] = closure
        held: tuple[bool | None, ...] = (None,) * len(ROBUST_DIRECTIONS)
        robust_steps = 0
        if reason == "" and self.protocol.robust.enabled:
            before = trace.steps
            self.phase = "robust"
            held = self.robust(trace)
            robust_steps = trace.steps - before
        theta = trace.theta if np.isfinite(trace.theta).all() else grasp.theta_open.copy()
        links = grasp.contact_links
        return GraspResult(
            success=reason == "", failure_reason=reason, theta=theta, n_contacts=trace.n_contacts,
            touched_links=[self.hand.links[i].name for i in sorted(trace.touched)],
            contact_coverage=float(len(trace.touched & links) / len(links) if links else 0.0),
            displacement_m=trace.disp, rotation_rad=trace.rot,
            penetration_m=trace.penetration if np.isfinite(trace.penetration) else 0.0,
            self_penetration_m=trace.self_penetration, held=held, robust=all(h is True for h in held),
            steps=trace.steps, robust_steps=robust_steps, wrist_shift=shift,
        )

    def place(self, wrist_pos: np.ndarray, wrist_quat: np.ndarray, theta: np.ndarray) -> None:
        """``mj_resetData``, the object at the origin, the hand at the wrist pose with joints ``theta``."""
        mujoco.mj_resetData(self.model, self.data)
        oq = self.gm.object_qpos_adr
        self.data.qpos[oq:oq + 7] = (0, 0, 0, 1, 0, 0, 0)
        self.gm.index.set_hand(self.model, self.data, wrist_pos, wrist_quat, theta)

    def _run(self, t: Trace, wrist_pos: np.ndarray, wrist_quat: np.ndarray, grasp: SimulatedType) -> str:
        """Reset, place the hand open at the wrist pose with the object welded at the origin and
        gravity off, then run the phases up to the shake into ``t``; returns the failure reason ("" on
        success)."""
        m, d = self.model, self.data
        self.place(wrist_pos, wrist_quat, grasp.theta_open)
        m.opt.noslip_iterations = 0  # the closing runs against a welded object: no creep to remove yet
        m.geom_condim[:] = self.protocol.closing_condim  # ... nor a spin or roll of the object to resist
        d.eq_active[self.gm.fix_eq] = 1
        m.opt.gravity[:] = 0.0
        try:
            for name, phase in self._run_phases:
                self.phase = name
                reason = phase(t, grasp)
                if reason:
                    return reason
            return ""
        except UnstablePhysics:
            return "unstable_physics"
        finally:
            m.geom_condim[:] = self._condim

    # --- the phases, in protocol order ---------------------------------------------------------

    def kinematic(self, t: Trace, grasp: SimulatedType) -> str:
        """The joints close without dynamics to one step short of the object (``FingerCloser.close_kinematic``,
        no steps); ``no_contact`` when no link touched it on the way, ``missing_key_links`` (the links touched on
        the way in ``t.touched``) when ``gates.kinematic_key_links`` finds a key-link group the press cannot reach."""
        touched = self.closer.close_kinematic(self.model, self.data, grasp.theta_open, grasp.theta_close)
        reachable = not self.protocol.gates.kinematic_key_links or self.closer.can_touch(touched, grasp.key_links)
        if touched.any() and reachable:
            return ""
        t.theta, t.touched = self.gm.index.theta(self.data), set(np.flatnonzero(touched).tolist())
        return "missing_key_links" if touched.any() else "no_contact"

    def close(self, t: Trace, grasp: SimulatedType) -> str:
        """The fingers press toward the close pose, the object welded; their angles are the label. Then
        the contacts and the gates at closure; the closure pose is the motion reference, its state saved."""
        s = self.schedule
        self.closer.press(self.data, grasp.theta_close, s.press_min_steps, s.press_max_steps,
                          lambda n: self._step(t, n))
        t.theta = self.gm.index.theta(self.data)
        t.n_contacts, t.touched, t.penetration = self._contacts()
        if t.n_contacts == 0:
            return "no_contact"
        gates = self.protocol.gates
        if gates.max_penetration_m is not None and t.penetration > gates.max_penetration_m:
            return "penetration"
        t.self_penetration = self._self_penetration()
        if gates.max_self_penetration_m is not None and t.self_penetration > gates.max_self_penetration_m:
            return "self_collision"
        if not all(group & t.touched for group in grasp.key_links):
            return "missing_key_links"
        t.ref = self.motion.relative()
        mujoco.mj_getState(self.model, self.data, self._closure, STATE)
        return ""

    def release(self, t: Trace, grasp: SimulatedType) -> str:
        """The weld let go, gravity on (``phases.release_gravity``, else still off), the object damped
        (``phases.release_damping``) for ``release_steps``, the no-slip solver and ``contact.condim`` on: an
        object squeezed out slipped."""
        m, d, s = self.model, self.data, self.schedule
        m.opt.noslip_iterations = self.protocol.noslip_iterations
        m.geom_condim[:] = self._condim
        d.eq_active[self.gm.fix_eq] = 0
        if self.protocol.phases.release_gravity:
            m.opt.gravity[:] = self.gm.gravity
        t.released = t.steps
        m.dof_damping[self._object_dofs] = self._release_damping
        try:
            end = t.steps + s.release_steps
            while t.steps < end:
                self._step(t, min(s.check_steps, end - t.steps))
                if self._fell(t.ref, s.settle_max_rotation_rad):
                    return "slipped_while_closing"
        finally:
            m.dof_damping[self._object_dofs] = self._undamped
        return ""

    def settle(self, t: Trace, grasp: SimulatedType) -> str:
        """Undamped (gravity as the release left it), the object must come to rest within ``settle_max_steps`` of the
        release; its pose then (the settled pose) is the reference of the hold, the shake and the robust
        re-test, whose start state it is (saved)."""
        s = self.schedule
        end = t.released + s.settle_max_steps
        while True:
            self._step(t, min(s.check_steps, max(end - t.steps, 1)))
            if self._fell(t.ref, s.settle_max_rotation_rad):
                return "slipped_while_closing"
            if self.motion.at_rest():
                break
            if t.steps >= end:
                return "slipped_while_closing"
        t.ref = self.motion.relative()
        mujoco.mj_getState(self.model, self.data, self._closure, STATE)
        return ""

    def hold(self, t: Trace, grasp: SimulatedType) -> str:
        """Gravity (``protocol.gravity``) on until the object is at rest (after ``hold_min_steps``), for at
        most ``hold_max_steps``; moving past the thresholds from the settled pose is ``fell_during_hold``."""
        s = self.schedule
        self.model.opt.gravity[:] = self.gm.gravity
        start, end = t.steps, t.steps + s.hold_max_steps
        while t.steps < end:
            self._step(t, min(s.check_steps, end - t.steps))
            if self._fell(t.ref, s.max_rotation_rad):
                return "fell_during_hold"
            if t.steps - start >= s.hold_min_steps and self.motion.at_rest():
                break
        return ""

    def shake(self, t: Trace, grasp: SimulatedType) -> str:
        """The shake along the palm axes, one step at a time: the hand still, the object's frame accelerates
        with the pulse train (gravity minus the hand's acceleration: exact for a translation, the hand's
        bodies gravity compensated alike). Its motion is measured from the pose it starts in, against the
        thresholds times the pulses per axis; moving past them is ``fell_during_shake``."""
        m, d, s, k = self.model, self.data, self.schedule, self.schedule.check_steps
        palm = d.xmat[self.gm.index.palm_body_id].reshape(3, 3)
        path = self.gm.gravity - self._shake_accel @ palm.T
        gravity, last = m.opt.gravity, len(path) - 1
        ref = self.motion.relative()
        try:
            for i, value in enumerate(path):
                gravity[:] = value
                mujoco.mj_step(m, d)
                t.steps += 1
                if i % k == k - 1 or i == last:
                    self.motion.check()
                    if self._fell(ref, s.max_rotation_rad, s.shake_pulses):
                        return "fell_during_shake"
        finally:
            m.opt.gravity[:] = self.gm.gravity
        return ""

    def robust(self, t: Trace) -> tuple[bool | None, ...]:
        """The re-test of a success: from the settled state, gravity along each direction of
        ``robust.order`` in turn for ``robust_hold_min_steps`` .. ``robust_hold_max_steps`` (the hold's own
        direction, ``Schedule.hold_direction``, held already); per direction of ``ROBUST_DIRECTIONS``
        whether the object held, None after the first that failed."""
        m, d, s = self.model, self.data, self.schedule
        held: list[bool | None] = [None] * len(ROBUST_DIRECTIONS)
        for i, gravity in self._robust_gravity:
            if i == s.hold_direction:  # the hold's own run from the same state: it held there
                held[i] = True
                continue
            mujoco.mj_setState(m, d, self._closure, STATE)
            d.eq_active[self.gm.fix_eq] = 0
            m.opt.gravity[:] = gravity
            start, end = t.steps, t.steps + s.robust_hold_max_steps
            held[i] = True
            try:
                while t.steps < end:
                    self._step(t, min(s.check_steps, end - t.steps))
                    if self._fell(t.ref, s.max_rotation_rad):
                        held[i] = False
                        break
                    if t.steps - start >= s.robust_hold_min_steps and self.motion.at_rest():
                        break
            except UnstablePhysics:
                held[i] = False
            if not held[i]:
                break
        return tuple(held)

    # --- what the phases share -----------------------------------------------------------------

    def _step(self, t: Trace, n: int) -> None:
        """``n`` steps in C, counted in ``t``, then the instability check."""
        t.steps += n
        mujoco.mj_step(self.model, self.data, nstep=n)
        self.motion.check()

    def _fell(self, ref: Pose, max_rotation_rad: float, scale: float = 1.0) -> bool:
        """Whether the object moved ``success.max_displacement_m`` or ``max_rotation_rad`` (each times
        ``scale``) relative to the palm since ``ref``; the motion goes to ``motion_hook`` first."""
        disp, rot = self.motion.moved(ref)
        if self.motion_hook is not None:
            self.motion_hook(self.phase, disp, rot, scale)
        return disp >= scale * self.schedule.max_displacement_m or rot >= scale * max_rotation_rad

    def _contacts(self) -> tuple[int, set[int], float]:
        """Hand–object contacts (count, touched link indices, deepest penetration m)."""
        links, dist = self.gm.index.contacts_with(self.data, self.closer.object_mask)
        if not len(links):
            return 0, set(), 0.0
        return len(links), set(links.tolist()), float(-dist.min())

    def _self_penetration(self) -> float:
        """Deepest penetration (m, >= 0) between two non-adjacent hand links in the current state."""
        pairs = self._self_pairs
        if len(pairs) == 0:
            return 0.0
        xpos, rbound = self.data.geom_xpos, self.model.geom_rbound
        gap = np.linalg.norm(xpos[pairs[:, 0]] - xpos[pairs[:, 1]], axis=1) - rbound[pairs[:, 0]] - rbound[pairs[:, 1]]
        deepest = 0.0
        for a, b in pairs[gap < 0]:  # bounding spheres overlap: the exact signed distance
            deepest = max(deepest, -mujoco.mj_geomDistance(self.model, self.data, int(a), int(b), 0.0, None))
        return deepest

    # --- the re-runs: re-centring and reproducibility -------------------------------------------

    def _recentre(self, t: Trace, reason: str, wrist_pos: np.ndarray, wrist_quat: np.ndarray,
                  grasp: SimulatedType) -> tuple[Trace, str, np.ndarray]:
        """``protocol.recentre``: while the run ends ``missing_key_links``, run again with the wrist moved
        toward the key-link groups that did not touch; (the last run's trace, its reason, the move (3,) m)."""
        rc, shift = self.protocol.recentre, np.zeros(3)
        for _ in range(rc.trials):
            if reason != "missing_key_links":
                break
            move = self._key_link_move(t.touched, grasp.key_links, rc.margin_m)
            if move is None or np.linalg.norm(shift + move) > rc.max_shift_m:
                break
            moved, reaches = self._kinematic_recentre(wrist_pos, shift + move, wrist_quat, grasp)
            if rc.kinematic_gate and not reaches:
                break
            shift = moved
            t = Trace(theta=grasp.theta_open.copy(), steps=t.steps)
            reason = self._run(t, wrist_pos + shift, wrist_quat, grasp)
        return t, reason, shift

    def _kinematic_recentre(self, wrist_pos: np.ndarray, shift: np.ndarray, wrist_quat: np.ndarray,
                            grasp: SimulatedType) -> tuple[np.ndarray, bool]:
        """``shift`` (3,) m refined without dynamics: up to ``recentre.kinematic_trials`` kinematic closings
        at ``wrist_pos + shift``, each moving it on by ``_key_link_move`` while some key-link group does
        not touch (and the total move stays within ``recentre.max_shift_m``); (the shift, whether the
        kinematic closing at it touches every key-link group). The last closing is always at the returned
        shift, so ``recentre.kinematic_trials`` 0 closes once to answer the second."""
        rc = self.protocol.recentre
        for trial in range(rc.kinematic_trials + 1):
            self.place(wrist_pos + shift, wrist_quat, grasp.theta_open)
            touched = set(np.flatnonzero(
                self.closer.close_kinematic(self.model, self.data, grasp.theta_open, grasp.theta_close)).tolist())
            if all(group & touched for group in grasp.key_links):
                return shift, True
            if not touched or trial == rc.kinematic_trials:
                break
            move = self._key_link_move(touched, grasp.key_links, rc.margin_m)
            if move is None or np.linalg.norm(shift + move) > rc.max_shift_m:
                break
            shift = shift + move
        return shift, False

    def _key_link_move(self, touched: set[int], key_links: list[set[int]], margin: float) -> np.ndarray | None:
        """At closure, the wrist translation (3,) m, object frame, that would bring every key-link group
        not in ``touched`` to the object: the mean over those groups of the vector from the group's
        nearest point to the object's (``mj_geomDistance``), each ``margin`` longer; None when a group
        is out of reach (over ``_REACH``) or every group touches."""
        m, d = self.model, self.data
        fromto = np.zeros(6)
        moves = []
        for group in key_links:
            if group & touched:
                continue
            best, vector = self._REACH, None
            key = frozenset(group)
            if key not in self._group_geoms:
                self._group_geoms[key] = np.flatnonzero(np.isin(self.gm.index.geom_link, list(group))).tolist()
            for a in self._group_geoms[key]:
                for b in self._object_geoms:
                    dist = mujoco.mj_geomDistance(m, d, a, b, self._REACH, fromto)
                    if dist < best:
                        best, vector = dist, fromto[3:] - fromto[:3]
            if vector is None:
                return None
            length = float(np.linalg.norm(vector))
            moves.append(vector * (length + margin) / length if length > 0 else vector)
        return np.mean(moves, axis=0) if moves else None

    #: How far (m) ``_key_link_move`` looks for the object from a key link.
    _REACH = 0.1

    def _reproduce(self, t: Trace, grasp_type: str, wrist_pos: np.ndarray, wrist_quat: np.ndarray) -> str:
        """The ``protocol.reproduce`` re-runs of a success (their steps counted in ``t``): "" when
        every perturbed pose succeeds too, else ``not_reproducible``."""
        rp, grasp = self.protocol.reproduce, self.grasp_types[grasp_type]
        for offset, turn in perturbations(grasp_type, wrist_pos, wrist_quat, rp.trials, rp.offset_m,
                                          np.deg2rad(rp.angle_deg)):
            rerun = Trace(theta=grasp.theta_open.copy())
            reason = self._run(rerun, wrist_pos + offset, quat_multiply(wrist_quat, turn), grasp)
            t.steps += rerun.steps
            if reason != "":
                return "not_reproducible"
        return ""


def perturbations(grasp_type: str, wrist_pos: np.ndarray, wrist_quat: np.ndarray, n: int, offset_m: float,
                  angle_rad: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` (offset (3,) m, rotation (4,) wxyz quaternion) pairs: ``offset_m`` along random unit
    directions and ``angle_rad`` about random unit axes, from a generator seeded by the candidate
    (its type and pose bytes), so the same candidate always gets the same perturbations."""
    pose = np.r_[np.asarray(wrist_pos, np.float64), np.asarray(wrist_quat, np.float64)]
    key = grasp_type.encode() + pose.tobytes()
    rng = np.random.default_rng(int.from_bytes(hashlib.blake2b(key, digest_size=8).digest(), "little"))
    out = []
    for _ in range(n):
        direction, axis = rng.normal(size=(2, 3))
        direction /= np.linalg.norm(direction)
        axis /= np.linalg.norm(axis)
        out.append((offset_m * direction, np.r_[math.cos(angle_rad / 2), math.sin(angle_rad / 2) * axis]))
    return out


def _self_collision_pairs(hand: HandSpec, model: mujoco.MjModel, geom_link: np.ndarray) -> np.ndarray:
    """(P, 2) int: geom pairs of hand links that are neither the same link nor parent and child
    (the pairs MuJoCo would collide with self-collision on)."""
    geoms = np.flatnonzero(geom_link >= 0)
    out = []
    for i, a in enumerate(geoms):
        for b in geoms[i + 1:]:
            la, lb = int(geom_link[a]), int(geom_link[b])
            if la != lb and hand.links[la].parent != lb and hand.links[lb].parent != la:
                out.append((a, b))
    return np.array(out, dtype=int).reshape(-1, 2)

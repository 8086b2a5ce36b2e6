"""The grasp protocol on one hand + object model: close, gates, release (damped), settle, hold, shake (paper §IV-A),
then two re-tests of a success: the whole protocol from a slightly perturbed wrist pose
(reproducibility), and the hold under gravity along +-x, +-y, +-z (robustness).

``GraspSimulator.simulate`` runs one candidate. The hot loop is MuJoCo's: ``mj_step`` runs
``phases.check_steps`` steps in C between cheap numpy checks (early exits, NaN and MuJoCo
instability warnings). Each candidate starts from ``mj_resetData``, so results do not depend
on the order candidates are simulated in.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from graspforge.console import log
from graspforge.hand import HandIndex, HandSpec
from graspforge.sim.builder import SimObject
from graspforge.sim.model import GraspModel
from graspforge.sim.protocol import ROBUST_DIRECTIONS, Phases, Protocol
from graspforge.transforms import quat_multiply

#: Why a candidate is not a success. The first three gates (``penetration``, ``self_collision``,
#: ``missing_key_links``) are checked at closure, in this order; ``not_reproducible`` is a success
#: that failed the perturbed re-run (``protocol.reproduce``).
FAILURE_REASONS = ("pruned", "no_contact", "penetration", "self_collision", "missing_key_links",
                   "slipped_while_closing", "fell_during_hold", "fell_during_shake", "not_reproducible",
                   "unstable_physics")
GATE_REASONS = ("penetration", "self_collision", "missing_key_links", "not_reproducible")
#: MuJoCo warnings that make a candidate's physics untrustworthy (NaN/inf state or acceleration,
#: or a full contact/constraint buffer).
UNSTABLE_WARNINGS = np.array([mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                              mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_CONTACTFULL,
                              mujoco.mjtWarning.mjWARN_CNSTRFULL], dtype=int)



def _log_mujoco_warning(message: str) -> None:
    """MuJoCo's warnings go to the log (debug, ``-v``), not to stderr and a MUJOCO_LOG.TXT in the
    working directory: an unstable candidate is already recorded as ``unstable_physics``."""
    log.debug("mujoco: %s", message)


mujoco.set_mju_user_warning(_log_mujoco_warning)


@dataclass
class GraspResult:
    """The outcome of one candidate (one row of the ``grasps`` table).

    ``theta`` (J,) float64 rad: joint angles at the end of closing (the grasp label);
    ``touched_links``: names of hand links touching the object after closing;
    ``displacement_m`` / ``rotation_rad``: object motion relative to the palm since the settled pose
    (closure, for a candidate that failed before settling)
    (at the end of the last phase simulated); ``penetration_m``: deepest hand–object
    penetration after closing; ``self_penetration_m``: deepest penetration between two
    non-adjacent hand links after closing; ``held``: per gravity direction of
    ``ROBUST_DIRECTIONS`` (+x, -x, +y, -y, +z, -z) whether the object held, None where not
    tested (not a success, the re-test is off, or an earlier direction failed); ``robust``:
    a success that held in all six; ``steps``: mj_step calls spent, ``robust_steps`` of them
    in the re-test; ``wrist_shift`` (3,) m, object frame: how far ``protocol.recentre`` moved the
    wrist from the candidate's pose (zero when it did not): the label is the moved pose's.
    """

    success: bool
    failure_reason: str
    theta: np.ndarray
    n_contacts: int
    touched_links: list[str]
    contact_coverage: float
    displacement_m: float
    rotation_rad: float
    penetration_m: float
    self_penetration_m: float
    held: tuple[bool | None, ...]
    robust: bool
    steps: int
    robust_steps: int
    wrist_shift: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def pruned(cls, theta_open: np.ndarray) -> GraspResult:
        """The row of a candidate the sample stage pruned (never simulated: 0 steps)."""
        return cls(False, "pruned", np.asarray(theta_open, dtype=float), 0, [], 0.0, 0.0, 0.0, 0.0, 0.0,
                   (None,) * len(ROBUST_DIRECTIONS), False, 0, 0)


class _Unstable(Exception):
    """Raised inside a phase when the physics became invalid (caught per candidate)."""


class GraspSimulator:
    """Runs the protocol for any number of candidates of one object (one MjData, reset per candidate)."""

    #: The protocol's phases in order (``phase``): the kinematic closing (no steps), the closing's steps
    #: (the press after the kinematic closing, or the ramp; the object welded), the release and the
    #: settle (gravity off), the hold, the shake, the robust re-test.
    PHASES = ("kinematic", "close", "release", "settle", "hold", "shake", "robust")

    def __init__(self, hand: HandSpec, obj: SimObject, protocol: Protocol) -> None:
        self.hand, self.protocol = hand, protocol
        self.gm = GraspModel.build(hand, obj, protocol)
        self.model = self.gm.model
        self.data = mujoco.MjData(self.model)
        self._types = {}
        for g in hand.grasp_types:
            links = {hand.link_index(n) for n in g.contact_links}
            key = [{hand.link_index(n) for n in k} for k in g.key_links] if protocol.gates.key_links else []
            self._types[g.name] = (hand.couple(g.open), hand.couple(g.close), links, key)
        ph, idx, rb = protocol.phases, self.gm.index, protocol.robust
        self._n = {k: protocol.steps(getattr(ph, k)) for k in ("close_ramp_s", "close_settle_s", "close_settle_min_s",
                                                                "release_s", "hold_min_s", "hold_max_s")}
        self._n["settle_max_s"] = None if ph.settle_max_s is None else protocol.steps(ph.settle_max_s)
        self._n["robust_min"], self._n["robust_max"] = protocol.steps(rb.hold_min_s), protocol.steps(rb.hold_max_s)
        names = list(ROBUST_DIRECTIONS)
        self._robust = [(names.index(k), rb.gravity_m_s2 * np.array(ROBUST_DIRECTIONS[k])) for k in rb.order]
        self._state_kind = mujoco.mjtState.mjSTATE_INTEGRATION
        self._closure = np.empty(mujoco.mj_stateSize(self.model, self._state_kind))
        self._self_pairs = _self_collision_pairs(hand, self.model, idx.geom_link)
        self.closer = FingerCloser(hand, self.model, idx, ph, self.gm.object_geoms)
        self._group_geoms: dict[frozenset[int], list[int]] = {}  # a key-link group's hand geoms (_key_link_move)
        self._object_geoms = self.gm.object_geoms.tolist()
        self._shake = protocol.shake_trajectory()
        self._shake_accel = protocol.shake_acceleration()
        self._shake_cycles = protocol.shake_pulses() if protocol.shake.per_cycle else 0
        self._k = ph.check_steps
        self._oq = self.gm.object_qpos_adr
        self._ov = self.gm.object_dof_adr
        self._undamped = self.model.dof_damping[self._ov:self._ov + 6].copy()
        self._release_damping = None if ph.release_damping is None else np.repeat(ph.release_damping, 3)
        self._max_disp = protocol.success.max_displacement_m
        self._max_rot = np.deg2rad(protocol.success.max_rotation_deg)
        settle = protocol.success.settle_max_rotation_deg
        self._settle_max_rot = self._max_rot if settle is None else np.deg2rad(settle)
        self._zero_g = np.zeros(3)
        self._condim = self.model.geom_condim.copy()
        # views into MjData, made once: the checks below run every few steps
        d = self.data
        self._warnings, self._qpos, self._qvel = d.warning.number, d.qpos, d.qvel
        self._unstable_mask = np.isin(np.arange(len(self._warnings)), UNSTABLE_WARNINGS).astype(self._warnings.dtype)
        self._xpos, self._xmat = d.xpos, d.xmat
        self._palm, self._obj = self.gm.index.palm_body_id, self.gm.object_body
        #: The protocol phase running now (or run last), one of ``PHASES``: for diagnostics and
        #: benchmarks, nothing branches on it.
        self.phase = ""

    # --- small, cheap state queries -------------------------------------------------------------

    def _check(self) -> None:
        # a NaN/inf anywhere in qpos makes the sum non-finite (so does a runaway, which is as unstable)
        if self._warnings @ self._unstable_mask or not math.isfinite(self._qpos.sum()):
            raise _Unstable

    def _relative(self) -> tuple[np.ndarray, np.ndarray]:
        """Object COM position (3,) m and rotation (3, 3) in the palm frame."""
        rp = self._xmat[self._palm].reshape(3, 3)
        ro = self._xmat[self._obj].reshape(3, 3)
        return rp.T @ (self._xpos[self._obj] - self._xpos[self._palm]), rp.T @ ro

    def _moved(self, ref: tuple[np.ndarray, np.ndarray]) -> tuple[float, float]:
        """Displacement (m) and rotation angle (rad) of the object relative to the palm since ``ref``."""
        pos, rot = self._relative()
        cos = (float(np.vdot(ref[1], rot)) - 1.0) / 2.0  # trace(ref^T rot) = sum(ref * rot)
        move = pos - ref[0]
        return math.sqrt(move @ move), math.acos(min(1.0, max(-1.0, cos)))  # sqrt of the dot: np.linalg.norm

    def _at_rest(self) -> bool:
        """Whether the object's speed and angular speed are below phases.rest_speed / rest_angular_speed."""
        v, ph = self._qvel[self._ov:self._ov + 6], self.protocol.phases
        lin, ang = v[:3], v[3:]
        return bool(math.sqrt(lin @ lin) < ph.rest_speed and math.sqrt(ang @ ang) < ph.rest_angular_speed)

    def _fell(self, ref: tuple[np.ndarray, np.ndarray], scale: float = 1.0, max_rot: float | None = None) -> bool:
        """Whether the object moved past the success thresholds (times ``scale``) since ``ref``; ``max_rot``
        (rad) replaces the rotation threshold (the release and settle's ``settle_max_rotation_deg``)."""
        disp, rot = self._moved(ref)
        return disp >= scale * self._max_disp or rot >= scale * (self._max_rot if max_rot is None else max_rot)

    def _step(self, t: _Trace, n: int) -> None:
        """``n`` steps in C, counted in ``t``, then the instability check."""
        t.steps += n
        mujoco.mj_step(self.model, self.data, nstep=n)
        self._check()

    def _contacts(self) -> tuple[int, set[int], float]:
        """Hand–object contacts (count, touched link indices, deepest penetration m)."""
        links, dist = self.gm.index.contacts_with(self.data, self.closer.object_mask)
        if not len(links):
            return 0, set(), 0.0
        return len(links), set(links.tolist()), float(-dist.min())

    # --- the protocol --------------------------------------------------------------------------

    def simulate(self, grasp_type: str, wrist_pos: np.ndarray, wrist_quat: np.ndarray) -> GraspResult:
        """Run close → release → hold → shake for one candidate (wrist pose in the object frame:
        ``wrist_pos`` (3,) m, ``wrist_quat`` (4,) unit wxyz). Unstable physics is a failure row."""
        theta_open, theta_close, type_links, key_links = self._types[grasp_type]
        wrist_pos, wrist_quat = np.asarray(wrist_pos, dtype=np.float64), np.asarray(wrist_quat, dtype=np.float64)
        trace = _Trace(theta=theta_open.copy())
        reason = self._run(trace, wrist_pos, wrist_quat, theta_open, theta_close, key_links)
        shift = np.zeros(3)
        rc = self.protocol.recentre
        for _ in range(rc.trials):
            if reason != "missing_key_links":
                break
            move = self._key_link_move(trace.touched, key_links, rc.margin_m)
            if move is None or np.linalg.norm(shift + move) > rc.max_shift_m:
                break
            shift = shift + move
            if self.protocol.phases.closing == "kinematic":
                shift = self._kinematic_recentre(wrist_pos, shift, wrist_quat, theta_open, theta_close, key_links)
            trace = _Trace(theta=theta_open.copy(), steps=trace.steps)
            reason = self._run(trace, wrist_pos + shift, wrist_quat, theta_open, theta_close, key_links)
        wrist_pos = wrist_pos + shift
        if trace.ref is not None and reason != "unstable_physics":
            trace.disp, trace.rot = self._moved(trace.ref)
        if reason == "" and self.protocol.reproduce.trials:
            closure = self._closure.copy()
            reason = self._reproduce(trace, grasp_type, wrist_pos, wrist_quat)
            self._closure[:] = closure
        held: list[bool | None] = [None] * len(ROBUST_DIRECTIONS)
        robust_steps = 0
        if reason == "" and self.protocol.robust.enabled:
            before = trace.steps
            self._robust_test(trace, held)
            robust_steps = trace.steps - before
        theta = trace.theta if np.isfinite(trace.theta).all() else theta_open.copy()
        coverage = len(trace.touched & type_links) / len(type_links) if type_links else 0.0
        return GraspResult(
            success=reason == "", failure_reason=reason, theta=theta, n_contacts=trace.n_contacts,
            touched_links=[self.hand.links[i].name for i in sorted(trace.touched)], contact_coverage=float(coverage),
            displacement_m=trace.disp, rotation_rad=trace.rot,
            penetration_m=trace.penetration if np.isfinite(trace.penetration) else 0.0,
            self_penetration_m=trace.self_penetration, held=tuple(held), robust=all(h is True for h in held),
            steps=trace.steps, robust_steps=robust_steps, wrist_shift=shift,
        )

    def _kinematic_recentre(self, wrist_pos: np.ndarray, shift: np.ndarray, wrist_quat: np.ndarray,
                            theta_open: np.ndarray, theta_close: np.ndarray, key_links: list[set[int]]) -> np.ndarray:
        """``shift`` (3,) m refined without dynamics: up to ``recentre.kinematic_trials`` kinematic closings
        at ``wrist_pos + shift``, each moving it on by ``_key_link_move`` while some key-link group does
        not touch (and the total move stays within ``recentre.max_shift_m``)."""
        rc = self.protocol.recentre
        for _ in range(rc.kinematic_trials):
            self.place(wrist_pos + shift, wrist_quat, theta_open)
            touched = self.closer.close_kinematic(self.model, self.data, theta_open, theta_close)
            if not touched.any():
                break
            move = self._key_link_move(set(np.flatnonzero(touched).tolist()), key_links, rc.margin_m)
            if move is None or np.linalg.norm(shift + move) > rc.max_shift_m:
                break
            shift = shift + move
        return shift

    def _key_link_move(self, touched: set[int], key_links: list[set[int]], margin: float) -> np.ndarray | None:
        """At closure, the wrist translation (3,) m, object frame, that would bring every key-link group
        not in ``touched`` to the object: the mean over those groups of the vector from the group's
        nearest point to the object's (``mj_geomDistance``), each ``margin`` longer; None when a group
        is out of reach (over 10 cm) or every group touches."""
        m, d, gm = self.model, self.data, self.gm
        fromto = np.zeros(6)
        moves = []
        for group in key_links:
            if group & touched:
                continue
            best, vector = self._REACH, None
            key = frozenset(group)
            if key not in self._group_geoms:
                self._group_geoms[key] = np.flatnonzero(np.isin(gm.index.geom_link, list(group))).tolist()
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

    def _run(self, t: _Trace, wrist_pos: np.ndarray, wrist_quat: np.ndarray, theta_open: np.ndarray,
             theta_close: np.ndarray, key_links: list[set[int]]) -> str:
        """Reset, place the hand open at the wrist pose with the object welded at the origin and
        gravity off, then run the protocol into ``t``; returns the failure reason ("" on success)."""
        m, d = self.model, self.data
        self.place(wrist_pos, wrist_quat, theta_open)
        m.opt.noslip_iterations = 0  # the closing runs against a welded object: no creep to remove yet
        if self.protocol.closing_condim is not None:  # ... nor a spin or roll of the object to resist
            m.geom_condim[:] = self.protocol.closing_condim
        d.eq_active[self.gm.fix_eq] = 1
        m.opt.gravity[:] = self._zero_g
        try:
            return self._protocol(t, theta_open, theta_close, key_links)
        except _Unstable:
            return "unstable_physics"
        finally:
            m.geom_condim[:] = self._condim

    def place(self, wrist_pos: np.ndarray, wrist_quat: np.ndarray, theta: np.ndarray) -> None:
        """``mj_resetData``, the object at the origin, the hand at the wrist pose with joints ``theta``."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._oq:self._oq + 7] = (0, 0, 0, 1, 0, 0, 0)
        self.gm.index.set_hand(self.model, self.data, wrist_pos, wrist_quat, theta)

    def _reproduce(self, t: _Trace, grasp_type: str, wrist_pos: np.ndarray, wrist_quat: np.ndarray) -> str:
        """The ``protocol.reproduce`` re-runs of a success (their steps counted in ``t``): "" when
        every perturbed pose succeeds too, else ``not_reproducible``."""
        rp = self.protocol.reproduce
        theta_open, theta_close, _, key_links = self._types[grasp_type]
        for offset, turn in perturbations(grasp_type, wrist_pos, wrist_quat, rp.trials, rp.offset_m,
                                          np.deg2rad(rp.angle_deg)):
            rerun = _Trace(theta=theta_open.copy())
            reason = self._run(rerun, wrist_pos + offset, quat_multiply(wrist_quat, turn), theta_open, theta_close,
                               key_links)
            t.steps += rerun.steps
            if reason != "":
                return "not_reproducible"
        return ""

    def _protocol(self, t: _Trace, theta_open: np.ndarray, theta_close: np.ndarray, key_links: list[set[int]]) -> str:
        """The phases, updating ``t``; returns the failure reason ("" on success)."""
        m, d, idx, n, k = self.model, self.data, self.gm.index, self._n, self._k
        # 1. close on the static object (FingerCloser), then let the fingers come to rest
        def step(n_steps: int) -> None:
            self._step(t, n_steps)

        if self.protocol.phases.closing == "kinematic":
            self.phase = "kinematic"
            if not self.closer.close_kinematic(m, d, theta_open, theta_close).any():
                t.theta = idx.theta(d)
                return "no_contact"
            self.phase = "close"
            self.closer.press(d, theta_close, n["close_settle_min_s"], n["close_settle_s"], step)
        else:
            self.phase = "close"
            self.closer.close(d, theta_open, theta_close, n["close_ramp_s"], n["close_settle_s"], step)
        t.theta = idx.theta(d)
        t.n_contacts, t.touched, t.penetration = self._contacts()
        if t.n_contacts == 0:
            return "no_contact"
        gates = self.protocol.gates
        if gates.max_penetration_m is not None and t.penetration > gates.max_penetration_m:
            return "penetration"
        t.self_penetration = self._self_penetration()
        if gates.max_self_penetration_m is not None and t.self_penetration > gates.max_self_penetration_m:
            return "self_collision"
        if not all(group & t.touched for group in key_links):
            return "missing_key_links"
        t.ref = ref = self._relative()
        mujoco.mj_getState(m, d, self._closure, self._state_kind)
        # 2a. release the weld, gravity still off (the object damped): an object squeezed out slipped
        m.opt.noslip_iterations = self.protocol.noslip_iterations
        m.geom_condim[:] = self._condim
        d.eq_active[self.gm.fix_eq] = 0
        released = t.steps
        self.phase = "release"
        if self._release_damping is not None:
            m.dof_damping[self._ov:self._ov + 6] = self._release_damping
        try:
            end = t.steps + n["release_s"]
            while t.steps < end:
                self._step(t, min(k, end - t.steps))
                if self._fell(ref, max_rot=self._settle_max_rot):
                    return "slipped_while_closing"
        finally:
            m.dof_damping[self._ov:self._ov + 6] = self._undamped
        # 2b. settle, undamped and gravity still off: the object must come to rest in the hand; the
        # settled pose is the reference of the hold, the shake and the robust re-test
        if n["settle_max_s"] is not None:
            self.phase = "settle"
            end = released + n["settle_max_s"]
            while True:
                self._step(t, min(k, max(end - t.steps, 1)))
                if self._fell(ref, max_rot=self._settle_max_rot):
                    return "slipped_while_closing"
                if self._at_rest():
                    break
                if t.steps >= end:
                    return "slipped_while_closing"
            t.ref = ref = self._relative()
            mujoco.mj_getState(m, d, self._closure, self._state_kind)
        # 2c. hold under gravity until the object is at rest (after hold_min) or has fallen out
        m.opt.gravity[:] = self.gm.gravity
        self.phase = "hold"
        start, end = t.steps, t.steps + n["hold_max_s"]
        while t.steps < end:
            self._step(t, min(k, end - t.steps))
            if self._fell(ref):
                return "fell_during_hold"
            if t.steps - start >= n["hold_min_s"] and self._at_rest():
                break
        # 3. shake along the palm axes, one step at a time: the mocap target follows the pulse train (a welded
        # wrist), or, the hand rigid and still, the object's frame accelerates with it: gravity minus the
        # hand's acceleration (exact for a translation; the hand's bodies are gravity compensated alike)
        self.phase = "shake"
        palm = d.xmat[idx.palm_body_id].reshape(3, 3)
        rigid = self.protocol.wrist == "rigid"
        path = (self.gm.gravity - self._shake_accel @ palm.T if rigid
                else d.mocap_pos[idx.mocap_id] + self._shake @ palm.T)
        target = m.opt.gravity if rigid else d.mocap_pos[idx.mocap_id]
        last = len(path) - 1
        scale = 1.0
        if self._shake_cycles:  # shake.per_cycle: the thresholds bound the motion per pulse set, from here
            ref, scale = self._relative(), self._shake_cycles
        try:
            for i, value in enumerate(path):
                target[:] = value
                mujoco.mj_step(m, d)
                t.steps += 1
                if i % k == k - 1 or i == last:
                    self._check()
                    if self._fell(ref, scale):
                        return "fell_during_shake"
        finally:
            m.opt.gravity[:] = self.gm.gravity
        return ""

    def _robust_test(self, t: _Trace, held: list[bool | None]) -> None:
        """From the settled state, hold under gravity along each direction in turn (``protocol.robust``),
        filling ``held``; stops at the first direction the object falls (or the physics fails) in."""
        m, d, k, n = self.model, self.data, self._k, self._n
        self.phase = "robust"
        for i, gravity in self._robust:
            mujoco.mj_setState(m, d, self._closure, self._state_kind)
            d.eq_active[self.gm.fix_eq] = 0
            m.opt.gravity[:] = gravity
            start, end = t.steps, t.steps + n["robust_max"]
            held[i] = True
            try:
                while t.steps < end:
                    self._step(t, min(k, end - t.steps))
                    if self._fell(t.ref):
                        held[i] = False
                        break
                    if t.steps - start >= n["robust_min"] and self._at_rest():
                        break
            except _Unstable:
                held[i] = False
            if not held[i]:
                return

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


class FingerCloser:
    """The closing control, shared by simulate and evaluate (``phases.closing``). ``close``, the ramp:
    the actuator targets ramp linearly from the open to the close pose; with ``phases.squeeze_rad``
    set, a joint whose link (or a link after it in the finger) touches one of ``contact_geoms`` stops
    ramping and squeezes that far past where it is; after the ramp, the fingers get at most the
    settle time to come to rest. ``close_kinematic`` then ``press``: the joints move without dynamics
    until just short of ``contact_geoms``, then press toward the close pose."""

    def __init__(self, hand: HandSpec, model: mujoco.MjModel, index: HandIndex, phases: Phases,
                 contact_geoms: np.ndarray) -> None:
        self.hand, self.index, self.phases = hand, index, phases
        # per actuator, the links whose contact blocks its joint (its own link and every link after it)
        self.object_mask = np.zeros(model.ngeom, dtype=bool)  # (ngeom,) bool: the contact geoms
        self.object_mask[contact_geoms] = True
        joint_link = {j: li for li, link in enumerate(hand.links) for j in link.joints}
        blocks = np.zeros((len(index.actuator_joint), len(hand.links)), dtype=bool)
        for a, j in enumerate(index.actuator_joint):
            li = joint_link[int(j)]
            for lj in range(len(hand.links)):
                k = lj
                while k > 0 and k != li:
                    k = hand.links[k].parent
                blocks[a, lj] = k == li
        self._blocks = blocks
        self._act_qpos = index.qpos_adr[index.actuator_joint]
        # the kinematic closing's joints: the actuated ones, then the coupled ones (each the ratio times its
        # master, an actuated joint: the index of its actuator)
        actuator_of = {int(j): a for a, j in enumerate(index.actuator_joint)}
        self._coupled_master = np.array([actuator_of[c.master] for c in hand.couplings], dtype=int)
        self._coupled_ratio = np.array([c.ratio for c in hand.couplings], dtype=float)
        self._closing_qpos = np.concatenate([self._act_qpos, index.qpos_adr[[c.joint for c in hand.couplings]]])
        self._closing_actuator = np.concatenate([np.arange(len(self._act_qpos)), self._coupled_master])

    def close(self, data: mujoco.MjData, theta_open: np.ndarray, theta_close: np.ndarray, ramp_steps: int,
              settle_steps: int, step: Callable[[int], None]) -> None:
        """Close from ``theta_open`` toward ``theta_close`` ((J,) rad): ``ramp_steps`` of ramp, then at most
        ``settle_steps`` until every finger joint is slower than ``phases.settle_joint_speed``; ``step(n)``
        runs n steps (and any checks), ``phases.check_steps`` at a time."""
        idx, k, squeeze = self.index, self.phases.check_steps, self.phases.squeeze_rad
        ctrl_open, ctrl_close = theta_open[idx.actuator_joint], theta_close[idx.actuator_joint]
        sign = np.sign(ctrl_close - ctrl_open)
        ctrl, frozen = ctrl_open.copy(), np.zeros(len(ctrl_open), dtype=bool)
        done, end = 0, ramp_steps + settle_steps
        while done < end:
            n = min(k, end - done)
            if done < ramp_steps:
                n = min(n, ramp_steps - done)
                alpha = (done + n) / ramp_steps
                ctrl = np.where(frozen, ctrl, ctrl_open + alpha * (ctrl_close - ctrl_open))
                data.ctrl[idx.actuator_ids] = ctrl
            elif np.abs(data.qvel[idx.dof_adr]).max() < self.phases.settle_joint_speed:
                break
            step(n)
            done += n
            if squeeze is not None and not frozen.all():
                new = (self._blocks & self.touching_links(data)).any(axis=1) & ~frozen
                if new.any():
                    ctrl = np.where(new, data.qpos[self._act_qpos] + squeeze * sign, ctrl)
                    frozen |= new
                    data.ctrl[idx.actuator_ids] = ctrl

    def close_kinematic(self, model: mujoco.MjModel, data: mujoco.MjData, theta_open: np.ndarray,
                        theta_close: np.ndarray) -> np.ndarray:
        """Move the joints from ``theta_open`` toward ``theta_close`` ((J,) rad) without dynamics: each
        actuated joint (with its coupled joints) advances ``COARSE`` steps of at most
        ``phases.kinematic_step_rad`` at a time, and, once its link or a link after it in the finger
        touches the contact geoms, goes back and advances one step at a time until the touch again:
        it stops at the last step before it. Leaves ``data.qpos`` (and the kinematics) there; returns
        (L,) bool, the links that touched on the way."""
        idx, qpos = self.index, data.qpos
        ctrl_open, span = theta_open[idx.actuator_joint], (theta_close - theta_open)[idx.actuator_joint]
        n = max(1, math.ceil(np.abs(span).max() / self.phases.kinematic_step_rad))
        at = np.zeros(len(span), dtype=int)  # steps done, per actuator (of n)
        trial = np.empty_like(at)
        stride = np.full(len(span), min(self.COARSE, n))  # 0 once an actuator has stopped
        touched = np.zeros(len(self.hand.links), dtype=bool)
        blocks, object_mask = self._blocks, self.object_mask
        contacts_with, kinematics, collision = self.index.contacts_with, mujoco.mj_kinematics, mujoco.mj_collision
        # every joint's angle at each of the n + 1 steps, the coupled ones following their masters: (n + 1, A + C)
        actuated = np.arange(n + 1)[:, None] * (span / n) + ctrl_open
        table = np.hstack([actuated, self._coupled_ratio * actuated[:, self._coupled_master]])
        adr, columns, source = self._closing_qpos, np.arange(table.shape[1]), self._closing_actuator

        def pose(steps: np.ndarray) -> None:  # the actuated joints ``steps`` of n along, the coupled ones following
            qpos[adr] = table[steps[source], columns]
            kinematics(model, data)

        while np.count_nonzero(stride):
            np.add(at, stride, out=trial)
            np.minimum(trial, n, out=trial)
            pose(trial)
            collision(model, data)
            if data.ncon:  # most steps touch nothing: no numpy work there
                links = contacts_with(data, object_mask)[0]
                if len(links):
                    touched[links] = True
                    blocked = blocks[:, links].any(axis=1) & (stride > 0)
                    if blocked.any():
                        trial[blocked] = at[blocked]  # back to the last pose before the touch
                        stride[blocked] = np.where(stride[blocked] == 1, 0, 1)  # 0: stopped one step short
            at, trial = trial, at
            stride[at >= n] = 0
        pose(at)
        return touched

    #: Steps the kinematic closing advances at once until a joint's finger touches.
    COARSE = 4

    def press(self, data: mujoco.MjData, theta_close: np.ndarray, min_steps: int, max_steps: int,
              step: Callable[[int], None]) -> None:
        """Targets at ``theta_close``: the fingers press for at least ``min_steps`` and at most ``max_steps``,
        stopping once every finger joint is slower than ``phases.settle_joint_speed``."""
        idx, k = self.index, self.phases.check_steps
        data.ctrl[idx.actuator_ids] = theta_close[idx.actuator_joint]
        done = 0
        while done < max_steps:
            if done >= min_steps and np.abs(data.qvel[idx.dof_adr]).max() < self.phases.settle_joint_speed:
                break
            n = min(k, max_steps - done)
            step(n)
            done += n

    def touching_links(self, data: mujoco.MjData) -> np.ndarray:
        """(L,) bool: which hand links are in contact (dist < 0) with the contact geoms."""
        return self.index.touching_mask(data, self.object_mask)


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


@dataclass
class _Trace:
    """What a candidate's run has measured so far (see GraspResult)."""

    theta: np.ndarray
    steps: int = 0
    n_contacts: int = 0
    touched: set[int] = field(default_factory=set)
    penetration: float = 0.0
    self_penetration: float = 0.0
    ref: tuple[np.ndarray, np.ndarray] | None = None
    disp: float = 0.0
    rot: float = 0.0

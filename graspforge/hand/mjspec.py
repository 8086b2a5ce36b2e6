"""The hand as parts of a ``mujoco.MjSpec``, and the index of the hand's elements in a compiled model.

The palm is a free body welded to the mocap body ``hand_mocap`` (set ``data.mocap_pos/quat`` to
move the wrist), or, with ``wrist="rigid"``, a child of it without a joint of its own. Every
non-coupled joint has a position actuator; coupled joints follow their master through a joint
equality. Hand bodies are gravity compensated (``gravcomp=1``) so the weld and the actuators do
not fight the hand's own weight. Contact settings: docs/hand.md.
Models that hold a hand are composed by ``graspforge.sim.builder.ModelBuilder``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import mujoco
import numpy as np

from graspforge.hand.parts import GeomSpec, LinkSpec, TipSpec
from graspforge.hand.spec import HandSpec

MOCAP_BODY = "hand_mocap"
ROOT_JOINT = "hand_root"
WRIST_WELD = "wrist_weld"
HAND_RGBA = (0.75, 0.72, 0.68, 1.0)
#: Weld data: anchor (3), relative pose (pos 3, quat wxyz 4), torque scale (1); identity relative pose.
WELD_IDENTITY = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
#: The wrist weld's (timeconst s, dampratio) and (dmin, dmax, width m, midpoint, power): those of a hand
#: contact (``Contact.solref``, ``solimp``), so the palm holds where the mocap puts it as firmly as a finger
#: holds an object. Simulate's robust labels hold under it as under the rigid wrist they were labelled with
#: (``bench/wrist.py``; docs/evaluate.md "One wrist"); a 5 ms weld at MuJoCo's default impedance let the palm
#: yield under the load and dropped 7 % of them.
WELD_SOLREF = (0.004, 1.0)
WELD_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)


def geom_name(link: str, k: int) -> str:
    """Name of the k-th geom of link ``link``."""
    return f"{link}_g{k}"


def _set_shape(geom: mujoco.MjsGeom, g: GeomSpec) -> None:
    if g.type == "capsule":
        geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        geom.fromto = [*g.start, *g.end]
        geom.size = [g.radius, 0.0, 0.0]
    elif g.type == "box":
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.pos = g.pos
        geom.size = g.half_size
    else:
        geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
        geom.pos = g.pos
        geom.size = [g.radius, 0.0, 0.0]


def _contact_bits(hand: HandSpec, link: LinkSpec, self_collision: bool | str) -> tuple[int, int]:
    """(contype, conaffinity) of ``link``'s geoms for ``add_hand``'s ``self_collision``."""
    if self_collision is True:
        return 1, 1
    if self_collision == "thumb" and link.finger:
        return (2 | 4, 1) if link.finger == hand.fingers[0] else (2, 1 | 4)
    return 2, 1


def add_hand(
    spec: mujoco.MjSpec,
    hand: HandSpec,
    *,
    palm_pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
    palm_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
    self_collision: bool | Literal["thumb"] = True,
    condim: int | None = None,
    friction: tuple[float, float, float] | None = None,
    solref: tuple[float, float] | None = None,
    solimp: tuple[float, ...] | None = None,
    wrist: Literal["weld", "rigid"] = "weld",
) -> None:
    """Add the hand (mocap body, link tree, wrist weld, couplings, actuators) to ``spec``.

    Args:
        palm_pos, palm_quat: initial wrist pose (palm frame in world; metres, (w, x, y, z)); the
            mocap body starts there too.
        self_collision: contacts between non-adjacent hand links (parent/child pairs are filtered
            by MuJoCo): True, every such pair; ``"thumb"``, only the thumb's links with the other
            fingers' links; False, none. Set via contype/conaffinity, objects keeping the default
            1/1: hand geoms contype 2, conaffinity 1 (no hand–hand pair matches) for False; for
            ``"thumb"`` the thumb's geoms add contype bit 4 and the other fingers' conaffinity bit 4.
        condim, friction, solref, solimp: override the spec's contact settings for hand geoms.
        wrist: ``"weld"``, the palm is a free body held at the mocap by a weld as stiff as a contact
            (``WELD_SOLREF``, ``WELD_SOLIMP``; it moves with the mocap's velocity, so friction carries a held
            object); ``"rigid"``, the palm is the mocap body's child, where the mocap puts it: 6 fewer dofs
            and 6 fewer constraint rows a step.
    """
    if self_collision not in (True, False, "thumb"):
        raise ValueError(f"self_collision must be True, False or 'thumb', got {self_collision!r}")
    if wrist not in ("weld", "rigid"):
        raise ValueError(f"wrist must be 'weld' or 'rigid', got {wrist!r}")
    c = hand.contact
    contact = dict(condim=condim or c.condim, friction=friction or c.friction, solref=solref or c.solref,
                   solimp=solimp or c.solimp, margin=c.margin)
    mocap = spec.worldbody.add_body(name=MOCAP_BODY, mocap=True, pos=palm_pos, quat=palm_quat)
    tips = {t.link: t for t in hand.tips}
    bodies: list[mujoco.MjsBody] = []
    for i, link in enumerate(hand.links):
        if i == 0 and wrist == "rigid":
            body = mocap.add_body(name=link.name, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0), gravcomp=1.0)
        elif i == 0:
            body = spec.worldbody.add_body(name=link.name, pos=palm_pos, quat=palm_quat, gravcomp=1.0)
            body.add_freejoint(name=ROOT_JOINT)
        else:
            body = bodies[link.parent].add_body(name=link.name, pos=link.pos, quat=link.quat, gravcomp=1.0)
        bodies.append(body)
        _fill_link(body, hand, link, _contact_bits(hand, link, self_collision), contact, tips.get(i))
    if wrist == "weld":
        spec.add_equality(name=WRIST_WELD, type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                          name1=MOCAP_BODY, name2=hand.links[0].name, data=WELD_IDENTITY, solref=WELD_SOLREF,
                          solimp=WELD_SOLIMP)
    _add_drive(spec, hand)


def _fill_link(body: mujoco.MjsBody, hand: HandSpec, link: LinkSpec, bits: tuple[int, int],
               contact: dict[str, Any], tip: TipSpec | None) -> None:
    """Give ``link``'s body its hinge joints, its geoms (contype/conaffinity ``bits``, ``contact``
    settings: condim, friction, solref, solimp, margin) and its fingertip site if it has one."""
    for j in link.joints:
        js = hand.joints[j]
        body.add_joint(name=js.name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=js.axis, range=[js.lower, js.upper],
                       limited=mujoco.mjtLimited.mjLIMITED_TRUE, damping=js.damping, armature=js.armature)
    for k, g in enumerate(link.geoms):
        geom = body.add_geom(name=geom_name(link.name, k), contype=bits[0], conaffinity=bits[1], **contact,
                             rgba=HAND_RGBA, group=1, mass=max(g.mass, 0.0))
        _set_shape(geom, g)
    if tip is not None:
        body.add_site(name=f"{tip.finger}_tip", pos=tip.pos, size=[0.003, 0.005, 0.005], group=3)


def _add_drive(spec: mujoco.MjSpec, hand: HandSpec) -> None:
    """Add the coupling equalities (joint = ratio * master) and one position actuator per actuated joint."""
    for cp in hand.couplings:
        couple = spec.add_equality(name=f"couple_{hand.joints[cp.joint].name}", type=mujoco.mjtEq.mjEQ_JOINT,
                                   name1=hand.joints[cp.joint].name, name2=hand.joints[cp.master].name,
                                   solref=[0.005, 1.0])
        couple.data[:5] = [0.0, cp.ratio, 0.0, 0.0, 0.0]  # polycoef: joint = ratio * master
    for a in hand.actuators:
        js = hand.joints[a.joint]
        act = spec.add_actuator(name=a.name, target=js.name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                                ctrlrange=[js.lower, js.upper], forcerange=[-a.force_limit, a.force_limit])
        act.set_to_position(kp=a.kp)


@dataclass(frozen=True)
class HandIndex:
    """Where the hand lives in a compiled MuJoCo model.

    qpos_adr, dof_adr: (J,) int, the 20 joints' qpos/qvel addresses in ``hand.joint_names`` order.
    actuator_ids: (A,) int, in ``hand.actuators`` order. link_body_ids: (L,) int.
    geom_link: (model.ngeom,) int, link index of each geom, -1 for non-hand geoms.
    """

    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator_ids: np.ndarray
    actuator_joint: np.ndarray  # (A,) int, joint index (into theta) each actuator drives
    palm_body_id: int
    mocap_id: int
    root_qpos_adr: int  # palm free joint: qpos[adr:adr+3] position, [adr+3:adr+7] quat (w, x, y, z); -1: rigid wrist
    link_body_ids: np.ndarray
    geom_link: np.ndarray
    tip_site_ids: np.ndarray  # (n_fingers,) int

    @classmethod
    def from_model(cls, hand: HandSpec, model: mujoco.MjModel) -> HandIndex:
        """Look the hand's names up in ``model`` (one holding ``add_hand``'s elements)."""
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in hand.joint_names]
        bodies = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in hand.link_names])
        geom_link = np.full(model.ngeom, -1, dtype=int)
        for li, b in enumerate(bodies):
            geom_link[model.geom_bodyid == b] = li
        root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, ROOT_JOINT)
        mocap_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, MOCAP_BODY)
        return cls(
            qpos_adr=model.jnt_qposadr[jid].copy(),
            dof_adr=model.jnt_dofadr[jid].copy(),
            actuator_ids=np.array(
                [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a.name) for a in hand.actuators]
            ),
            actuator_joint=np.array([a.joint for a in hand.actuators]),
            palm_body_id=int(bodies[0]),
            mocap_id=int(model.body_mocapid[mocap_body]),
            root_qpos_adr=int(model.jnt_qposadr[root]) if root >= 0 else -1,
            link_body_ids=bodies,
            geom_link=geom_link,
            tip_site_ids=np.array(
                [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{f}_tip") for f in hand.fingers]
            ),
        )

    @property
    def wrist(self) -> Literal["weld", "rigid"]:
        """How the palm is attached (``add_hand``'s ``wrist``): ``weld`` when it has a free joint of its own."""
        return "weld" if self.root_qpos_adr >= 0 else "rigid"

    def set_hand(self, model: mujoco.MjModel, data: mujoco.MjData, wrist_pos, wrist_quat, theta) -> None:
        """Place the hand: palm + mocap at the wrist pose (metres, (w, x, y, z)), joints and
        actuator targets at ``theta`` ((J,) radians)."""
        theta = np.asarray(theta, dtype=float)
        if self.root_qpos_adr >= 0:  # a welded wrist: the palm's own free joint
            data.qpos[self.root_qpos_adr:self.root_qpos_adr + 3] = wrist_pos
            data.qpos[self.root_qpos_adr + 3:self.root_qpos_adr + 7] = wrist_quat
        data.qpos[self.qpos_adr] = theta
        data.mocap_pos[self.mocap_id] = wrist_pos
        data.mocap_quat[self.mocap_id] = wrist_quat
        data.ctrl[self.actuator_ids] = theta[self.actuator_joint]

    def theta(self, data: mujoco.MjData) -> np.ndarray:
        """(J,) float64, radians: the current joint angles."""
        return data.qpos[self.qpos_adr].copy()

    def touching_links(self, model: mujoco.MjModel, data: mujoco.MjData, geom_ids) -> set[int]:
        """Indices of hand links in contact (dist < 0) with any of ``geom_ids`` (object geoms)."""
        targets = np.zeros(model.ngeom, dtype=bool)
        targets[np.asarray(list(geom_ids), dtype=int)] = True
        return set(np.flatnonzero(self.touching_mask(data, targets)).tolist())

    def touching_mask(self, data: mujoco.MjData, targets: np.ndarray) -> np.ndarray:
        """(L,) bool: which hand links are in contact (dist < 0) with a geom where ``targets``
        ((model.ngeom,) bool) is set; vectorised over ``data.contact`` (the closings' hot path)."""
        out = np.zeros(len(self.link_body_ids), dtype=bool)
        out[self.contacts_with(data, targets)[0]] = True
        return out

    def contact_links(self, targets: np.ndarray) -> list[list[int]]:
        """``contacts_with``'s rule as a table: entry [g1][g2] is the hand link of a contact between geoms g1 and
        g2 where exactly one is set in ``targets`` ((model.ngeom,) bool) and the other is a hand geom, else -1.
        Python lists: a loop over a few contacts looks them up faster than numpy calls on small arrays."""
        t1, t2 = targets[:, None], targets[None, :]
        link = np.where(t1 & ~t2, self.geom_link[None, :], np.where(t2 & ~t1, self.geom_link[:, None], -1))
        return link.tolist()

    def contacts_with(self, data: mujoco.MjData, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The penetrating contacts (dist < 0) between a hand link and a geom where ``targets``
        ((model.ngeom,) bool) is set: (n,) int hand link index and (n,) float dist (m, < 0) of each."""
        ncon = data.ncon
        if not ncon:
            return np.zeros(0, dtype=int), np.zeros(0)
        c = data.contact
        geom = c.geom[:ncon]
        g1, g2 = geom[:, 0], geom[:, 1]
        t1, t2 = targets[g1], targets[g2]
        link, dist = self.geom_link[np.where(t1, g2, g1)], c.dist[:ncon]
        keep = (t1 ^ t2) & (link >= 0) & (dist < 0)
        return link[keep], dist[keep]

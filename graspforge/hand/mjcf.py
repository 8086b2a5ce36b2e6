"""MJCF export of a HandSpec and the index of the hand's elements in a compiled MuJoCo model.

The palm is a free body welded to the mocap body ``hand_mocap`` (set ``data.mocap_pos/quat`` to
move the wrist); every non-coupled joint has a position actuator; coupled joints follow their
master through a joint equality. Hand bodies are gravity compensated (``gravcomp=1``) so the
weld and the actuators do not fight the hand's own weight. Contact settings: docs/hand.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from graspforge.hand.spec import GeomSpec, HandSpec

MOCAP_BODY = "hand_mocap"
ROOT_JOINT = "hand_root"
WRIST_WELD = "wrist_weld"
HAND_RGBA = "0.75 0.72 0.68 1"


def _f(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.atleast_1d(values))


def geom_name(link: str, k: int) -> str:
    """MJCF name of the k-th geom of link ``link``."""
    return f"{link}_g{k}"


def _geom_xml(name: str, g: GeomSpec) -> str:
    mass = f' mass="{g.mass:.9g}"' if g.mass > 0 else ' mass="0"'
    if g.type == "capsule":
        shape = f'type="capsule" fromto="{_f(g.start)} {_f(g.end)}" size="{g.radius:.9g}"'
    elif g.type == "box":
        shape = f'type="box" pos="{_f(g.pos)}" size="{_f(g.half_size)}"'
    else:
        shape = f'type="sphere" pos="{_f(g.pos)}" size="{g.radius:.9g}"'
    return f'<geom name="{name}" class="hand" {shape}{mass}/>'


def hand_mjcf(
    hand: HandSpec,
    *,
    palm_pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
    palm_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
    self_collision: bool = True,
    option: dict[str, str | float] | None = None,
    extra_assets: str = "",
    extra_worldbody: str = "",
    extra_contact: str = "",
    extra_equality: str = "",
    condim: int | None = None,
    friction: tuple[float, float, float] | None = None,
    solref: tuple[float, float] | None = None,
    solimp: tuple[float, ...] | None = None,
    model_name: str | None = None,
) -> str:
    """The hand as a MuJoCo MJCF document.

    Args:
        palm_pos, palm_quat: initial wrist pose (palm frame in world; metres, (w, x, y, z)); the
            mocap body starts there too.
        self_collision: keep contacts between non-adjacent hand links (parent/child pairs are
            filtered by MuJoCo); False turns hand–hand contacts off via contype/conaffinity
            (hand geoms: contype 2, conaffinity 1; objects keep the default 1/1).
        option: attributes of ``<option>`` overriding the defaults (timestep 0.002,
            implicitfast integrator, the spec's friction cone, impratio 10).
        extra_assets, extra_worldbody, extra_contact, extra_equality: raw MJCF inserted into
            ``<asset>``, ``<worldbody>``, ``<contact>`` and ``<equality>`` (objects, table, cameras).
        condim, friction, solref, solimp: override the spec's contact settings for hand geoms.
    """
    c = hand.contact
    opts: dict[str, str | float] = {"timestep": 0.002, "integrator": "implicitfast", "cone": c.cone, "impratio": 10}
    opts.update(option or {})
    opt_xml = " ".join(f"{k}={quoteattr(str(v))}" for k, v in opts.items())
    contype, conaffinity = (1, 1) if self_collision else (2, 1)
    geom_default = (
        f'<geom contype="{contype}" conaffinity="{conaffinity}" condim="{condim or c.condim}" '
        f'friction="{_f(friction or c.friction)}" solref="{_f(solref or c.solref)}" '
        f'solimp="{_f(solimp or c.solimp)}" margin="{c.margin:.9g}" rgba="{HAND_RGBA}" group="1"/>'
    )

    children: dict[int, list[int]] = {}
    for i, link in enumerate(hand.links):
        children.setdefault(link.parent, []).append(i)
    tips = {t.link: t for t in hand.tips}

    def body(i: int, indent: str) -> list[str]:
        link = hand.links[i]
        lines = []
        if i == 0:
            lines.append(f'{indent}<body name="{link.name}" pos="{_f(palm_pos)}" quat="{_f(palm_quat)}" gravcomp="1">')
            lines.append(f'{indent}  <freejoint name="{ROOT_JOINT}"/>')
        else:
            lines.append(f'{indent}<body name="{link.name}" pos="{_f(link.pos)}" quat="{_f(link.quat)}" gravcomp="1">')
        for j in link.joints:
            js = hand.joints[j]
            lines.append(
                f'{indent}  <joint name="{js.name}" class="hand" axis="{_f(js.axis)}" '
                f'range="{js.lower:.9g} {js.upper:.9g}" damping="{js.damping:.9g}" armature="{js.armature:.9g}"/>'
            )
        for k, g in enumerate(link.geoms):
            lines.append(f"{indent}  {_geom_xml(geom_name(link.name, k), g)}")
        if i in tips:
            lines.append(f'{indent}  <site name="{tips[i].finger}_tip" pos="{_f(tips[i].pos)}" size="0.003" group="3"/>')
        for ch in children.get(i, []):
            lines.extend(body(ch, indent + "  "))
        lines.append(f"{indent}</body>")
        return lines

    equalities = [
        f'<weld name="{WRIST_WELD}" body1="{MOCAP_BODY}" body2="{hand.links[0].name}" '
        f'relpose="0 0 0 1 0 0 0" solref="0.005 1"/>'
    ]
    for cp in hand.couplings:
        equalities.append(
            f'<joint name="couple_{hand.joints[cp.joint].name}" joint1="{hand.joints[cp.joint].name}" '
            f'joint2="{hand.joints[cp.master].name}" polycoef="0 {cp.ratio:.9g} 0 0 0" solref="0.005 1"/>'
        )
    actuators = []
    for a in hand.actuators:
        js = hand.joints[a.joint]
        actuators.append(
            f'<position name="{a.name}" joint="{js.name}" kp="{a.kp:.9g}" ctrlrange="{js.lower:.9g} {js.upper:.9g}" '
            f'forcerange="{-a.force_limit:.9g} {a.force_limit:.9g}"/>'
        )
    xml = [
        f'<mujoco model="{model_name or hand.name}">',
        '  <compiler angle="radian" autolimits="true"/>',
        f"  <option {opt_xml}/>",
        '  <visual><global offwidth="1280" offheight="960"/></visual>',
        "  <default>",
        f'    <default class="hand">{geom_default}<joint type="hinge" limited="true"/></default>',
        "  </default>",
        f"  <asset>{extra_assets}</asset>",
        "  <worldbody>",
        '    <light name="hand_light" pos="0.3 0.3 0.6" dir="-0.5 -0.5 -1" directional="true"/>',
        f'    <body name="{MOCAP_BODY}" mocap="true" pos="{_f(palm_pos)}" quat="{_f(palm_quat)}"/>',
        *body(0, "    "),
        f"    {extra_worldbody}",
        "  </worldbody>",
        f"  <contact>{extra_contact}</contact>",
        "  <equality>",
        *(f"    {e}" for e in equalities),
        f"    {extra_equality}",
        "  </equality>",
        "  <actuator>",
        *(f"    {a}" for a in actuators),
        "  </actuator>",
        "</mujoco>",
    ]
    return "\n".join(xml) + "\n"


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
    root_qpos_adr: int  # palm free joint: qpos[adr:adr+3] position, [adr+3:adr+7] quat (w, x, y, z)
    link_body_ids: np.ndarray
    geom_link: np.ndarray
    tip_site_ids: np.ndarray  # (n_fingers,) int

    @classmethod
    def from_model(cls, hand: HandSpec, model: mujoco.MjModel) -> "HandIndex":
        """Look the hand's names up in ``model`` (built by ``hand_mjcf``)."""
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
            actuator_ids=np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a.name) for a in hand.actuators]),
            actuator_joint=np.array([a.joint for a in hand.actuators]),
            palm_body_id=int(bodies[0]),
            mocap_id=int(model.body_mocapid[mocap_body]),
            root_qpos_adr=int(model.jnt_qposadr[root]),
            link_body_ids=bodies,
            geom_link=geom_link,
            tip_site_ids=np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{f}_tip") for f in hand.fingers]),
        )

    def set_hand(self, model: mujoco.MjModel, data: mujoco.MjData, wrist_pos, wrist_quat, theta) -> None:
        """Place the hand: palm + mocap at the wrist pose (metres, (w, x, y, z)), joints and
        actuator targets at ``theta`` ((J,) radians)."""
        theta = np.asarray(theta, dtype=float)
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
        targets = set(int(g) for g in geom_ids)
        out: set[int] = set()
        for con in data.contact[: data.ncon]:
            g1, g2 = int(con.geom1), int(con.geom2)
            if con.dist >= 0:
                continue
            if g1 in targets and self.geom_link[g2] >= 0:
                out.add(int(self.geom_link[g2]))
            elif g2 in targets and self.geom_link[g1] >= 0:
                out.add(int(self.geom_link[g1]))
        return out

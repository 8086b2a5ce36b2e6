"""The MuJoCo model of one hand + one object for the grasp protocol (stage-agnostic).

The world frame *is* the object frame: the object's free body starts at the origin with
identity orientation, so candidate wrist poses (object frame) are used as they are. The
object is a free body with one mesh geom per convex part; the weld equality
``object_fix`` (object to world) holds it static while the hand closes and is switched
off to release it. Object geoms carry ``priority=1`` so hand–object contacts use the
object's friction (MuJoCo otherwise takes the larger of the two).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from graspforge.errors import InvalidInputError
from graspforge.hand import HandIndex, HandSpec, hand_mjcf
from graspforge.sim.protocol import Protocol

OBJECT_BODY = "object"
OBJECT_JOINT = "object_root"
OBJECT_FIX = "object_fix"


@dataclass(frozen=True)
class SimObject:
    """The physical object, in the object frame (origin at the centre of mass).

    ``parts``: convex parts, each (n_i, 3) float m (at most 32 parts, each >= 4 points);
    ``mass`` kg; ``inertia`` (6,) kg m^2 about the COM (ixx, iyy, izz, ixy, ixz, iyz);
    ``friction``: sliding friction coefficient of the object's surface.
    """

    id: str
    parts: tuple[np.ndarray, ...]
    mass: float
    inertia: np.ndarray
    friction: float

    @classmethod
    def from_record(cls, record: Any) -> "SimObject":
        """From an object-library record (``graspforge.objectlib.types.ObjectRecord``)."""
        return cls(id=record.id, parts=tuple(np.asarray(p, dtype=float) for p in record.parts),
                   mass=float(record.mass), inertia=np.asarray(record.inertia, dtype=float),
                   friction=float(record.friction))

    @classmethod
    def from_mesh(cls, object_id: str, mesh: Any, *, density: float, friction: float) -> "SimObject":
        """From a convex ``trimesh.Trimesh`` (moved so its COM is the origin); tests and benches."""
        mesh = mesh.copy()
        mesh.apply_translation(-mesh.center_mass)
        mesh.density = density
        t = mesh.moment_inertia
        inertia = np.array([t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2]])
        return cls(object_id, (np.asarray(mesh.vertices, dtype=float),), float(mesh.mass), inertia, friction)

    def check(self) -> None:
        """InvalidInputError when the object cannot be simulated."""
        if not 1 <= len(self.parts) <= 32:
            raise InvalidInputError(f"object '{self.id}': {len(self.parts)} convex parts (allowed 1-32)")
        if any(len(p) < 4 or not np.isfinite(p).all() for p in self.parts):
            raise InvalidInputError(f"object '{self.id}': a convex part has < 4 points or non-finite coordinates")
        if not (self.mass > 0 and np.isfinite(self.inertia).all() and self.friction > 0):
            raise InvalidInputError(f"object '{self.id}': mass, inertia and friction must be positive and finite")


def _f(values: Any) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.ravel(values))


def object_mjcf(obj: SimObject, protocol: Protocol) -> tuple[str, str, str]:
    """(assets, worldbody, equality) MJCF snippets of ``obj`` as a free, weldable body."""
    c = protocol.contact
    friction = protocol.object_friction if protocol.object_friction is not None else obj.friction
    assets = "".join(f'<mesh name="{obj.id}_p{i}" vertex="{_f(p)}"/>' for i, p in enumerate(obj.parts))
    geoms = "".join(
        f'<geom name="object_g{i}" type="mesh" mesh="{obj.id}_p{i}" priority="1" condim="{c.condim}" '
        f'friction="{friction:.9g} {c.torsional_friction:.9g} {c.rolling_friction:.9g}" '
        f'solref="{_f(c.solref)}" solimp="{_f(c.solimp)}" rgba="0.3 0.5 0.8 1"/>'
        for i in range(len(obj.parts))
    )
    body = (
        f'<body name="{OBJECT_BODY}"><freejoint name="{OBJECT_JOINT}"/>'
        f'<inertial pos="0 0 0" mass="{obj.mass:.9g}" fullinertia="{_f(obj.inertia)}"/>{geoms}</body>'
    )
    equality = f'<weld name="{OBJECT_FIX}" body1="{OBJECT_BODY}" relpose="0 0 0 1 0 0 0" solref="{_f(c.solref)}"/>'
    return assets, body, equality


def grasp_mjcf(hand: HandSpec, obj: SimObject, protocol: Protocol) -> str:
    """The MJCF document of ``hand`` and ``obj`` under ``protocol`` (see module docstring)."""
    c, p = protocol.contact, protocol.physics
    assets, body, equality = object_mjcf(obj, protocol)
    option = {"timestep": p.timestep, "integrator": p.integrator, "cone": p.cone, "impratio": p.impratio,
              "solver": p.solver, "iterations": p.iterations, "ls_iterations": p.ls_iterations,
              "tolerance": p.tolerance, "gravity": _f(protocol.gravity)}
    xml = hand_mjcf(
        hand, self_collision=protocol.hand_self_collision, option=option, extra_assets=assets,
        extra_worldbody=body, extra_equality=equality, condim=c.condim,
        friction=(c.hand_friction, c.torsional_friction, c.rolling_friction), solref=c.solref, solimp=c.solimp,
        model_name=f"grasp_{obj.id}",
    )
    flags = " ".join(f'{k}="{v}"' for k, v in sorted(p.flags.items()))
    if not flags:
        return xml
    start = xml.index("<option ")
    end = xml.index("/>", start)
    return f"{xml[:end]}><flag {flags}/></option>{xml[end + 2:]}"


@dataclass
class GraspModel:
    """A compiled hand + object model and where its parts live.

    ``object_qpos_adr``: object free joint qpos address (pos 3, quat wxyz 4);
    ``object_dof_adr``: its qvel address (lin 3 world, ang 3 body); ``object_geoms``: (G,) int;
    ``fix_eq``: id of the ``object_fix`` weld; ``gravity``: (3,) m/s^2, object (= world) frame.
    """

    hand: HandSpec
    model: mujoco.MjModel
    index: HandIndex
    object_body: int
    object_qpos_adr: int
    object_dof_adr: int
    object_geoms: np.ndarray
    fix_eq: int
    gravity: np.ndarray
    xml: str

    @classmethod
    def build(cls, hand: HandSpec, obj: SimObject, protocol: Protocol) -> "GraspModel":
        """Compile the model of ``hand`` grasping ``obj`` (InvalidInputError if MuJoCo rejects it)."""
        obj.check()
        xml = grasp_mjcf(hand, obj, protocol)
        try:
            model = mujoco.MjModel.from_xml_string(xml)
        except ValueError as exc:
            raise InvalidInputError(f"object '{obj.id}': MuJoCo cannot compile the grasp model ({exc})") from None
        _scale_actuators(hand, model, protocol)
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, OBJECT_JOINT)
        return cls(
            hand=hand, model=model, index=HandIndex.from_model(hand, model), object_body=body,
            object_qpos_adr=int(model.jnt_qposadr[joint]), object_dof_adr=int(model.jnt_dofadr[joint]),
            object_geoms=np.flatnonzero(model.geom_bodyid == body),
            fix_eq=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, OBJECT_FIX),
            gravity=model.opt.gravity.copy(), xml=xml,
        )


def _scale_actuators(hand: HandSpec, model: mujoco.MjModel, protocol: Protocol) -> None:
    """Apply the protocol's gain and force-limit scales to the hand's position actuators."""
    a = protocol.actuators
    for spec in hand.actuators:
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, spec.name)
        kp = spec.kp * a.kp_scale
        model.actuator_gainprm[i, 0] = kp
        model.actuator_biasprm[i, 1] = -kp
        model.actuator_forcerange[i] = np.array([-1.0, 1.0]) * spec.force_limit * a.force_limit_scale


def actuator_table(hand: HandSpec, protocol: Protocol) -> dict[str, dict[str, float]]:
    """The effective gain (N·m/rad) and torque limit (N·m) of every actuator, for the manifest."""
    a = protocol.actuators
    return {s.name: {"kp": s.kp * a.kp_scale, "force_limit": s.force_limit * a.force_limit_scale}
            for s in hand.actuators}

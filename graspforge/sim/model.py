"""The MuJoCo model of one hand + one object for the grasp protocol (stage-agnostic).

The world frame *is* the object frame: the object's free body starts at the origin with
identity orientation, so candidate wrist poses (object frame) are used as they are. The
palm is rigid on the mocap body (no dofs of its own: the hand does not move in the protocol). The
object is a free body with one mesh geom per convex part; the weld equality
``object_fix`` (object to world) holds it static while the hand closes and is switched
off to release it. Object geoms carry ``priority=1`` so hand–object contacts use the
object's friction (MuJoCo otherwise takes the larger of the two). The model is composed
by ``graspforge.sim.builder.ModelBuilder``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

from graspforge.hand import HandIndex, HandSpec
from graspforge.sim.builder import ModelBuilder, SimObject
from graspforge.sim.protocol import Protocol

OBJECT_BODY = "object"
OBJECT_JOINT = f"{OBJECT_BODY}_root"
OBJECT_FIX = "object_fix"
#: How every grasp model attaches the palm (``graspforge.hand.add_hand``'s ``wrist``): the mocap body's child,
#: where the mocap puts it, yielding to nothing. simulate labels with it and evaluate executes with it.
WRIST: Literal["rigid", "weld"] = "rigid"


def grasp_builder(hand: HandSpec, obj: SimObject, protocol: Protocol, *,
                  wrist: Literal["rigid", "weld"] = WRIST) -> ModelBuilder:
    """The builder holding ``hand`` and ``obj`` under ``protocol`` (see module docstring), not compiled;
    ``wrist``: how the palm is attached (``WRIST``; ``bench/wrist.py`` re-runs labels with another)."""
    builder = ModelBuilder(f"grasp_{obj.id}", physics=protocol.physics, gravity=protocol.gravity,
                           contact=protocol.contact)
    builder.spec.option.noslip_iterations = protocol.noslip_iterations
    builder.add_hand(hand, self_collision=protocol.hand_self_collision, wrist=wrist)
    builder.add_object(obj, name=OBJECT_BODY, friction=protocol.object_friction, weld=OBJECT_FIX)
    return builder


@dataclass
class GraspModel:
    """A compiled hand + object model and where its parts live.

    ``object_qpos_adr``: object free joint qpos address (pos 3, quat wxyz 4);
    ``object_dof_adr``: its qvel address (lin 3 world, ang 3 body); ``object_geoms``: (G,) int;
    ``fix_eq``: id of the ``object_fix`` weld; ``gravity``: (3,) m/s^2, object (= world) frame;
    ``spec``: the MjSpec it was compiled from (``spec.to_xml()`` exports it).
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
    spec: mujoco.MjSpec

    @classmethod
    def build(cls, hand: HandSpec, obj: SimObject, protocol: Protocol, *,
              wrist: Literal["rigid", "weld"] = WRIST) -> GraspModel:
        """Compile the model of ``hand`` grasping ``obj`` (InvalidInputError if MuJoCo rejects it)."""
        builder = grasp_builder(hand, obj, protocol, wrist=wrist)
        model = builder.compile()
        scale_actuators(hand, model, protocol)
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, OBJECT_JOINT)
        return cls(
            hand=hand, model=model, index=HandIndex.from_model(hand, model), object_body=body,
            object_qpos_adr=int(model.jnt_qposadr[joint]), object_dof_adr=int(model.jnt_dofadr[joint]),
            object_geoms=np.flatnonzero(model.geom_bodyid == body),
            fix_eq=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, OBJECT_FIX),
            gravity=model.opt.gravity.copy(), spec=builder.spec,
        )


def scale_actuators(hand: HandSpec, model: mujoco.MjModel, protocol: Protocol) -> None:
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

"""Cheap queries of a grasp model's state that the protocol makes every ``phases.check_steps`` steps:
invalid physics, the object's pose relative to the palm, its motion since a reference pose, rest."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from graspforge.sim.model import GraspModel

#: MuJoCo warnings that make a candidate's physics untrustworthy (NaN/inf state or acceleration,
#: or a full contact/constraint buffer).
UNSTABLE_WARNINGS = np.array([mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                              mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_CONTACTFULL,
                              mujoco.mjtWarning.mjWARN_CNSTRFULL], dtype=int)

#: The object's pose in the palm frame: COM position (3,) m and rotation (3, 3).
Pose = tuple[np.ndarray, np.ndarray]


class UnstablePhysics(Exception):
    """Raised by ``ObjectMotion.check`` when the physics became invalid (caught per candidate)."""


class ObjectMotion:
    """The queries on one ``GraspModel``'s ``data``, through views made once; ``rest_speed_m_s`` and
    ``rest_angular_speed_rad_s`` bound the object's speeds at rest."""

    def __init__(self, gm: GraspModel, data: mujoco.MjData, rest_speed_m_s: float,
                 rest_angular_speed_rad_s: float) -> None:
        self._warnings, self._qpos, self._qvel = data.warning.number, data.qpos, data.qvel
        self._unstable_mask = np.isin(np.arange(len(self._warnings)), UNSTABLE_WARNINGS).astype(self._warnings.dtype)
        self._xpos, self._xmat = data.xpos, data.xmat
        self._palm, self._obj, self._ov = gm.index.palm_body_id, gm.object_body, gm.object_dof_adr
        self._rest_speed, self._rest_angular_speed = rest_speed_m_s, rest_angular_speed_rad_s

    def check(self) -> None:
        """Raise ``UnstablePhysics`` on an unstable warning or a non-finite qpos."""
        # a NaN/inf anywhere in qpos makes the sum non-finite (so does a runaway, which is as unstable)
        if self._warnings @ self._unstable_mask or not math.isfinite(self._qpos.sum()):
            raise UnstablePhysics

    def relative(self) -> Pose:
        """The object's COM position (3,) m and rotation (3, 3) in the palm frame."""
        rp = self._xmat[self._palm].reshape(3, 3)
        ro = self._xmat[self._obj].reshape(3, 3)
        return rp.T @ (self._xpos[self._obj] - self._xpos[self._palm]), rp.T @ ro

    def moved(self, ref: Pose) -> tuple[float, float]:
        """Displacement (m) and rotation angle (rad) of the object relative to the palm since ``ref``."""
        pos, rot = self.relative()
        cos = (float(np.vdot(ref[1], rot)) - 1.0) / 2.0  # trace(ref^T rot) = sum(ref * rot)
        move = pos - ref[0]
        return math.sqrt(move @ move), math.acos(min(1.0, max(-1.0, cos)))  # sqrt of the dot: np.linalg.norm

    def at_rest(self) -> bool:
        """Whether the object's speed and angular speed are below the rest speeds."""
        v = self._qvel[self._ov:self._ov + 6]
        lin, ang = v[:3], v[3:]
        return bool(math.sqrt(lin @ lin) < self._rest_speed and math.sqrt(ang @ ang) < self._rest_angular_speed)

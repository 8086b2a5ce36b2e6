"""The fingers' closing control on one hand model: the kinematic closing and its press (simulate's), and
the actuator ramp (evaluate's ``execution.closing: ramp``)."""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np

from graspforge.hand import HandIndex, HandSpec
from graspforge.sim.protocol import Phases


class FingerCloser:
    """The closing control, shared by simulate and evaluate. ``close``, the ramp (evaluate's
    ``execution.closing: ramp``): the actuator targets ramp linearly from the open to the close pose, then
    the fingers get at most the settle time to come to rest. ``close_kinematic`` then ``press`` (simulate's
    closing): the joints move without dynamics until just short of ``contact_geoms``, then press toward
    the close pose."""

    def __init__(self, hand: HandSpec, model: mujoco.MjModel, index: HandIndex, phases: Phases,
                 contact_geoms: np.ndarray) -> None:
        self.hand, self.index, self.phases = hand, index, phases
        # per actuator, the links whose contact blocks its joint (its own link and every link after it)
        self.object_mask = np.zeros(model.ngeom, dtype=bool)  # (ngeom,) bool: the contact geoms
        self.object_mask[contact_geoms] = True
        self._pair_link = index.contact_links(self.object_mask)  # [g1][g2]: the hand link touching, or -1
        joint_link = {j: li for li, link in enumerate(hand.links) for j in link.joints}
        blocks = np.zeros((len(index.actuator_joint), len(hand.links)), dtype=bool)
        for a, j in enumerate(index.actuator_joint):
            li = joint_link[int(j)]
            for lj in range(len(hand.links)):
                k = lj
                while k > 0 and k != li:
                    k = hand.links[k].parent
                blocks[a, lj] = k == li
        self._blocked_by = [np.flatnonzero(blocks[:, li]).tolist() for li in range(len(hand.links))]
        self._act_qpos = index.qpos_adr[index.actuator_joint]
        # the kinematic closing's joints: the actuated ones, then the coupled ones (each the ratio times its
        # master, an actuated joint: the index of its actuator)
        actuator_of = {int(j): a for a, j in enumerate(index.actuator_joint)}
        self._coupled_master = np.array([actuator_of[c.master] for c in hand.couplings], dtype=int)
        self._coupled_ratio = np.array([c.ratio for c in hand.couplings], dtype=float)
        self._closing_qpos = np.concatenate([self._act_qpos, index.qpos_adr[[c.joint for c in hand.couplings]]])
        self._closing_actuator = np.concatenate([np.arange(len(self._act_qpos)), self._coupled_master])
        fingers = sorted({link.finger for link in hand.links if link.finger})
        #: (F, L) bool: the links of each finger (the palm is on none).
        self._finger_links = np.array([[link.finger == f for link in hand.links] for f in fingers], dtype=bool)

    def close(self, data: mujoco.MjData, theta_open: np.ndarray, theta_close: np.ndarray, ramp_steps: int,
              settle_steps: int, step: Callable[[int], None]) -> None:
        """Close from ``theta_open`` toward ``theta_close`` ((J,) rad): ``ramp_steps`` of ramp, then at most
        ``settle_steps`` until every finger joint is slower than ``phases.settle_joint_speed``; ``step(n)``
        runs n steps (and any checks), ``phases.check_steps`` at a time."""
        idx, k = self.index, self.phases.check_steps
        ctrl_open, ctrl_close = theta_open[idx.actuator_joint], theta_close[idx.actuator_joint]
        done, end = 0, ramp_steps + settle_steps
        while done < end:
            n = min(k, end - done)
            if done < ramp_steps:
                n = min(n, ramp_steps - done)
                alpha = (done + n) / ramp_steps
                data.ctrl[idx.actuator_ids] = ctrl_open + alpha * (ctrl_close - ctrl_open)
            elif np.abs(data.qvel[idx.dof_adr]).max() < self.phases.settle_joint_speed:
                break
            step(n)
            done += n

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
        # per actuator, as Python lists (a few dozen steps of 15 values: cheaper than numpy calls): the steps
        # done (of n) and the stride (0 once it has stopped)
        at, stride = [0] * len(span), [min(self.COARSE, n)] * len(span)
        touched = np.zeros(len(self.hand.links), dtype=bool)
        pair_link, blocked_by = self._pair_link, self._blocked_by
        kinematics, collision = mujoco.mj_kinematics, mujoco.mj_collision
        # every joint's angle at each of the n + 1 steps, the coupled ones following their masters: (n + 1, A + C)
        actuated = np.arange(n + 1)[:, None] * (span / n) + ctrl_open
        table = np.hstack([actuated, self._coupled_ratio * actuated[:, self._coupled_master]])
        adr, columns, source = self._closing_qpos, np.arange(table.shape[1]), self._closing_actuator

        def pose(steps: list[int]) -> None:  # the actuated joints ``steps`` of n along, the coupled ones following
            qpos[adr] = table[np.array(steps)[source], columns]
            kinematics(model, data)

        while True:
            trial = [a + s if a + s < n else n for a, s in zip(at, stride)]
            pose(trial)
            collision(model, data)
            if data.ncon:  # most steps touch nothing
                contact, blocked = data.contact, set()
                for (g1, g2), dist in zip(contact.geom.tolist(), contact.dist.tolist()):
                    link = pair_link[g1][g2]
                    if dist < 0 and link >= 0:
                        touched[link] = True
                        blocked.update(blocked_by[link])
                for a in blocked:
                    if stride[a]:
                        trial[a] = at[a]  # back to the last pose before the touch
                        stride[a] = 0 if stride[a] == 1 else 1  # 0: stopped one step short
            at = trial
            stride = [0 if a >= n else s for a, s in zip(at, stride)]
            if not any(stride):
                break
        pose(at)
        return touched

    #: Steps the kinematic closing advances at once until a joint's finger touches.
    COARSE = 4

    def can_touch(self, touched: np.ndarray, key_links: list[set[int]]) -> bool:
        """Whether the press after a kinematic closing that touched ``touched`` ((L,) bool) may bring a link of
        every key-link group to the object: a group needs a link that touched or a link on a finger that
        touched. A finger that touched nothing ended at the close pose, the press's target; only the weld's
        give (the object pushed a few mm by the other fingers) lets it touch in the press, rarely."""
        reach = touched | self._finger_links[(self._finger_links & touched).any(axis=1)].any(axis=0)
        return all(reach[list(group)].any() for group in key_links)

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

"""Numpy forward kinematics of a HandSpec (link world poses), used by FCL and tests.

The same chain as the MJCF and the torch layer: link i's frame is
``T_parent @ Trans(pos) @ Rot(quat) @ Rot(axis_1, theta_1) @ Rot(axis_2, theta_2) ...``.
"""

from __future__ import annotations

import functools

import numpy as np

from graspforge.core.transforms import matrix_to_quat, quat_to_matrix  # noqa: F401 (used by callers)
from graspforge.hand.spec import HandSpec


def axis_angle_matrix(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation about unit ``axis`` (3,) by ``angle`` (...,) radians → (..., 3, 3)."""
    a = np.asarray(axis, dtype=float)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    angle = np.asarray(angle, dtype=float)[..., None, None]
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def forward_kinematics(
    hand: HandSpec, wrist_pos: np.ndarray, wrist_quat: np.ndarray, theta: np.ndarray
) -> np.ndarray:
    """Link world frames.

    Args:
        wrist_pos: (..., 3) float, metres, world frame: the palm frame's origin.
        wrist_quat: (..., 4) float, (w, x, y, z), world frame: the palm frame's orientation.
        theta: (..., J) float, radians, in ``hand.joint_names`` order (used as given: apply
            ``hand.couple`` first to enforce couplings).

    Returns:
        (..., L, 4, 4) float64 homogeneous transforms link → world, in ``hand.link_names`` order.
    """
    wrist_pos = np.asarray(wrist_pos, dtype=float)
    theta = np.asarray(theta, dtype=float)
    batch = np.broadcast_shapes(wrist_pos.shape[:-1], np.shape(wrist_quat)[:-1], theta.shape[:-1])
    root = np.zeros(batch + (4, 4))
    root[..., :3, :3] = quat_to_matrix(wrist_quat)
    root[..., :3, 3] = wrist_pos
    root[..., 3, 3] = 1.0
    frames = [root]
    for link in hand.links[1:]:
        t = frames[link.parent] @ _link_transform(tuple(link.pos), tuple(link.quat))
        for j in link.joints:
            rot = np.zeros(batch + (4, 4))
            rot[..., :3, :3] = axis_angle_matrix(np.asarray(hand.joints[j].axis), theta[..., j])
            rot[..., 3, 3] = 1.0
            t = t @ rot
        frames.append(np.broadcast_to(t, batch + (4, 4)))
    return np.stack(frames, axis=-3)


@functools.lru_cache(maxsize=256)
def _link_transform(pos: tuple[float, ...], quat: tuple[float, ...]) -> np.ndarray:
    """(4, 4) read-only: a link's fixed transform in its parent's frame (``pos`` m, ``quat`` wxyz)."""
    local = np.eye(4)
    local[:3, :3] = quat_to_matrix(np.asarray(quat))
    local[:3, 3] = pos
    local.flags.writeable = False
    return local


def tip_positions(hand: HandSpec, frames: np.ndarray) -> np.ndarray:
    """Fingertip points from link frames (..., L, 4, 4) → (..., n_fingers, 3), metres, same frame."""
    pts = [frames[..., t.link, :3, :3] @ np.asarray(t.pos) + frames[..., t.link, :3, 3] for t in hand.tips]
    return np.stack(pts, axis=-2)

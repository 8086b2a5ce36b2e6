"""Numpy forward kinematics of a HandSpec (link world poses), used by FCL and tests.

The same chain as the MJCF and the torch layer: link i's frame is
``T_parent @ Trans(pos) @ Rot(quat) @ Rot(axis_1, theta_1) @ Rot(axis_2, theta_2) ...``.
"""

from __future__ import annotations

import numpy as np

from graspforge.hand.spec import HandSpec


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """(..., 4) quaternion (w, x, y, z), normalised here → (..., 3, 3) rotation matrix."""
    q = np.asarray(quat, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def matrix_to_quat(mat: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrix → (..., 4) quaternion (w, x, y, z) with w >= 0."""
    m = np.asarray(mat, dtype=float)
    flat = m.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for k, r in enumerate(flat):
        t = np.trace(r)
        if t > 0:
            s = 2.0 * np.sqrt(1.0 + t)
            q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
        else:
            i = int(np.argmax(np.diag(r)))
            j, k2 = (i + 1) % 3, (i + 2) % 3
            s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k2, k2])
            q = [0.0, 0.0, 0.0, 0.0]
            q[0] = (r[k2, j] - r[j, k2]) / s
            q[1 + i] = 0.25 * s
            q[1 + j] = (r[j, i] + r[i, j]) / s
            q[1 + k2] = (r[k2, i] + r[i, k2]) / s
        q = np.asarray(q)
        out[k] = q if q[0] >= 0 else -q
    return out.reshape(m.shape[:-2] + (4,))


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
        local = np.eye(4)
        local[:3, :3] = quat_to_matrix(np.asarray(link.quat))
        local[:3, 3] = link.pos
        t = frames[link.parent] @ local
        for j in link.joints:
            rot = np.zeros(batch + (4, 4))
            rot[..., :3, :3] = axis_angle_matrix(np.asarray(hand.joints[j].axis), theta[..., j])
            rot[..., 3, 3] = 1.0
            t = t @ rot
        frames.append(np.broadcast_to(t, batch + (4, 4)))
    return np.stack(frames, axis=-3)


def tip_positions(hand: HandSpec, frames: np.ndarray) -> np.ndarray:
    """Fingertip points from link frames (..., L, 4, 4) → (..., n_fingers, 3), metres, same frame."""
    pts = [frames[..., t.link, :3, :3] @ np.asarray(t.pos) + frames[..., t.link, :3, 3] for t in hand.tips]
    return np.stack(pts, axis=-2)

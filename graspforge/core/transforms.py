"""Rotations in the project's convention: quaternions (w, x, y, z), scalar first, via scipy.

One place for conversions, so MuJoCo (wxyz), FCL, the hand and the object library agree.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """(..., 4) quaternion (w, x, y, z), normalised here → (..., 3, 3) float64 rotation matrix."""
    q = np.asarray(quat, dtype=float)
    return Rotation.from_quat(q.reshape(-1, 4), scalar_first=True).as_matrix().reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat(mat: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrix → (..., 4) float64 unit quaternion (w, x, y, z) with w >= 0."""
    m = np.asarray(mat, dtype=float)
    q = Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat(canonical=True, scalar_first=True)
    return q.reshape(m.shape[:-2] + (4,))


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 4) Hamilton product ``a b`` of quaternions (w, x, y, z): rotation ``b`` applied in the frame of ``a``."""
    ra = Rotation.from_quat(np.asarray(a, dtype=float), scalar_first=True)
    return (ra * Rotation.from_quat(np.asarray(b, dtype=float), scalar_first=True)).as_quat(scalar_first=True)


def rpy_to_quat(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (3,) radians, ``R = Rz(yaw) Ry(pitch) Rx(roll)`` → (4,) (w, x, y, z)."""
    return Rotation.from_euler("xyz", np.asarray(rpy, dtype=float)).as_quat(canonical=True, scalar_first=True)

"""The hand against an observed point cloud: which predicted grasps' approach drives the open hand into it.

A model sees the scene only as points, so it cannot ask ``SceneCollider`` (meshes, FCL) whether a grasp is
reachable. ``CloudCollider`` asks the points instead: at poses along the straight approach from the
pre-grasp to the wrist pose, the open hand's primitives (the hand spec's capsules, boxes and spheres, as
MuJoCo's model has them) must hold no observed point deeper than ``depth_m`` inside them, and must not reach
below the table top by more than that. An observed point lies on a surface, so a point that deep inside a
primitive means the primitive is at least that deep in what the point belongs to. What the camera does not
see is not checked. Units: metres, world frame, quaternions (w, x, y, z).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from graspforge.core.transforms import quat_to_matrix
from graspforge.hand.scene_collision import HandPrimitives
from graspforge.hand.spec import HandSpec


class CloudCollider(HandPrimitives):
    """The hand's primitives against the observed ``points`` (N, 3) m world and the table top at
    ``table_top_z`` (None: no table; the points still count)."""

    def __init__(self, hand: HandSpec, points: np.ndarray, table_top_z: float | None) -> None:
        super().__init__(hand, table_top_z=table_top_z)
        self.points = np.asarray(points, dtype=np.float64)
        self.tree = cKDTree(self.points)
        # each primitive's bounding radius about its centre
        self._reach = np.where(self._kind == "capsule", self._seg_half + self._radius,
                               np.where(self._kind == "box", np.linalg.norm(self._half, axis=1), self._radius))

    def hits(self, t: np.ndarray, depth_m: float) -> np.ndarray:
        """(M,) bool: which of M configurations (primitive world transforms ``t`` (M, P, 4, 4),
        ``primitive_transforms``) hold an observed point deeper than ``depth_m`` inside a primitive, or reach
        more than ``depth_m`` below the table top."""
        m, p = t.shape[:2]
        hit = np.zeros(m, dtype=bool)
        if self.table_top_z is not None:
            hit |= self._below_table(t + _lift(depth_m)).any(axis=1)  # raised by depth_m: still below the top
        flat = t.reshape(m * p, 4, 4)
        near = self.tree.query_ball_point(flat[:, :3, 3], r=np.tile(self._reach, m))
        counts = np.fromiter((len(n) for n in near), dtype=np.int64, count=len(near))
        if not counts.sum():
            return hit
        owner = np.repeat(np.arange(m * p), counts)  # (K,) the (configuration, primitive) of each near point
        rows = np.concatenate([np.asarray(n, dtype=np.int64) for n in near if len(n)])
        rot, centre = flat[owner, :3, :3], flat[owner, :3, 3]
        local = np.einsum("kji,kj->ki", rot, self.points[rows] - centre)  # R^T (x - c): the primitive's frame
        prim = owner % p
        inside = self._signed_distance(local, prim) < -depth_m
        hit |= np.bincount(owner[inside] // p, minlength=m) > 0
        return hit

    def _signed_distance(self, local: np.ndarray, prim: np.ndarray) -> np.ndarray:
        """(K,) m signed distance of points ``local`` (K, 3), each in its primitive ``prim``'s (K,) frame."""
        kind, radius = self._kind[prim], self._radius[prim]
        axial = np.maximum(np.abs(local[:, 2]) - self._seg_half[prim], 0.0)
        capsule = np.sqrt(local[:, 0] ** 2 + local[:, 1] ** 2 + axial**2) - radius
        q = np.abs(local) - self._half[prim]
        box = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
        sphere = np.linalg.norm(local, axis=1) - radius
        return np.where(kind == "capsule", capsule, np.where(kind == "box", box, sphere))

    def approach_hits(self, wrist_pos: np.ndarray, wrist_quat: np.ndarray, theta: np.ndarray, approach_m: float,
                      poses: int, depth_m: float) -> np.ndarray:
        """(M,) bool: which of M grasps (wrist_pos (M, 3), wrist_quat (M, 4), open θ (M, J) rad) hit at any
        of ``poses`` poses evenly spaced on the straight approach from ``approach_m`` back along the palm's
        +x (the approach axis) to the wrist pose (``hits``)."""
        wrist_pos, wrist_quat = np.asarray(wrist_pos, dtype=float), np.asarray(wrist_quat, dtype=float)
        approach = quat_to_matrix(wrist_quat)[:, :, 0]
        hit = np.zeros(len(wrist_pos), dtype=bool)
        for back in np.linspace(0.0, approach_m, max(poses, 1)):
            todo = np.flatnonzero(~hit)
            if not len(todo):
                break
            t = self.primitive_transforms(wrist_pos[todo] - back * approach[todo], wrist_quat[todo], theta[todo])
            hit[todo] |= self.hits(t, depth_m)
        return hit


def _lift(dz: float) -> np.ndarray:
    """A (4, 4) array that, added to transforms, raises their translation by ``dz``."""
    out = np.zeros((4, 4))
    out[2, 3] = dz
    return out

"""The hand–scene interpenetration volume on a voxel grid (evaluate's Int; docs/evaluate.md "Int").

World frame, metres; the table is a box centred on the z axis with its top at z = 0.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from scipy.spatial import ConvexHull


class VoxelOverlap:
    """The overlap of a model's hand geoms (``hand_geoms`` (G,) int: boxes, capsules, spheres) with its
    objects (``object_bodies`` (K,) int, each with its convex ``parts``, (n_i, 3) m object frame) and its
    table (``table_size`` (3,) m full extents), counted on a grid of ``voxel_m`` pitch."""

    def __init__(self, model: mujoco.MjModel, hand_geoms: np.ndarray, object_bodies: np.ndarray,
                 parts: Sequence[Sequence[np.ndarray]], table_size: np.ndarray, voxel_m: float) -> None:
        self.model, self._hand_geoms, self.object_bodies = model, hand_geoms, object_bodies
        self._hulls = [[ConvexHull(p).equations for p in ps] for ps in parts]  # (F, 4) object frame
        self.table_size, self.voxel_m = np.asarray(table_size, dtype=float), voxel_m

    def volume_cm3(self, data: mujoco.MjData) -> float:
        """Hand–scene overlap volume (cm^3) in ``data``'s state, counted on a world-aligned grid of
        ``voxel_m`` pitch: each voxel near the hand is sampled at one point (jittered inside the
        voxel, a fixed function of its index, so counts carry no bias from where the grid's edges
        fall), and voxels whose point lies inside a hand geom and inside an object's convex part or
        the table count one voxel volume."""
        h, d = self.voxel_m, data
        points = self._hand_points(d, h)
        if not len(points):
            return 0.0
        inside = self._in_table(points)
        for body, hulls in zip(self.object_bodies, self._hulls):
            local = (points - d.xpos[body]) @ d.xmat[body].reshape(3, 3)  # world -> object frame
            for eq in hulls:
                inside |= (local @ eq[:, :3].T + eq[:, 3] <= 0).all(axis=1)
        return float(inside.sum()) * h ** 3 * 1e6

    def _hand_points(self, d: mujoco.MjData, h: float) -> np.ndarray:
        """(V, 3) m world: the sample points of the voxels that lie inside a hand geom (box, capsule, sphere)."""
        m = self.model
        geoms = self._hand_geoms
        centre, radius = d.geom_xpos[geoms], m.geom_rbound[geoms][:, None]
        lo, hi = np.floor((centre - radius) / h).astype(int), np.floor((centre + radius) / h).astype(int)
        blocks = [np.stack(np.meshgrid(*(np.arange(a, b + 1) for a, b in zip(first, last)), indexing="ij"), -1)
                  .reshape(-1, 3) for first, last in zip(lo, hi)]
        ijk = np.unique(np.concatenate(blocks), axis=0)
        points = (ijk + _jitter(ijk)) * h
        hit = np.zeros(len(points), dtype=bool)
        for g, c in zip(geoms, centre):
            local = (points - c) @ d.geom_xmat[g].reshape(3, 3)
            size = m.geom_size[g]
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
                hit |= (np.abs(local) <= size).all(axis=1)
            elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
                local[:, 2] -= np.clip(local[:, 2], -size[1], size[1])
                hit |= np.einsum("ij,ij->i", local, local) <= size[0] ** 2
            else:
                hit |= np.einsum("ij,ij->i", local, local) <= size[0] ** 2
        return points[hit]

    def _in_table(self, points: np.ndarray) -> np.ndarray:
        """(P,) bool: inside the table box (centred on the z axis, top at z = 0)."""
        sx, sy, sz = self.table_size / 2
        return (np.abs(points[:, 0]) <= sx) & (np.abs(points[:, 1]) <= sy) & (points[:, 2] <= 0) & (
            points[:, 2] >= -2 * sz)


def _jitter(ijk: np.ndarray) -> np.ndarray:
    """(V, 3) in [0, 1): a fixed, well-spread offset of each voxel's sample point from its corner
    (fractional parts of the index's dot products with irrational steps: stratified sampling)."""
    steps = np.array([[0.7548776662, 0.5698402910, 0.3819660113],
                      [0.4142135624, 0.7320508076, 0.2360679775],
                      [0.6180339887, 0.3166247904, 0.8284271247]])
    return np.mod(ijk @ steps.T + 0.5, 1.0)

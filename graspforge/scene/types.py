"""A scene's value types: its placements (``Placement``, ``Scene``, read from a ``scene-build`` artifact)
and a view's point cloud (``Cloud``, read from a ``render`` artifact). World frame: metres, z up,
origin at the centre of the table's top surface; quaternions (w, x, y, z)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspforge.core.transforms import quat_to_matrix


@dataclass(frozen=True)
class Placement:
    """One object of a scene: ``instance`` (its segmentation label), ``object_id``, and its pose
    ``position`` (3,) m and ``quat`` (4,) (w, x, y, z), object frame -> world frame."""

    instance: int
    object_id: str
    position: np.ndarray
    quat: np.ndarray

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) homogeneous transform, object frame -> world frame."""
        t = np.eye(4)
        t[:3, :3] = quat_to_matrix(self.quat)
        t[:3, 3] = self.position
        return t


@dataclass(frozen=True)
class Scene:
    """A settled scene: the table box (``table_size_m`` (3,) full extents, top at z = 0) and its objects."""

    scene_id: str
    split: str
    index: int
    table_size_m: np.ndarray
    objects: tuple[Placement, ...]


@dataclass(frozen=True)
class Cloud:
    """A view's point cloud: ``points`` (N, 3) float32 m and ``normals`` (N, 3) world frame, ``labels``
    (N,) uint8 segmentation labels, ``pixels`` (N, 2) int32 (row, column)."""

    points: np.ndarray
    normals: np.ndarray
    labels: np.ndarray
    pixels: np.ndarray

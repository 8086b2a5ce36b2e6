"""Point clouds from depth images: back-projection, workspace crop, sampling, mesh normals, depth noise.

Depth is metric z along the optical axis (m, camera frame, OpenCV axes; 0 = no surface). Normals
come from the meshes, not from the cloud: each point's normal is the outward normal of the mesh
triangle it lies on (the triangle closest to the noiseless point).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from graspforge.scene.camera import Intrinsics

#: Representative points per query point whose triangles are tried first (the rest only when none is on the point).
NEAREST_REPRESENTATIVES = 8
#: Largest gap between a mesh's representative points (m).
REPRESENTATIVE_SPACING_M = 0.003
#: A triangle this close to a point (m) is the one the point lies on.
ON_SURFACE_M = 1e-4


@dataclass
class Crop:
    """The crop: an axis-aligned cube over the table centre, in the world frame (table top at z = 0)."""

    size_m: float = field(default=1.0, metadata={"help": "Edge of the workspace cube (m)."})
    bottom_m: float = field(default=-0.01, metadata={
        "help": "Height of the cube's bottom face (m): 1 cm under the table top keeps the top, drops its sides."})

    def __post_init__(self) -> None:
        if self.size_m <= 0:
            raise ValueError(f"crop.size_m must be > 0, got {self.size_m}")

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: which of ``points`` (N, 3) m, world frame, lie inside the cube."""
        half = self.size_m / 2
        z = points[:, 2]
        return (np.abs(points[:, 0]) <= half) & (np.abs(points[:, 1]) <= half) & \
            (z >= self.bottom_m) & (z <= self.bottom_m + self.size_m)


def kinect_sigma_m(depth_m: np.ndarray) -> np.ndarray:
    """Axial noise std (m) of a structured-light depth sensor at ``depth_m`` (Nguyen et al. 2012, Kinect)."""
    return 0.0012 + 0.0019 * (depth_m - 0.4) ** 2


def add_depth_noise(depth_m: np.ndarray, scale: float, rng: np.random.Generator) -> np.ndarray:
    """``depth_m`` (H, W) plus zero-mean Gaussian noise of std ``scale * kinect_sigma_m`` where there is depth."""
    valid = depth_m > 0
    noisy = depth_m.astype(np.float64)
    noisy[valid] += scale * kinect_sigma_m(noisy[valid]) * rng.standard_normal(int(valid.sum()))
    return np.where(valid, np.maximum(noisy, 0.0), 0.0).astype(np.float32)


def backproject(depth_m: np.ndarray, intrinsics: Intrinsics, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(N, 3) camera-frame points (m) of pixels (``rows``, ``cols``) (N,) at their depth."""
    z = depth_m[rows, cols].astype(np.float64)
    x = (cols - intrinsics.cx) / intrinsics.fx * z
    y = (rows - intrinsics.cy) / intrinsics.fy * z
    return np.stack([x, y, z], axis=1)


def to_world(points_cam: np.ndarray, cam_to_world: np.ndarray) -> np.ndarray:
    """(N, 3) points from the camera frame to the world frame by ``cam_to_world`` (4, 4)."""
    r = cam_to_world[:3, :3]
    x, y, z = points_cam[:, :1], points_cam[:, 1:2], points_cam[:, 2:]
    return cam_to_world[:3, 3] + x * r[:, 0] + y * r[:, 1] + z * r[:, 2]


def box_normals(half_extents: np.ndarray, centre: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 3) outward normals of the faces of an axis-aligned box (``half_extents`` (3,) m about
    ``centre`` (3,) m) that ``points`` (N, 3) lie on: the axis where a point is nearest a face."""
    local = (points - centre) / half_extents
    axis = np.argmax(np.abs(local), axis=1)
    normals = np.zeros_like(points, dtype=np.float64)
    normals[np.arange(len(points)), axis] = np.sign(local[np.arange(len(points)), axis])
    return normals


def box_distance(half_extents: np.ndarray, centre: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N,) distance (m) of ``points`` (N, 3) to the surface of the axis-aligned box."""
    q = np.abs(points - centre) - half_extents
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return np.where(outside > 0, outside, -np.minimum(q.max(axis=1), 0.0))


class MeshSurface:
    """A triangle mesh indexed to find the triangle a point lies on (and its outward normal).

    ``vertices`` (V, 3) m and ``faces`` (F, 3) int, in the frame of the points to look up.
    Representative points, each naming its triangle, are indexed in a scipy KD-tree: every
    triangle's centroid, area-uniform samples and points along every edge, both at most
    ``spacing_m`` apart (edge points keep long thin triangles findable).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, spacing_m: float = REPRESENTATIVE_SPACING_M) -> None:
        self.mesh = mesh = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces), process=False)
        self.triangles = mesh.triangles
        self.normals = mesh.face_normals
        samples, sample_faces = trimesh.sample.sample_surface(mesh, int(np.ceil(mesh.area / spacing_m ** 2)), seed=0)
        v0, v1 = mesh.vertices[mesh.edges[:, 0]], mesh.vertices[mesh.edges[:, 1]]
        per_edge = np.maximum(1, np.ceil(np.linalg.norm(v1 - v0, axis=1) / spacing_m).astype(int))
        edge = np.repeat(np.arange(len(per_edge)), per_edge)
        t = (np.arange(len(edge)) - np.repeat(np.cumsum(per_edge) - per_edge, per_edge) + 0.5) / per_edge[edge]
        along = v0[edge] + t[:, None] * (v1 - v0)[edge]
        self.tree = cKDTree(np.vstack([mesh.triangles_center, samples, along]))
        self.owner = np.concatenate([np.arange(len(mesh.faces)), sample_faces, mesh.edges_face[edge]])

    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index (N,) of the triangle closest to each of ``points`` (N, 3) and the distance (N,) m to it.

        The triangles of the ``NEAREST_REPRESENTATIVES`` nearest representatives are tried first
        (exact point–triangle distance, ``trimesh.triangles.closest_point``); points with none of
        them within ``ON_SURFACE_M`` are matched against every triangle
        (``trimesh.proximity.closest_point_naive``).
        """
        n = len(points)
        _, nearest = self.tree.query(points, k=NEAREST_REPRESENTATIVES)
        candidates = self.owner[np.asarray(nearest).reshape(n, NEAREST_REPRESENTATIVES)]
        repeated = np.repeat(points, NEAREST_REPRESENTATIVES, axis=0)
        closest = trimesh.triangles.closest_point(self.triangles[candidates.ravel()], repeated)
        distance = np.linalg.norm(closest - repeated, axis=1).reshape(n, NEAREST_REPRESENTATIVES)
        best = np.argmin(distance, axis=1)
        face = candidates[np.arange(n), best]
        dist = distance[np.arange(n), best]
        far = np.flatnonzero(dist > ON_SURFACE_M)
        if len(far):
            _, far_dist, far_face = trimesh.proximity.closest_point_naive(self.mesh, points[far])
            face[far], dist[far] = far_face, far_dist
        return face, dist

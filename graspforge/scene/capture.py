"""One view of a settled scene captured as the render stage stores it (docs/scenes.md): rendered
headless (``graspforge.scene.rgbd``), depth optionally noised, back-projected, cropped to the
workspace cube, ``points`` of the cropped points kept at random, each with its segmentation label
and the outward normal of the mesh triangle it lies on. ``render`` captures every view of a scene;
``evaluate``'s sequential protocol re-captures a view of a scene with its lifted objects removed.

World frame: metres, z up, table top at z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from graspforge.core.transforms import quat_to_matrix
from graspforge.scene import TABLE
from graspforge.scene.cloud import Crop, MeshSurface, add_depth_noise, backproject, box_distance, box_normals, to_world
from graspforge.scene.rgbd import Camera, SceneRenderer
from graspforge.scene.types import Placement, Scene


@dataclass(frozen=True)
class CaptureSettings:
    """How a view is turned into a cloud: the camera, the workspace crop, the points kept, the depth noise."""

    camera: Camera
    crop: Crop
    points: int
    depth_noise_scale: float

    @classmethod
    def from_render_params(cls, params: dict[str, Any]) -> CaptureSettings:
        """The settings of a render artifact (its manifest's ``params``)."""
        return cls(Camera(**params["camera"]), Crop(**params["crop"]), int(params["points"]),
                   float(params["depth_noise_scale"]))


@dataclass(frozen=True)
class Capture:
    """One captured view: ``rgb`` (H, W, 3) uint8, ``depth_m`` (H, W) float32 (noised when the settings
    say so), ``label_image`` (H, W) uint8; the cloud ``points`` (N, 3) m and ``normals`` (N, 3) world
    frame, ``labels`` (N,) uint8, ``pixels`` (N, 2) (row, column); pixel counts with depth and inside
    the crop; the largest distance of a noiseless point to its surface (m)."""

    rgb: np.ndarray
    depth_m: np.ndarray
    label_image: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    labels: np.ndarray
    pixels: np.ndarray
    n_depth_pixels: int
    n_workspace_points: int
    max_surface_distance_m: float


Surfaces = dict[int, tuple[MeshSurface, Placement]]


def capture(renderer: SceneRenderer, camera_name: str, cam_to_world: np.ndarray, settings: CaptureSettings,
            scene: Scene, surfaces: Surfaces, sample_rng: np.random.Generator,
            noise_rng: np.random.Generator) -> Capture:
    """Capture the view of camera ``camera_name`` (``cam_to_world`` (4, 4)) of ``scene``; ``surfaces``
    maps each object's segmentation label to its mesh (object frame) and placement."""
    intrinsics = settings.camera.intrinsics
    image = renderer.render(camera_name)
    rows_px, cols_px = np.nonzero(image.depth_m > 0)
    clean = to_world(backproject(image.depth_m, intrinsics, rows_px, cols_px), cam_to_world)
    inside = np.flatnonzero(settings.crop.contains(clean))
    keep = np.sort(sample_rng.choice(inside, size=min(settings.points, len(inside)), replace=False))
    r, c = rows_px[keep], cols_px[keep]
    labels, clean = image.labels[r, c], clean[keep]
    depth, points = image.depth_m, clean
    if settings.depth_noise_scale > 0:
        depth = add_depth_noise(image.depth_m, settings.depth_noise_scale, noise_rng)
        points = to_world(backproject(depth, intrinsics, r, c), cam_to_world)
    normals, distance = surface_normals(scene, surfaces, labels, clean)
    return Capture(image.rgb, depth, image.labels, points, normals, labels, np.stack([r, c], axis=1),
                   len(rows_px), len(inside), float(distance.max(initial=0.0)))


def surface_normals(scene: Scene, surfaces: Surfaces, labels: np.ndarray,
                    points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) outward normals and (N,) distances of ``points`` to the surface of their label (table: its box)."""
    normals = np.zeros((len(points), 3))
    distance = np.zeros(len(points))
    half, centre = scene.table_size_m / 2, np.array([0.0, 0.0, -scene.table_size_m[2] / 2])
    for label in np.unique(labels):
        idx = np.flatnonzero(labels == label)
        if label == TABLE:
            normals[idx] = box_normals(half, centre, points[idx])
            distance[idx] = box_distance(half, centre, points[idx])
            continue
        surface, placement = surfaces[int(label)]
        rotation = quat_to_matrix(placement.quat)
        face, distance[idx] = surface.closest((points[idx] - placement.position) @ rotation)
        normals[idx] = surface.normals[face] @ rotation.T
    return normals, distance

"""Pinhole cameras on a spherical shell around the clutter (the HGC-Net viewpoint ranges).

Camera frame (stored, OpenCV convention): x right, y down, z forward along the optical axis.
Pixel (row v, column u) has its centre at image coordinates (u, v); a point (x, y, z) in the
camera frame projects to ``u = fx x / z + cx``, ``v = fy y / z + cy``. MuJoCo's cameras look
along their -z with +y up; ``mujoco_quat`` converts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from graspforge.core.transforms import matrix_to_quat

#: OpenCV camera axes -> MuJoCo camera axes (flip y and z).
_CV_TO_MUJOCO = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels: ``width`` x ``height``, focal lengths ``fx``/``fy``, principal point ``cx``/``cy``
    (pixel centres at integer coordinates)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy_deg: float) -> Intrinsics:
        """Square pixels, vertical field of view ``fovy_deg``, principal point at the image centre (MuJoCo's camera)."""
        f = (height / 2) / math.tan(math.radians(fovy_deg) / 2)
        return cls(width, height, f, f, (width - 1) / 2, (height - 1) / 2)

    @property
    def matrix(self) -> np.ndarray:
        """(3, 3) camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass
class Viewpoints:
    """Where the cameras are: on a spherical shell around a look-at point, HGC-Net's ranges."""

    radius_m: tuple[float, float] = field(default=(1.0, 1.5), metadata={
        "help": "Camera distance from the look-at point, uniform in this range (m)."})
    elevation_deg: tuple[float, float] = field(default=(50.0, 70.0), metadata={
        "help": "Camera elevation above the table plane, uniform in this range (degrees; 90 = straight down)."})
    azimuth_deg: tuple[float, float] = field(default=(0.0, 360.0), metadata={
        "help": "Camera azimuth about the vertical through the look-at point, uniform in this range (degrees)."})
    roll_deg: tuple[float, float] = field(default=(-45.0, 45.0), metadata={
        "help": "In-plane roll about the optical axis, uniform in this range (degrees; 0 = table horizon level)."})

    def __post_init__(self) -> None:
        for name in ("radius_m", "elevation_deg", "azimuth_deg", "roll_deg"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ValueError(f"viewpoints.{name}: low {lo} > high {hi}")
        if self.radius_m[0] <= 0 or not 0 < self.elevation_deg[0] <= self.elevation_deg[1] <= 90:
            raise ValueError("viewpoints: radius_m must be > 0 and elevation_deg within (0, 90]")


@dataclass(frozen=True)
class Viewpoint:
    """One sampled camera: ``eye``/``target`` (3,) m world frame, shell coordinates, and ``cam_to_world`` (4, 4)."""

    eye: np.ndarray
    target: np.ndarray
    radius_m: float
    elevation_deg: float
    azimuth_deg: float
    roll_deg: float
    cam_to_world: np.ndarray


def look_at(eye: np.ndarray, target: np.ndarray, roll_rad: float) -> np.ndarray:
    """(4, 4) camera-to-world transform (OpenCV axes) of a camera at ``eye`` looking at ``target``.

    At zero roll the image x axis is horizontal (world z projects to image "up"); ``roll_rad``
    turns the camera about its optical axis (positive: clockwise in the image).
    """
    forward = np.asarray(target, dtype=float) - np.asarray(eye, dtype=float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    right, down = c * right + s * down, -s * right + c * down
    t = np.eye(4)
    t[:3, :3] = np.stack([right, down, forward], axis=1)
    t[:3, 3] = eye
    return t


def mujoco_quat(cam_to_world: np.ndarray) -> np.ndarray:
    """(4,) (w, x, y, z) orientation of the MuJoCo camera with the same view as ``cam_to_world``."""
    return matrix_to_quat(cam_to_world[:3, :3] @ _CV_TO_MUJOCO)


def look_at_point(rng: np.random.Generator, object_positions: np.ndarray) -> np.ndarray:
    """A point between two random scene objects: uniform on the segment joining their centres.

    ``object_positions`` (n, 3) m; one object: its centre; none: the table centre.
    """
    if len(object_positions) == 0:
        return np.zeros(3)
    if len(object_positions) == 1:
        return np.asarray(object_positions[0], dtype=float).copy()
    a, b = rng.choice(len(object_positions), size=2, replace=False)
    t = rng.uniform()
    return (1 - t) * object_positions[a] + t * object_positions[b]


def sample_viewpoint(rng: np.random.Generator, object_positions: np.ndarray, ranges: Viewpoints) -> Viewpoint:
    """A camera on the shell around a look-at point between random objects (``Viewpoints`` ranges)."""
    target = look_at_point(rng, np.asarray(object_positions, dtype=float).reshape(-1, 3))
    radius = rng.uniform(*ranges.radius_m)
    elevation = rng.uniform(*ranges.elevation_deg)
    azimuth = rng.uniform(*ranges.azimuth_deg)
    roll = rng.uniform(*ranges.roll_deg)
    el, az = math.radians(elevation), math.radians(azimuth)
    eye = target + radius * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    return Viewpoint(eye, target, radius, elevation, azimuth, roll, look_at(eye, target, math.radians(roll)))

"""Value types of the object library: affordance boxes, manifest entries, built objects.

Frames and units: metres, kilograms, seconds. The *object frame* has its origin at the
object's centre of mass and keeps the axes of the source (the mesh file after scaling, or
the procedural generator's frame: z up, resting on z=0, x forward). Mesh, convex parts,
surface samples and the affordance box of a built object are all in the object frame.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspforge.core.transforms import quat_to_matrix


@dataclass(frozen=True)
class AffordanceBox:
    """An oriented 3D box on the part of an object a human would grasp.

    ``center`` (3,) m and ``extents`` (3,) full edge lengths m; ``rotation`` (4,) unit
    quaternion w, x, y, z taking box axes to the frame the box is given in.
    """

    center: np.ndarray
    extents: np.ndarray
    rotation: np.ndarray

    @property
    def matrix(self) -> np.ndarray:
        """Rotation matrix (3, 3), box axes -> frame."""
        return quat_to_matrix(self.rotation)

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Boolean mask (N,) of ``points`` (N, 3) inside the box grown by ``margin`` m per side."""
        local = (np.asarray(points, dtype=np.float64) - self.center) @ self.matrix
        return np.all(np.abs(local) <= self.extents / 2.0 + margin, axis=1)

    def translated(self, offset: np.ndarray) -> AffordanceBox:
        """The same box moved by ``offset`` (3,) m."""
        return AffordanceBox(self.center + np.asarray(offset, dtype=np.float64), self.extents, self.rotation)


@dataclass(frozen=True)
class Repair:
    """What making an imported mesh solid did (``graspforge.objectlib.repair``).

    ``method`` is ``none`` (kept; procedural objects too), ``cleaned``, ``united``, ``filled`` or
    ``remeshed``;
    ``defects`` lists what was wrong (``""``: nothing); ``max_deviation_m`` is the symmetric
    Hausdorff distance between the stored surface and the input's (0 for ``none``).
    """

    method: str = "none"
    defects: str = ""
    max_deviation_m: float = 0.0


@dataclass(frozen=True)
class RepairTolerance:
    """How far mesh repair may move a surface: ``absolute_m`` or ``fraction`` of the longest bounding-box side,
    whichever is larger."""

    absolute_m: float = 0.002
    fraction: float = 0.02

    def bound_m(self, size_m: float) -> float:
        """The allowed deviation (m) for an object whose longest bounding-box side is ``size_m``."""
        return max(self.absolute_m, self.fraction * size_m)


@dataclass(frozen=True)
class ObjectEntry:
    """One object of a manifest, before it is built.

    ``source`` is ``file:<path relative to the manifest>`` or ``procedural:<generator>``.
    File entries carry ``mesh_path`` (a ``.gltf`` also its ``mesh_buffers``), ``scale`` and, optionally,
    their ``affordance`` box in the mesh file's frame after scaling; procedural entries carry the ``generator``
    name and its ``seed`` and compute their box when built. Exactly one of ``density``
    (kg/m^3) and ``mass`` (kg) is set.
    """

    id: str
    category: str
    split: str
    friction: float
    density: float | None
    mass: float | None
    source: str
    has_affordance: bool
    mesh_path: Path | None = None
    mesh_buffers: tuple[Path, ...] = ()  # a .gltf's buffer files (hashed with it)
    scale: float = 1.0
    affordance: AffordanceBox | None = None
    generator: str | None = None
    seed: int | None = None


@dataclass(frozen=True)
class ObjectRecord:
    """A built object, everything in the object frame (origin at the centre of mass).

    Arrays: ``vertices`` (V, 3) float32 m, ``faces`` (F, 3) int32 (outward winding),
    ``part_vertices`` (P_total, 3) float32 m with ``part_offsets`` (P+1,) int64 (part i is
    rows ``part_offsets[i]:part_offsets[i+1]``; each part is the convex hull of its rows),
    ``surface_points`` (S, 3) float32 m and ``surface_normals`` (S, 3) float32 unit outward.
    ``com`` (3,) m is the centre of mass of the stored mesh (zero up to float32 rounding);
    ``source_offset`` (3,) m is where the object-frame origin lies in the source frame.
    ``inertia`` (6,) kg m^2 is ixx, iyy, izz, ixy, ixz, iyz of the inertia tensor about the
    centre of mass, object-frame axes (MuJoCo ``fullinertia`` order).
    """

    id: str
    category: str
    split: str
    source: str
    friction: float
    density: float
    mass: float
    volume: float
    com: np.ndarray
    inertia: np.ndarray
    source_offset: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    part_vertices: np.ndarray
    part_offsets: np.ndarray
    surface_points: np.ndarray
    surface_normals: np.ndarray
    affordance: AffordanceBox | None
    repair: Repair = Repair()

    @property
    def has_affordance(self) -> bool:
        """Whether the object carries an affordance box (else its affordance is 'unknown')."""
        return self.affordance is not None

    @property
    def parts(self) -> list[np.ndarray]:
        """The convex parts, each (n_i, 3) float32 m."""
        o = self.part_offsets
        return [self.part_vertices[o[i] : o[i + 1]] for i in range(len(o) - 1)]

    @property
    def bbox_extents(self) -> np.ndarray:
        """Axis-aligned bounding-box edge lengths (3,) m in the object frame."""
        return (self.vertices.max(axis=0) - self.vertices.min(axis=0)).astype(np.float64)

    @property
    def mesh_sha256(self) -> str:
        """SHA-256 hex of the stored mesh: vertices float32 bytes then faces int32 bytes (C order, little-endian)."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.vertices, dtype="<f4").tobytes())
        h.update(np.ascontiguousarray(self.faces, dtype="<i4").tobytes())
        return h.hexdigest()

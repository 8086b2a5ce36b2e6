"""The parts a hand spec is made of: geom primitives, joints, links, couplings, actuators, grasp types,
contact settings and fingertips (immutable values; conventions: ``graspforge.hand.spec`` and docs/hand.md).

``graspforge.hand.spec.HandSpec`` holds them as one flat kinematic tree, built from a spec file.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GEOM_TYPES = ("capsule", "box", "sphere")


@dataclass(frozen=True)
class GeomSpec:
    """A convex collision/visual primitive in its link's frame.

    ``capsule``: segment ``start``→``end`` (metres, link frame) and ``radius``.
    ``box``: centre ``pos``, half extents ``half_size`` (axis-aligned in the link frame).
    ``sphere``: centre ``pos`` and ``radius``.
    """

    type: str
    radius: float = 0.0
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    end: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    half_size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mass: float = 0.0

    def __post_init__(self) -> None:
        if self.type not in GEOM_TYPES:
            raise ValueError(f"geom type {self.type!r} is not one of {', '.join(GEOM_TYPES)}")

    @property
    def centre(self) -> np.ndarray:
        """(3,) float64, metres, link frame: the primitive's centre."""
        if self.type == "capsule":
            return 0.5 * (np.asarray(self.start) + np.asarray(self.end))
        return np.asarray(self.pos, dtype=float)

    @property
    def length(self) -> float:
        """Capsule segment length (metres); 0 for other types."""
        return float(np.linalg.norm(np.subtract(self.end, self.start))) if self.type == "capsule" else 0.0

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) float64: the primitive's local frame in the link frame (capsule axis = local z)."""
        return rotation_z_to(np.subtract(self.end, self.start)) if self.type == "capsule" else np.eye(3)


@dataclass(frozen=True)
class JointSpec:
    """A hinge joint at its link's origin, rotating the link about ``axis`` (link frame, unit)."""

    name: str
    axis: tuple[float, float, float]
    lower: float  # radians
    upper: float  # radians
    damping: float
    armature: float


@dataclass(frozen=True)
class LinkSpec:
    """A rigid link: fixed pose in its parent's frame, then its hinge joints applied in order."""

    name: str
    parent: int  # index into HandSpec.links, -1 for the root (palm)
    pos: tuple[float, float, float]  # metres, parent link frame
    quat: tuple[float, float, float, float]  # (w, x, y, z), parent link frame
    joints: tuple[int, ...]  # indices into HandSpec.joints
    geoms: tuple[GeomSpec, ...]
    finger: str  # "" for the palm


@dataclass(frozen=True)
class CouplingSpec:
    """``theta[joint] = ratio * theta[master]`` (a MuJoCo joint equality)."""

    joint: int
    master: int
    ratio: float


@dataclass(frozen=True)
class ActuatorSpec:
    """A position actuator on one joint: gain ``kp`` (N·m/rad) and torque limit (N·m)."""

    name: str
    joint: int
    kp: float
    force_limit: float


@dataclass(frozen=True)
class GraspType:
    """A grasp type c = [theta_open, theta_close] and the links that should touch the object."""

    name: str
    open: np.ndarray  # (J,) float64, radians
    close: np.ndarray  # (J,) float64, radians
    contact_links: tuple[str, ...]
    #: Metres, palm frame: the point the sample stage puts at ``p + d a`` for this type
    #: (the spec's per-type ``grasp_centre``, defaulting to the hand-level one).
    grasp_centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: The key-link gate of the simulate stage: every group must have at least one of its links
    #: touching the object at closure (a group of one link: that link; e.g. a pinch:
    #: ``(("thumb_distal",), ("index_distal",))``).
    key_links: tuple[tuple[str, ...], ...] = ()


@dataclass(frozen=True)
class ContactSpec:
    """MuJoCo contact settings of the hand geoms (see docs/hand.md)."""

    condim: int
    cone: str
    friction: tuple[float, float, float]
    solref: tuple[float, float]
    solimp: tuple[float, float, float, float, float]
    margin: float = 0.0


@dataclass(frozen=True)
class TipSpec:
    """A fingertip point: ``pos`` (metres) in link ``link``'s frame."""

    finger: str
    link: int
    pos: tuple[float, float, float]


def rotation_z_to(direction: np.ndarray) -> np.ndarray:
    """(3, 3) rotation whose z column is the unit vector along ``direction`` (3,)."""
    z = np.asarray(direction, dtype=float)
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)

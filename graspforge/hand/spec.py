"""The hand specification: typed dataclasses loaded from a YAML data file.

A spec file (``graspforge/hand/specs/<name>.yaml``) describes a hand as *modules* (a finger's
kinematic chain: links, hinge joints, couplings, actuators) instantiated as *fingers* at base
poses in the palm frame. The loader expands it into one flat kinematic tree (``HandSpec.links``,
parents before children) from which the MJCF, the FCL geometry and the torch layer are derived;
its parts (``GeomSpec``, ``LinkSpec``, ``GraspType``, ...) are the values of ``graspforge.hand.parts``.

Conventions (see docs/hand.md): lengths in metres, angles in the YAML in degrees and in the
dataclasses in radians, quaternions ``(w, x, y, z)``, ``rpy`` as in URDF
(``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``). Palm frame: +z along the fingers, +y across the palm
toward the index/thumb side, +x out of the palm's inner face (the approach direction).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from graspforge.core.config import load_yaml_as
from graspforge.core.errors import InvalidInputError
from graspforge.core.transforms import rpy_to_quat
from graspforge.hand.parts import (
    ActuatorSpec,
    ContactSpec,
    CouplingSpec,
    GeomSpec,
    GraspType,
    JointSpec,
    LinkSpec,
    TipSpec,
)

SPEC_DIR = Path(__file__).parent / "specs"
@dataclass(frozen=True)
class HandSpec:
    """One hand, from which MJCF, FCL geometry and the torch layer are derived."""

    name: str
    links: tuple[LinkSpec, ...]
    joints: tuple[JointSpec, ...]
    couplings: tuple[CouplingSpec, ...]
    actuators: tuple[ActuatorSpec, ...]
    grasp_types: tuple[GraspType, ...]
    tips: tuple[TipSpec, ...]
    fingers: tuple[str, ...]
    contact: ContactSpec
    palm_face_offset: float  # metres along palm +x from the palm origin to its inner face
    grasp_centre: tuple[float, float, float]  # metres, palm frame: default of the grasp types' centres
    source: str = field(default="", compare=False)

    @property
    def joint_names(self) -> list[str]:
        """The J joint names, in the order of theta."""
        return [j.name for j in self.joints]

    @property
    def link_names(self) -> list[str]:
        """The L link names, in the order of link frames (parents first, palm = 0)."""
        return [link.name for link in self.links]

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def n_dof(self) -> int:
        """Actuated degrees of freedom (joints not driven by a coupling)."""
        return len(self.actuators)

    @property
    def lower(self) -> np.ndarray:
        """(J,) float64, radians: lower joint limits."""
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        """(J,) float64, radians: upper joint limits."""
        return np.array([j.upper for j in self.joints])

    @property
    def actuated(self) -> dict[str, str]:
        """Joint name → name of the actuator that drives it (directly or through a coupling)."""
        by_joint = {a.joint: a.name for a in self.actuators}
        out = {self.joints[j].name: name for j, name in by_joint.items()}
        for c in self.couplings:
            out[self.joints[c.joint].name] = by_joint[c.master]
        return {name: out[name] for name in self.joint_names}

    @property
    def grasp_type_names(self) -> list[str]:
        return [g.name for g in self.grasp_types]

    def grasp_type(self, name: str) -> GraspType:
        """The grasp type called ``name``; InvalidInputError if there is none."""
        for g in self.grasp_types:
            if g.name == name:
                return g
        raise InvalidInputError(
            f"unknown grasp type {name!r} for hand {self.name} (known: {', '.join(self.grasp_type_names)})"
        )

    def grasp_centre_of(self, name: str) -> np.ndarray:
        """(3,) float64, metres, palm frame: grasp type ``name``'s grasp centre (see docs/sample.md)."""
        return np.asarray(self.grasp_type(name).grasp_centre, dtype=np.float64)

    def contact_links(self, name: str) -> tuple[str, ...]:
        """Names of the links grasp type ``name`` should touch the object with (paper Fig. 4a)."""
        return self.grasp_type(name).contact_links

    def link_index(self, name: str) -> int:
        """Index of link ``name`` in ``links``; InvalidInputError if there is none."""
        for i, link in enumerate(self.links):
            if link.name == name:
                return i
        raise InvalidInputError(f"unknown link {name!r} for hand {self.name}")

    def couple(self, theta: np.ndarray) -> np.ndarray:
        """theta with coupled joints overwritten from their masters: (..., J) float, radians."""
        theta = np.array(theta, dtype=float, copy=True)
        for c in self.couplings:
            theta[..., c.joint] = c.ratio * theta[..., c.master]
        return theta

    def within_limits(self, theta: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether (J,) theta (radians) lies within the joint limits."""
        theta = np.asarray(theta, dtype=float)
        return bool(np.all(theta >= self.lower - tol) and np.all(theta <= self.upper + tol))


def available_hands() -> list[str]:
    """Names of the hands with a spec file in ``graspforge/hand/specs``."""
    return sorted(p.stem for p in SPEC_DIR.glob("*.yaml"))


Vec3 = tuple[float, float, float]


@dataclass
class JointFile:
    """``modules.<m>.joints.<j>`` of a spec file (degrees)."""

    axis: Vec3
    range_deg: tuple[float, float]
    damping: float = 0.0
    armature: float = 0.0


@dataclass
class JointOverride:
    """``fingers[i].joint_overrides.<j>``: the fields given replace the module's."""

    axis: Vec3 | None = None
    range_deg: tuple[float, float] | None = None
    damping: float | None = None
    armature: float | None = None


@dataclass
class LinkFile:
    """``modules.<m>.links[i]``: pose in the parent link (the first link: at the finger base)."""

    name: str
    geoms: list[GeomSpec]
    joints: list[str] = field(default_factory=list)
    parent: str | None = None  # default: the previous link
    pos: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


@dataclass
class CouplingFile:
    joint: str
    master: str
    ratio: float


@dataclass
class ActuatorFile:
    kp: float
    force_limit: float


@dataclass
class TipFile:
    link: str
    pos: Vec3


@dataclass
class ModuleFile:
    """``modules.<m>``: one finger's kinematic chain."""

    joints: dict[str, JointFile]
    actuators: dict[str, ActuatorFile]
    links: list[LinkFile]
    tip: TipFile
    couplings: list[CouplingFile] = field(default_factory=list)


@dataclass
class FingerFile:
    """``fingers[i]``: a module instantiated at a base pose in the palm frame."""

    name: str
    module: str
    pos: Vec3
    rpy: Vec3
    joint_overrides: dict[str, JointOverride] = field(default_factory=dict)


@dataclass
class GraspTypeFile:
    """``grasp_types.<t>``: open and close poses per finger (degrees), contact and key links."""

    open: dict[str, list[float]]
    close: dict[str, list[float]]
    contact_links: list[str]
    grasp_centre: Vec3 | None = None  # default: the hand-level grasp_centre
    key_links: list[str | list[str]] = field(default_factory=list)


@dataclass
class PalmFile:
    geoms: list[GeomSpec]
    name: str = "palm"


@dataclass
class HandFile:
    """A hand spec file as written (``graspforge/hand/specs/<name>.yaml``)."""

    name: str
    palm_face_offset: float
    grasp_centre: Vec3
    contact: ContactSpec
    palm: PalmFile
    modules: dict[str, ModuleFile]
    fingers: list[FingerFile]
    grasp_types: dict[str, GraspTypeFile]


@functools.lru_cache(maxsize=8)
def load_hand(name: str = "hit_dlr2") -> HandSpec:
    """Load a hand by name (a file in ``graspforge/hand/specs``) or by path to a YAML file.

    Parsed once per process and name (a HandSpec is immutable). The file is read strictly
    (``HandFile``): an unknown or missing key, or a wrong type, is one line naming the file and key.
    """
    path = Path(name) if name.endswith((".yaml", ".yml")) else SPEC_DIR / f"{name}.yaml"
    if not path.is_file():
        raise InvalidInputError(f"unknown hand {name!r}: no spec file {path} (known: {', '.join(available_hands())})")
    data = load_yaml_as(HandFile, path)
    try:
        return _build(data, source=str(path))
    except ValueError as exc:
        raise InvalidInputError(f"{path}: {exc}") from None


def _lookup(table: dict[str, int], name: str, what: str) -> int:
    if name not in table:
        raise ValueError(f"{what}: unknown name {name!r} (known: {', '.join(table)})")
    return table[name]


@dataclass
class _Tree:
    """The flat kinematic tree a spec file expands into, filled finger by finger (palm = link 0)."""

    links: list[LinkSpec]
    joints: list[JointSpec] = field(default_factory=list)
    couplings: list[CouplingSpec] = field(default_factory=list)
    actuators: list[ActuatorSpec] = field(default_factory=list)
    tips: list[TipSpec] = field(default_factory=list)

    def add_finger(self, finger: FingerFile, module: ModuleFile) -> None:
        """Append ``finger``, an instance of ``module``: its joints, links, couplings, actuators and tip."""
        fname, where = finger.name, f"modules.{finger.module}"
        jindex = self._add_joints(finger, module)
        lindex: dict[str, int] = {}
        for i, link in enumerate(module.links):
            if i == 0:  # the finger base, in the palm
                parent, pos, quat = 0, finger.pos, tuple(rpy_to_quat(finger.rpy).tolist())
            else:
                parent = _lookup(lindex, link.parent or module.links[i - 1].name, f"{where}.links[{i}].parent")
                pos, quat = link.pos, tuple(rpy_to_quat(link.rpy).tolist())
            lindex[link.name] = len(self.links)
            self.links.append(LinkSpec(
                name=f"{fname}_{link.name}", parent=parent, pos=pos, quat=quat,
                joints=tuple(_lookup(jindex, j, f"{where}.links[{i}].joints") for j in link.joints),
                geoms=tuple(link.geoms), finger=fname,
            ))
        for i, c in enumerate(module.couplings):
            self.couplings.append(CouplingSpec(joint=_lookup(jindex, c.joint, f"{where}.couplings[{i}].joint"),
                                               master=_lookup(jindex, c.master, f"{where}.couplings[{i}].master"),
                                               ratio=c.ratio))
        for jname, a in module.actuators.items():
            self.actuators.append(ActuatorSpec(name=f"{fname}_{jname}", kp=a.kp, force_limit=a.force_limit,
                                               joint=_lookup(jindex, jname, f"{where}.actuators")))
        self.tips.append(TipSpec(finger=fname, link=_lookup(lindex, module.tip.link, f"{where}.tip.link"),
                                 pos=module.tip.pos))

    def _add_joints(self, finger: FingerFile, module: ModuleFile) -> dict[str, int]:
        """Append the module's joints with the finger's overrides (radians, unit axes); name -> joint index."""
        jindex: dict[str, int] = {}
        for jname, j in module.joints.items():
            if jname in finger.joint_overrides:
                given = dataclasses.asdict(finger.joint_overrides[jname])
                j = dataclasses.replace(j, **{k: v for k, v in given.items() if v is not None})
            lo, hi = np.deg2rad(j.range_deg)
            if lo >= hi:
                raise ValueError(f"joint {finger.name}_{jname}: empty range {list(j.range_deg)}")
            axis = np.asarray(j.axis)
            jindex[jname] = len(self.joints)
            self.joints.append(JointSpec(
                name=f"{finger.name}_{jname}", axis=tuple(axis / np.linalg.norm(axis)), lower=float(lo),
                upper=float(hi), damping=j.damping, armature=j.armature,
            ))
        unknown = set(finger.joint_overrides) - set(module.joints)
        if unknown:
            raise ValueError(f"fingers ({finger.name}).joint_overrides: unknown joint {sorted(unknown)[0]!r}")
        return jindex

    def grasp_type(self, name: str, g: GraspTypeFile, fingers: list[str], default_centre: Vec3) -> GraspType:
        """Grasp type ``name``: its per-finger poses (degrees, in ``fingers`` order) and links checked."""
        poses = []
        for key, pose in (("open", g.open), ("close", g.close)):
            if set(pose) != set(fingers):
                raise ValueError(f"grasp_types.{name}.{key}: give the fingers {', '.join(fingers)}")
            theta = [v for fname in fingers for v in pose[fname]]
            if len(theta) != len(self.joints):
                raise ValueError(f"grasp_types.{name}.{key}: {len(theta)} angles for {len(self.joints)} joints")
            poses.append(np.deg2rad(np.asarray(theta, dtype=float)))
        key_links = tuple((k,) if isinstance(k, str) else tuple(k) for k in g.key_links)
        link_names = {link.name for link in self.links}
        for kind, names in (("contact", set(g.contact_links)), ("key", {n for k in key_links for n in k})):
            if names - link_names:
                raise ValueError(f"grasp_types.{name}: unknown {kind} links {sorted(names - link_names)}")
        return GraspType(name=name, open=poses[0], close=poses[1], contact_links=tuple(g.contact_links),
                         grasp_centre=g.grasp_centre or default_centre, key_links=key_links)


def _build(data: HandFile, source: str) -> HandSpec:
    """Expand a spec file into a HandSpec: the palm, each finger's module, then the grasp types."""
    tree = _Tree(links=[LinkSpec(name=data.palm.name, parent=-1, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0),
                                 joints=(), geoms=tuple(data.palm.geoms), finger="")])
    for finger in data.fingers:
        if finger.module not in data.modules:
            raise ValueError(f"fingers ({finger.name}).module: unknown module {finger.module!r}")
        tree.add_finger(finger, data.modules[finger.module])
    fingers = [finger.name for finger in data.fingers]
    grasp_types = tuple(tree.grasp_type(name, g, fingers, data.grasp_centre) for name, g in data.grasp_types.items())
    return HandSpec(
        name=data.name, links=tuple(tree.links), joints=tuple(tree.joints), couplings=tuple(tree.couplings),
        actuators=tuple(tree.actuators), grasp_types=grasp_types, tips=tuple(tree.tips), fingers=tuple(fingers),
        contact=data.contact, palm_face_offset=data.palm_face_offset, grasp_centre=data.grasp_centre, source=source,
    )

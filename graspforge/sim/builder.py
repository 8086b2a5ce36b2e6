"""One builder for every MuJoCo model graspforge simulates or renders, composed with ``mujoco.MjSpec``.

A model is put together from parts: physics options, the hand (``graspforge.hand.add_hand``),
one or many objects (free or fixed bodies with one mesh geom per convex part, optionally a
visual-only full mesh), a table, cameras and lights; ``compile()`` returns the ``MjModel``.
simulate (one hand + one object), scene-build (many objects + a table), render (+ cameras) and
evaluate (all of them) use the same builder, so contact settings and object bodies agree
everywhere.

Frames and units: metres, radians, quaternions (w, x, y, z); positions are in the world frame.
Geom groups: 1 = hand and visual meshes, 2 = table, 3 = object collision parts (convex).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import mujoco
import numpy as np

from graspforge.core.errors import InvalidInputError
from graspforge.hand import HandSpec, add_hand
from graspforge.sim.protocol import Contact, Physics

VISUAL_GROUP = 1
TABLE_GROUP = 2
COLLISION_GROUP = 3
OBJECT_RGBA = (0.3, 0.5, 0.8, 1.0)
TABLE_RGBA = (0.55, 0.45, 0.35, 1.0)
#: Armature (kg) of a sliding table's joint: the weight of a scene's objects (a few N) moves it by
#: micrometres a second, and contacts barely push it, so it goes where its caller sets it.
TABLE_ARMATURE = 1.0e6

_INTEGRATORS = {"Euler": mujoco.mjtIntegrator.mjINT_EULER, "RK4": mujoco.mjtIntegrator.mjINT_RK4,
                "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
_SOLVERS = {"PGS": mujoco.mjtSolver.mjSOL_PGS, "CG": mujoco.mjtSolver.mjSOL_CG,
            "Newton": mujoco.mjtSolver.mjSOL_NEWTON}


@dataclass(frozen=True)
class SimObject:
    """The physical object, in the object frame (origin at the centre of mass).

    ``parts``: convex parts, each (n_i, 3) float m (at most 32 parts, each >= 4 points);
    ``mass`` kg; ``inertia`` (6,) kg m^2 about the COM (ixx, iyy, izz, ixy, ixz, iyz);
    ``friction``: sliding friction coefficient of the object's surface.
    """

    id: str
    parts: tuple[np.ndarray, ...]
    mass: float
    inertia: np.ndarray
    friction: float

    @classmethod
    def from_record(cls, record: Any) -> SimObject:
        """From an object-library record (``graspforge.objectlib.types.ObjectRecord``)."""
        return cls(id=record.id, parts=tuple(np.asarray(p, dtype=float) for p in record.parts),
                   mass=float(record.mass), inertia=np.asarray(record.inertia, dtype=float),
                   friction=float(record.friction))

    @classmethod
    def from_mesh(cls, object_id: str, mesh: Any, *, density: float, friction: float) -> SimObject:
        """From a convex ``trimesh.Trimesh`` (moved so its COM is the origin); tests and benches."""
        mesh = mesh.copy()
        mesh.apply_translation(-mesh.center_mass)
        mesh.density = density
        t = mesh.moment_inertia
        inertia = np.array([t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2]])
        return cls(object_id, (np.asarray(mesh.vertices, dtype=float),), float(mesh.mass), inertia, friction)

    def check(self) -> None:
        """InvalidInputError when the object cannot be simulated."""
        if not 1 <= len(self.parts) <= 32:
            raise InvalidInputError(f"object '{self.id}': {len(self.parts)} convex parts (allowed 1-32)")
        if any(len(p) < 4 or not np.isfinite(p).all() for p in self.parts):
            raise InvalidInputError(f"object '{self.id}': a convex part has < 4 points or non-finite coordinates")
        if not (self.mass > 0 and np.isfinite(self.inertia).all() and self.friction > 0):
            raise InvalidInputError(f"object '{self.id}': mass, inertia and friction must be positive and finite")


class ModelBuilder:
    """Compose a MuJoCo model from parts (see the module docstring); ``spec`` is the ``MjSpec``.

    ``physics``/``gravity`` set the model's options; ``contact`` the contact settings of every
    part (None: objects and table take ``Contact()``'s, the hand its spec's own);
    ``offscreen``: the offscreen framebuffer (width, height) in pixels.
    """

    def __init__(self, name: str = "graspforge", *, physics: Physics | None = None,
                 gravity: Sequence[float] = (0.0, 0.0, -9.81), contact: Contact | None = None,
                 offscreen: tuple[int, int] = (1280, 960)) -> None:
        self.contact = contact
        self.spec = spec = mujoco.MjSpec()
        spec.modelname = name
        spec.compiler.degree = False
        spec.compiler.autolimits = True
        _set_physics(spec.option, physics or Physics(), gravity)
        spec.visual.global_.offwidth, spec.visual.global_.offheight = offscreen

    def add_hand(self, hand: HandSpec, *, self_collision: bool | Literal["thumb"] = True,
                 light: bool = True, wrist: Literal["weld", "rigid"] = "weld") -> None:
        """The hand at the origin (place it with ``HandIndex.set_hand``), with the builder's contact
        settings (the hand spec's own when the builder has none); ``light``: a directional light;
        ``wrist``: how the palm follows the mocap body (``graspforge.hand.mjspec.add_hand``)."""
        if light:
            self.add_light(pos=(0.3, 0.3, 0.6), direction=(-0.5, -0.5, -1.0), name="hand_light")
        c = self.contact
        if c is None:
            add_hand(self.spec, hand, self_collision=self_collision, wrist=wrist)
            return
        add_hand(self.spec, hand, self_collision=self_collision, condim=c.condim,
                 friction=(c.hand_friction, c.torsional_friction, c.rolling_friction), solref=c.solref,
                 solimp=c.solimp, wrist=wrist)

    def add_object(self, obj: SimObject, *, name: str, pos: Sequence[float] = (0.0, 0.0, 0.0),
                   quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0), free: bool = True,
                   friction: float | None = None, weld: str | None = None,
                   visual: tuple[np.ndarray, np.ndarray] | None = None,
                   rgba: Sequence[float] = OBJECT_RGBA) -> str:
        """Add ``obj`` as the body ``name`` at ``pos``/``quat`` (its object frame in the world).

        Collision geoms are the convex parts (``{name}_g{i}``, priority 1 so hand–object contacts
        use the object's friction, ``friction`` overriding ``obj.friction``); ``free`` gives it the
        free joint ``{name}_root``; ``weld`` names an equality welding it to the world where it
        starts (to switch off later); ``visual`` (vertices (V, 3) m, faces (F, 3) int, object frame)
        adds the full mesh as a visual-only geom ``{name}_visual`` (no contacts, group 1) and moves
        the collision parts to group 3. Returns ``name``.
        """
        obj.check()
        c = self.contact or Contact()
        mu = obj.friction if friction is None else friction
        body = self.spec.worldbody.add_body(name=name, pos=pos, quat=quat)
        if free:
            body.add_freejoint(name=f"{name}_root")
        body.explicitinertial = True
        body.mass = obj.mass
        body.ipos = [0.0, 0.0, 0.0]
        body.fullinertia = obj.inertia
        for i, part in enumerate(obj.parts):
            mesh = f"{name}_p{i}"
            self.spec.add_mesh(name=mesh, uservert=np.asarray(part, dtype=float).ravel())
            body.add_geom(name=f"{name}_g{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh, priority=1,
                          condim=c.condim, friction=[mu, c.torsional_friction, c.rolling_friction],
                          solref=c.solref, solimp=c.solimp, rgba=rgba,
                          group=COLLISION_GROUP if visual is not None else 0)
        if visual is not None:
            vertices, faces = visual
            self.spec.add_mesh(name=f"{name}_full", uservert=np.asarray(vertices, dtype=float).ravel(),
                               userface=np.asarray(faces, dtype=np.int32).ravel())
            body.add_geom(name=f"{name}_visual", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_full",
                          contype=0, conaffinity=0, group=VISUAL_GROUP, mass=0.0, rgba=rgba)
        if weld is not None:
            # anchor: the object origin in the world (body2) frame; relpose quaternion 0: MuJoCo takes the
            # relative pose from qpos0, i.e. where the object starts
            self.spec.add_equality(name=weld, type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                                   name1=name, data=np.r_[np.asarray(pos, dtype=float), np.zeros(7), 1.0],
                                   solref=c.solref)
        return name

    def add_table(self, *, size: Sequence[float] = (0.8, 0.8, 0.04), top_z: float = 0.0,
                  friction: float = 0.8, name: str = "table", slide: bool = False) -> str:
        """A box table, ``size`` full (x, y, z) extents in m, centred on the z axis with its top surface
        at ``top_z``; a body of its own (so the hand collides with it). Static, or with ``slide`` on a
        vertical slide joint ``{name}_slide`` (qpos: its height offset, m) for the caller to move
        kinematically: gravity compensated, with an armature of ``TABLE_ARMATURE`` kg, so what rests on it
        does not move it."""
        sx, sy, sz = (float(v) for v in size)
        c = self.contact or Contact()
        body = self.spec.worldbody.add_body(name=name, pos=[0.0, 0.0, top_z - sz / 2],
                                            gravcomp=1.0 if slide else 0.0)
        if slide:
            body.add_joint(name=f"{name}_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0],
                           armature=TABLE_ARMATURE)
        body.add_geom(name=f"{name}_top", type=mujoco.mjtGeom.mjGEOM_BOX, size=[sx / 2, sy / 2, sz / 2],
                      condim=c.condim, friction=[friction, c.torsional_friction, c.rolling_friction],
                      solref=c.solref, solimp=c.solimp, rgba=TABLE_RGBA, group=TABLE_GROUP)
        return name

    def add_camera(self, name: str, *, pos: Sequence[float], quat: Sequence[float], fovy_deg: float) -> str:
        """A fixed camera in the world (MuJoCo convention: looks along its -z, +y up in the image);
        ``fovy_deg`` is the vertical field of view."""
        self.spec.worldbody.add_camera(name=name, pos=pos, quat=quat, fovy=fovy_deg)
        return name

    def add_light(self, *, pos: Sequence[float], direction: Sequence[float], directional: bool = True,
                  name: str = "") -> None:
        """A light at ``pos`` shining along ``direction`` (world frame)."""
        light = self.spec.worldbody.add_light(name=name, pos=pos, dir=direction)
        light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL if directional else mujoco.mjtLightType.mjLIGHT_SPOT

    def compile(self) -> mujoco.MjModel:
        """The compiled model (InvalidInputError naming the model when MuJoCo rejects it)."""
        # Compiled without gravity, then given it: compiling runs the dynamics once, and MjSpec turns
        # that step's warnings into errors; an absurd gravity must fail a candidate, not the model.
        gravity = np.array(self.spec.option.gravity)
        self.spec.option.gravity = [0.0, 0.0, 0.0]
        try:
            model = self.spec.compile()
        except ValueError as exc:
            raise InvalidInputError(f"model '{self.spec.modelname}': MuJoCo cannot compile it ({exc})") from None
        finally:
            self.spec.option.gravity = gravity
        model.opt.gravity[:] = gravity
        return model


def _set_physics(option: mujoco.MjOption, physics: Physics, gravity: Sequence[float]) -> None:
    option.timestep = physics.timestep
    option.integrator = _INTEGRATORS[physics.integrator]
    option.cone = _CONES[physics.cone]
    option.impratio = physics.impratio
    option.solver = _SOLVERS[physics.solver]
    option.iterations = physics.iterations
    option.ls_iterations = physics.ls_iterations
    option.tolerance = physics.tolerance
    option.gravity = gravity
    for flag, value in physics.flags.items():
        disable = getattr(mujoco.mjtDisableBit, f"mjDSBL_{flag.upper()}", None)
        enable = getattr(mujoco.mjtEnableBit, f"mjENBL_{flag.upper()}", None)
        if disable is not None and value == "disable":
            option.disableflags |= int(disable)
        elif enable is not None and value == "enable":
            option.enableflags |= int(enable)
        elif (disable, enable) == (None, None) or value not in ("enable", "disable"):
            raise InvalidInputError(f"physics.flags: unknown MuJoCo flag or value {flag}={value!r}")

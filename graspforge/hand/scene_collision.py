"""Batched collision of many hand configurations against one static scene (objects + table).

``SceneCollider`` is built once per scene: every object's convex parts (``fcl.Convex`` shapes made
once per object, ``ConvexObject``) go into one ``DynamicAABBTreeCollisionManager`` per object, at the
object's world pose, and the
table is the half-space below its top surface. A batch of N hand configurations is checked in
three steps, each cheaper than the next:

1. forward kinematics of all N configurations at once (numpy) → every hand primitive's world
   transform, (N, P, 4, 4);
2. the table: each primitive's lowest point against the top surface, exactly and vectorised;
3. the objects: each primitive's world AABB (grown by the margin) against each object's world
   AABB, vectorised; only the (configuration, primitive, object) triples whose boxes overlap go to
   FCL's narrow phase (GJK on the primitive, grown by the margin, against the object's parts). A
   negative margin shrinks the primitives: a configuration then hits only what it penetrates deeper.

Primitives are the hand spec's capsules, boxes and spheres: the same geometry as MuJoCo's model
and ``HandCollision`` (docs/hand.md). ``graspforge.hand.grasp_filter`` keeps the collision-free scene
grasps with it. ``HandPrimitives``, its base, holds the primitives without FCL (steps 1 and 2), for
colliders that need no meshes (``graspforge.hand.cloud_collision``). Units: metres, world frame,
quaternions (w, x, y, z).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import fcl
import numpy as np
import trimesh

from graspforge.core.errors import InvalidInputError
from graspforge.core.transforms import quat_to_matrix
from graspforge.hand.kinematics import forward_kinematics
from graspforge.hand.spec import GeomSpec, HandSpec

FREE, TABLE, OBJECT = 0, 1, 2


def _grown_geometry(g: GeomSpec, margin: float) -> fcl.CollisionGeometry:
    """The fcl shape of a primitive grown by ``margin``, shrunk where it is negative (exact for capsules and
    spheres)."""
    if g.type == "capsule":
        return fcl.Capsule(g.radius + margin, g.length)
    if g.type == "box":
        return fcl.Box(*(2.0 * (np.asarray(g.half_size) + margin)))
    return fcl.Sphere(g.radius + margin)


def _half_extents(g: GeomSpec) -> np.ndarray:
    """(3,) half extents of a primitive's bounding box in its own frame (capsule axis = local z)."""
    if g.type == "capsule":
        return np.array([g.radius, g.radius, g.length / 2 + g.radius])
    if g.type == "box":
        return np.asarray(g.half_size, dtype=float)
    return np.full(3, g.radius)


def thinnest(hand: HandSpec) -> float:
    """The smallest half extent of any of the hand's primitives, m (a capsule's or sphere's radius)."""
    return min(float(np.min(_half_extents(g))) for link in hand.links for g in link.geoms)


def _hull(points: np.ndarray) -> tuple[fcl.Convex, np.ndarray]:
    hull = trimesh.convex.convex_hull(np.asarray(points, dtype=float))
    faces = np.hstack([np.full((len(hull.faces), 1), 3), hull.faces]).ravel()
    vertices = np.asarray(hull.vertices, dtype=float)
    return fcl.Convex(vertices, len(hull.faces), faces), vertices


def convex_shape(points: np.ndarray) -> fcl.Convex:
    """An ``fcl.Convex`` of the convex hull of ``points`` (n, 3) m."""
    return _hull(points)[0]


@dataclass(frozen=True)
class ConvexObject:
    """An object as FCL convex shapes, made once and placed in any number of scenes.

    ``shapes``: one ``fcl.Convex`` per convex part (object frame); ``vertices`` (V, 3) m: every hull vertex.
    """

    shapes: tuple[fcl.Convex, ...]
    vertices: np.ndarray

    @classmethod
    def from_parts(cls, parts: Sequence[np.ndarray]) -> ConvexObject:
        """From convex parts, (n_i, 3) m each, object frame."""
        hulls = [_hull(p) for p in parts]
        return cls(tuple(h[0] for h in hulls), np.vstack([h[1] for h in hulls]))


class HandPrimitives:
    """The hand's primitives as arrays, placed by forward kinematics, and their reach below a table top.

    Args:
        hand: the hand spec.
        table_top_z: height of the table's top surface (m, world); None: no table.
        table_size_xy: full x, y extents of the table (centred on the z axis), m.
    """

    def __init__(self, hand: HandSpec, *, table_top_z: float | None = 0.0,
                 table_size_xy: tuple[float, float] = (np.inf, np.inf)) -> None:
        self.hand = hand
        self._geoms = [g for link in hand.links for g in link.geoms]
        self._link_of = np.array([li for li, link in enumerate(hand.links) for _ in link.geoms])
        self._palm = np.flatnonzero(self._link_of == 0)  # the primitives placed by the wrist pose alone
        local = np.tile(np.eye(4), (len(self._geoms), 1, 1))
        for k, g in enumerate(self._geoms):
            local[k, :3, :3] = g.rotation
            local[k, :3, 3] = g.centre
        self._local = local
        self._half = np.stack([_half_extents(g) for g in self._geoms])  # (P, 3)
        self._kind = np.array([g.type for g in self._geoms])
        self._radius = np.array([g.radius for g in self._geoms])
        self._seg_half = np.array([g.length / 2 if g.type == "capsule" else 0.0 for g in self._geoms])
        self.table_top_z = table_top_z
        self.table_half_xy = np.asarray(table_size_xy, dtype=float) / 2

    def primitive_transforms(self, wrist_pos: np.ndarray, wrist_quat: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """(N, P, 4, 4) world transforms of every hand primitive for N configurations
        (wrist_pos (N, 3) m, wrist_quat (N, 4) wxyz, theta (N, J) or (J,) rad; couplings applied)."""
        frames = forward_kinematics(self.hand, wrist_pos, wrist_quat, self.hand.couple(np.asarray(theta, float)))
        return frames[:, self._link_of] @ self._local

    def _below_table(self, t: np.ndarray, prims: np.ndarray | slice = slice(None)) -> np.ndarray:
        """(N, P) bool: primitives ``prims`` (world transforms ``t`` (N, P, 4, 4)) reaching below the table top
        (within the table's x, y extent)."""
        rot, centre = t[..., :3, :3], t[..., :3, 3]
        z = centre[..., 2]
        kind, radius, half = self._kind[prims], self._radius[prims], self._half[prims]
        low_capsule = z - np.abs(rot[..., 2, 2]) * self._seg_half[prims] - radius
        low_box = z - np.einsum("npj,pj->np", np.abs(rot[..., 2, :]), half)
        low_sphere = z - radius
        low = np.where(kind == "capsule", low_capsule, np.where(kind == "box", low_box, low_sphere))
        over = (np.abs(centre[..., :2]) <= self.table_half_xy).all(axis=-1)
        return (low < self.table_top_z) & over


class SceneCollider(HandPrimitives):
    """Collision of hand configurations with a static scene.

    Args:
        hand: the hand spec.
        objects: per scene object, its shapes (``ConvexObject``) and its pose ((4, 4) object frame → world).
        table_top_z: height of the table's top surface (m, world); None: no table.
        table_size_xy: full x, y extents of the table (centred on the z axis), m.
        margin: clearance required from other objects (m); negative: the depth to which the hand may
            penetrate them. The table must not be penetrated.
    """

    def __init__(self, hand: HandSpec, objects: Sequence[tuple[ConvexObject, np.ndarray]], *,
                 table_top_z: float | None = 0.0, table_size_xy: tuple[float, float] = (np.inf, np.inf),
                 margin: float = 0.0) -> None:
        if margin <= -thinnest(hand):
            raise InvalidInputError(f"collision margin {margin} m shrinks the hand's thinnest primitive "
                                    f"({thinnest(hand)} m) away")
        super().__init__(hand, table_top_z=table_top_z, table_size_xy=table_size_xy)
        self._prims = [fcl.CollisionObject(_grown_geometry(g, margin), fcl.Transform()) for g in self._geoms]
        self.margin = margin
        self._managers: list[fcl.DynamicAABBTreeCollisionManager] = []
        boxes = []
        for shapes, pose in objects:
            pose = np.asarray(pose, dtype=float)
            manager = fcl.DynamicAABBTreeCollisionManager()
            placed = fcl.Transform(pose[:3, :3], pose[:3, 3])
            manager.registerObjects([fcl.CollisionObject(shape, placed) for shape in shapes.shapes])
            manager.setup()
            self._managers.append(manager)
            world = shapes.vertices @ pose[:3, :3].T + pose[:3, 3]
            grow = max(margin, 0.0)
            boxes.append((world.min(axis=0) - grow, world.max(axis=0) + grow))
        self._obj_lo = np.array([b[0] for b in boxes]).reshape(-1, 3)
        self._obj_hi = np.array([b[1] for b in boxes]).reshape(-1, 3)
        self.narrow_checks = 0  # FCL narrow-phase queries run (for the benchmark)

    @property
    def n_objects(self) -> int:
        return len(self._managers)

    def check(self, wrist_pos: np.ndarray, wrist_quat: np.ndarray, theta: np.ndarray,
              ignore: np.ndarray | None = None, only: np.ndarray | None = None) -> np.ndarray:
        """What each of N hand configurations hits: (N,) int8, ``FREE``, ``TABLE`` or ``OBJECT``.

        ``ignore``: (N,) int, per configuration the index of an object not to check (the grasped
        object itself, whose contact simulate has judged), -1 for none; ``only``: (N,) int, per
        configuration the one object to check (the grasped object on the approach). The table is
        checked first.
        """
        wrist_pos = np.asarray(wrist_pos, dtype=float).reshape(-1, 3)
        n = len(wrist_pos)
        wrist_quat = np.asarray(wrist_quat, dtype=float).reshape(n, 4)
        theta = np.asarray(theta, dtype=float)
        theta = np.broadcast_to(theta, (n, theta.shape[-1]))
        ignore = np.full(n, -1) if ignore is None else np.asarray(ignore).reshape(n)
        out = np.zeros(n, dtype=np.int8)
        if self.table_top_z is not None:  # the palm needs no finger kinematics: a palm below the table decides
            root = np.zeros((n, 4, 4))
            root[:, :3, :3], root[:, :3, 3], root[:, 3, 3] = quat_to_matrix(wrist_quat), wrist_pos, 1.0
            out[self._below_table(root[:, None] @ self._local[self._palm], self._palm).any(axis=1)] = TABLE
        rows = np.flatnonzero(out == FREE)
        if len(rows):
            t = self.primitive_transforms(wrist_pos[rows], wrist_quat[rows], theta[rows])  # (R, P, 4, 4)
            out[rows] = self.check_placed(t, ignore[rows], None if only is None else np.asarray(only).reshape(n)[rows])
        return out

    def check_placed(self, t: np.ndarray, ignore: np.ndarray | None = None,
                     only: np.ndarray | None = None) -> np.ndarray:
        """What each of N hands hits, given as every primitive's world transform ``t`` (N, P, 4, 4)
        (``primitive_transforms``): (N,) int8, ``FREE``, ``TABLE`` or ``OBJECT``; ``ignore``, ``only`` as
        in ``check``."""
        n = len(t)
        ignore = np.full(n, -1) if ignore is None else np.asarray(ignore).reshape(n)
        out = np.zeros(n, dtype=np.int8)
        rows = np.arange(n)
        if self.table_top_z is not None:
            below = self._below_table(t).any(axis=1)
            out[below] = TABLE
            rows, t = rows[~below], t[~below]  # only configurations clear of the table go on
        if not self.n_objects or not len(rows):
            return out
        centre, rot = t[..., :3, 3], t[..., :3, :3]  # (R, P, 3), (R, P, 3, 3)
        # world AABB half extents (they contain a shrunk primitive's, as every row of |rot| sums to >= 1)
        reach = np.einsum("npij,pj->npi", np.abs(rot), self._half) + self.margin
        lo, hi = centre - reach, centre + reach
        overlap = ((lo[:, :, None, :] <= self._obj_hi[None, None])
                   & (hi[:, :, None, :] >= self._obj_lo[None, None])).all(-1)  # (R, P, K)
        overlap &= (np.arange(self.n_objects)[None, :] != ignore[rows, None])[:, None, :]
        if only is not None:
            overlap &= (np.arange(self.n_objects)[None, :] == np.asarray(only).reshape(n)[rows, None])[:, None, :]
        request = fcl.CollisionRequest()
        for r in np.flatnonzero(overlap.any(axis=(1, 2))):
            i = rows[r]
            for p, k in zip(*np.nonzero(overlap[r])):
                prim = self._prims[p]
                m = t[r, p]
                prim.setTransform(fcl.Transform(m[:3, :3], m[:3, 3]))
                data = fcl.CollisionData(request=request)
                self._managers[k].collide(prim, data, fcl.defaultCollisionCallback)
                self.narrow_checks += 1
                if data.result.is_collision:
                    out[i] = OBJECT
                    break
        return out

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
and ``HandCollision`` (docs/hand.md).

``SceneGraspFilter`` moves the simulated grasps of every object of a scene (``ObjectGrasps``, object
frame) into the scene and keeps the collision-free ones (paper §IV-B): all the scene's grasps are
checked together, one batch per pose of ``POSES`` (per sampled pose of the approach), each batch only
with the grasps that survived the previous one. Units: metres, world frame, quaternions (w, x, y, z).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import fcl
import numpy as np
import trimesh

from graspforge.core.errors import InvalidInputError
from graspforge.core.transforms import matrix_to_quat, quat_to_matrix
from graspforge.hand.kinematics import forward_kinematics
from graspforge.hand.spec import GeomSpec, HandSpec

FREE, TABLE, OBJECT = 0, 1, 2
#: The checks in the order they run: the open hand at a pre-grasp pose backed off along the approach, the
#: open hand at the wrist pose, the hand at its final θ, the open hand on its straight approach between the
#: pre-grasp and the wrist pose. A removed grasp counts under the first that hit.
POSES = ("pregrasp", "open", "grasp", "approach")
#: Why a grasp was removed, its first hit: ``<pose>_table`` or ``<pose>_object`` (another object), or
#: ``approach_own``: the approach sweeps the open hand through the grasp's own object.
REMOVAL_REASONS = (*(f"{pose}_{hit}" for pose in POSES for hit in ("table", "object")), "approach_own")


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


def _thinnest(hand: HandSpec) -> float:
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


class SceneCollider:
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
        if margin <= -_thinnest(hand):
            raise InvalidInputError(f"collision margin {margin} m shrinks the hand's thinnest primitive "
                                    f"({_thinnest(hand)} m) away")
        self.hand = hand
        geoms = [(li, g) for li, link in enumerate(hand.links) for g in link.geoms]
        self._link_of = np.array([li for li, _ in geoms])
        self._palm = np.flatnonzero(self._link_of == 0)  # the primitives placed by the wrist pose alone
        local = np.tile(np.eye(4), (len(geoms), 1, 1))
        for k, (_, g) in enumerate(geoms):
            local[k, :3, :3] = g.rotation
            local[k, :3, 3] = g.centre
        self._local = local
        self._half = np.stack([_half_extents(g) for _, g in geoms])  # (P, 3)
        self._kind = np.array([g.type for _, g in geoms])
        self._radius = np.array([g.radius for _, g in geoms])
        self._seg_half = np.array([g.length / 2 if g.type == "capsule" else 0.0 for _, g in geoms])
        self._prims = [fcl.CollisionObject(_grown_geometry(g, margin), fcl.Transform()) for _, g in geoms]
        self.margin = margin
        self.table_top_z = table_top_z
        self.table_half_xy = np.asarray(table_size_xy, dtype=float) / 2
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

    def primitive_transforms(self, wrist_pos: np.ndarray, wrist_quat: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """(N, P, 4, 4) world transforms of every hand primitive for N configurations
        (wrist_pos (N, 3) m, wrist_quat (N, 4) wxyz, theta (N, J) or (J,) rad; couplings applied)."""
        frames = forward_kinematics(self.hand, wrist_pos, wrist_quat, self.hand.couple(np.asarray(theta, float)))
        return frames[:, self._link_of] @ self._local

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


@dataclass(frozen=True)
class ObjectGrasps:
    """One object's simulated grasps, object frame, as they are moved into scenes.

    Every one of the object's N candidates: ``point_index_all``, ``type_index_all`` (N,); ``points`` (P, 3) m,
    the grasp point of each point index. The V valid grasps: ``candidate``, ``point_index``, ``type_index``,
    ``robust`` (V,); ``depth_m`` (V,) m; ``point`` (V, 3) m; ``wrist_pos`` (V, 3) m; ``wrist_quat`` (V, 4) wxyz;
    ``wrist_rot`` (V, 3, 3) its rotation matrix (palm → object); ``theta`` (V, J) rad.
    """

    point_index_all: np.ndarray
    type_index_all: np.ndarray
    points: np.ndarray
    candidate: np.ndarray
    point_index: np.ndarray
    type_index: np.ndarray
    robust: np.ndarray
    depth_m: np.ndarray
    point: np.ndarray
    wrist_pos: np.ndarray
    wrist_quat: np.ndarray
    wrist_rot: np.ndarray
    theta: np.ndarray

    @classmethod
    def from_simulated(cls, candidates: dict[str, np.ndarray], valid: np.ndarray,
                       simulated: dict[str, np.ndarray]) -> ObjectGrasps:
        """From every candidate's ``point_index``, ``type_index``, ``depth_m`` (N,) and ``point`` (N, 3), the
        ``valid`` mask (N,), and the valid grasps' simulated ``candidate``, ``robust``, ``wrist_pos``,
        ``wrist_quat``, ``theta`` and ``wrist_shift`` (V, 3) m.

        A grasp the simulate stage re-centred (its wrist moved by ``wrist_shift`` s from the candidate's)
        keeps its point index, and its ``point`` and ``depth_m`` are those of the moved wrist: the shift's
        part along the approach a deepens the grasp (depth + s·a), the rest moves its point
        (p + s − (s·a) a), so the candidate's wrist at (point, depth) is the simulated wrist."""
        rows = np.flatnonzero(valid)
        point_index = candidates["point_index"]
        _, first = np.unique(point_index, return_index=True)
        points = np.zeros((int(point_index.max()) + 1 if len(point_index) else 0, 3))
        points[point_index[first]] = candidates["point"][first]
        shift = simulated["wrist_shift"].astype(float).reshape(-1, 3)
        wrist_rot = quat_to_matrix(simulated["wrist_quat"].astype(float)).reshape(-1, 3, 3)
        approach = wrist_rot[:, :, 0]
        along = np.sum(shift * approach, axis=1)
        return cls(point_index_all=point_index, type_index_all=candidates["type_index"], points=points,
                   candidate=simulated["candidate"], point_index=point_index[rows],
                   type_index=candidates["type_index"][rows], robust=simulated["robust"],
                   depth_m=candidates["depth_m"][rows] + along,
                   point=points[point_index[rows]] + shift - along[:, None] * approach,
                   wrist_pos=simulated["wrist_pos"], wrist_quat=simulated["wrist_quat"], wrist_rot=wrist_rot,
                   theta=simulated["theta"])


@dataclass(frozen=True)
class PlacedObject:
    """A scene object: segmentation label ``instance``, ``object_id``, ``pose`` (4, 4) object → world, its
    ``shapes``, and its ``grasps`` (None: none were simulated)."""

    instance: int
    object_id: str
    pose: np.ndarray
    shapes: ConvexObject
    grasps: ObjectGrasps | None


@dataclass
class FilteredScene:
    """What ``SceneGraspFilter`` found in one scene, as table columns.

    ``grasps``: per surviving grasp ``instance``, ``object_id``, ``candidate``, ``point_index``, ``type_index``,
    ``grasp_type``, ``robust``, ``depth_m``, ``point`` (S, 3), ``wrist_pos`` (S, 3), ``wrist_quat`` (S, 4) and
    ``theta`` (S, J), world frame. ``points``: per (object, grasp point, grasp type) with a candidate its
    ``instance``, ``object_id``, ``point_index``, ``type_index``, ``point`` (G, 3) world and counts of
    ``candidates``, ``valid`` and ``kept`` grasps. ``counts``: ``objects``, ``objects_without_grasps``,
    ``grasps_in`` (valid grasps moved in), ``kept``, and the grasps removed per ``REMOVAL_REASONS``.
    ``checks``: hand configurations checked.
    """

    grasps: dict[str, Any]
    points: dict[str, Any]
    counts: dict[str, int]
    checks: int


class SceneGraspFilter:
    """Moves object grasps into scenes and keeps those whose hand clears the other objects and the table.

    Args:
        hand: the hand spec.
        margin: clearance the hand keeps from the other objects, m (the table must not be penetrated).
        pregrasp: back-off of the pre-grasp pose along the approach axis (palm +x), m.
        approach_step: largest spacing of the open-hand poses checked on the approach, m.
        approach_tolerance: how deep the open hand may penetrate the grasped object on the approach, m.
    """

    def __init__(self, hand: HandSpec, *, margin: float, pregrasp: float, approach_step: float,
                 approach_tolerance: float) -> None:
        if approach_step <= 0 or not 0 <= approach_tolerance < _thinnest(hand):
            raise InvalidInputError(f"approach step must be > 0 m and tolerance in [0, {_thinnest(hand)}) m (the "
                                    f"hand's thinnest primitive), got {approach_step} and {approach_tolerance}")
        self.hand, self.margin, self.pregrasp, self.tolerance = hand, margin, pregrasp, approach_tolerance
        self.open_theta = np.array([hand.couple(g.open) for g in hand.grasp_types])  # (T, J) rad
        n = int(np.ceil(pregrasp / approach_step - 1e-9)) if pregrasp > 0 else 0
        #: back-offs of the approach's open-hand poses, m, from the pre-grasp's to the nearest the wrist pose
        self.sweep = pregrasp * np.arange(n, 0, -1) / n if n else np.zeros(0)

    def __call__(self, objects: Sequence[PlacedObject], table_size_xy: tuple[float, float]) -> FilteredScene:
        """Filter the grasps of every object of one scene (table top at z = 0, centred on the z axis)."""
        placed = [(o.shapes, o.pose) for o in objects]
        collider = SceneCollider(self.hand, placed, table_top_z=0.0, table_size_xy=table_size_xy, margin=self.margin)
        moved = _merge([self._moved(k, o) for k, o in enumerate(objects) if o.grasps is not None])
        n_in = len(moved.get("candidate", []))
        alive = np.ones(n_in, dtype=bool)
        removed: Counter = Counter()
        checks = self._check(collider, moved, alive, removed) if n_in else 0
        if len(self.sweep) and alive.any():
            checks += self._check_approach(collider, self._own_collider(placed), moved, alive, removed)
        kept = {name: (values[alive] if isinstance(values, np.ndarray) else [v for v, a in zip(values, alive) if a])
                for name, values in moved.items() if name not in ("k", "wrist_rot", "open_theta")}
        kept["grasp_type"] = [self.hand.grasp_types[int(t)].name for t in kept.get("type_index", [])]
        start, point_cols = 0, []
        for o in objects:
            if o.grasps is not None:
                n = len(o.grasps.candidate)
                point_cols.append(_grasp_points(o, alive[start:start + n]))
                start += n
        counts = {"objects": len(objects), "objects_without_grasps": sum(o.grasps is None for o in objects),
                  "grasps_in": n_in, "kept": int(alive.sum()), **{r: removed[r] for r in REMOVAL_REASONS}}
        return FilteredScene(grasps=kept, points=_merge(point_cols), counts=counts, checks=checks)

    def _moved(self, k: int, o: PlacedObject) -> dict[str, Any]:
        """Columns of object ``k``'s valid grasps moved by its pose into the scene."""
        g = o.grasps
        rot, pos = o.pose[:3, :3], o.pose[:3, 3]
        n = len(g.candidate)
        return {"k": np.full(n, k), "instance": np.full(n, o.instance), "object_id": [o.object_id] * n,
                "candidate": g.candidate, "point_index": g.point_index, "type_index": g.type_index,
                "robust": g.robust, "depth_m": g.depth_m, "theta": g.theta, "point": g.point @ rot.T + pos,
                "wrist_rot": rot @ g.wrist_rot, "wrist_pos": g.wrist_pos.astype(float).reshape(-1, 3) @ rot.T + pos,
                "open_theta": self.open_theta[g.type_index]}

    def _check(self, collider: SceneCollider, moved: dict[str, Any], alive: np.ndarray, removed: Counter) -> int:
        """Check the moved grasps pose by pose (``POSES``), clearing ``alive`` and counting ``removed`` per
        hit; set their world ``wrist_quat``; return the configurations checked."""
        wrist_quat = matrix_to_quat(moved["wrist_rot"]).reshape(-1, 4)
        poses = {"pregrasp": (moved["wrist_pos"] - self.pregrasp * moved["wrist_rot"][:, :, 0], moved["open_theta"]),
                 "open": (moved["wrist_pos"], moved["open_theta"]),
                 "grasp": (moved["wrist_pos"], moved["theta"].astype(float))}
        checks = 0
        for pose in POSES[:3]:
            idx = np.flatnonzero(alive)
            if not len(idx):
                break
            at, theta = poses[pose]
            hit = collider.check(at[idx], wrist_quat[idx], theta[idx], ignore=moved["k"][idx])
            checks += len(idx)
            removed[f"{pose}_table"] += int((hit == TABLE).sum())
            removed[f"{pose}_object"] += int(((hit != FREE) & (hit != TABLE)).sum())
            alive[idx[hit != FREE]] = False
        moved["wrist_quat"] = wrist_quat
        return checks

    def _own_collider(self, placed: list[tuple[ConvexObject, np.ndarray]]) -> SceneCollider:
        """The scene's objects, the hand shrunk by the approach tolerance, no table: the grasped object on the
        approach."""
        return SceneCollider(self.hand, placed, table_top_z=None, margin=-self.tolerance)

    def _check_approach(self, collider: SceneCollider, own: SceneCollider, moved: dict[str, Any],
                        alive: np.ndarray, removed: Counter) -> int:
        """Check the open hand of the surviving grasps on the approach, one batch per back-off of ``sweep``:
        the poses strictly between the pre-grasp and the wrist pose against the table and the other objects
        (``collider``), then every pose from the pre-grasp on against the grasped object (``own``); clear
        ``alive``, count ``removed``; return the configurations checked. The open hand's kinematics is
        computed once, at the wrist pose: an approach pose only translates it."""
        idx = np.flatnonzero(alive)
        at_wrist = collider.primitive_transforms(moved["wrist_pos"][idx], moved["wrist_quat"][idx],
                                                 moved["open_theta"][idx])  # (A, P, 4, 4)
        approach = moved["wrist_rot"][idx, :, 0]  # (A, 3)
        checks = 0
        for against in ("others", "own"):
            for back in (self.sweep[1:] if against == "others" else self.sweep):
                live = np.flatnonzero(alive[idx])
                if not len(live):
                    return checks
                t = at_wrist[live].copy()
                t[..., :3, 3] -= back * approach[live, None, :]
                k = moved["k"][idx[live]]
                if against == "others":
                    hit = collider.check_placed(t, ignore=k)
                    removed["approach_table"] += int((hit == TABLE).sum())
                    removed["approach_object"] += int((hit == OBJECT).sum())
                else:
                    hit = own.check_placed(t, only=k)
                    removed["approach_own"] += int((hit != FREE).sum())
                checks += len(live)
                alive[idx[live[hit != FREE]]] = False
        return checks


def _grasp_points(o: PlacedObject, alive: np.ndarray) -> dict[str, Any]:
    """Per (grasp point, type) of one scene object: its candidates, valid and kept counts, and the point (world)."""
    g = o.grasps
    n_types = int(g.type_index_all.max()) + 1 if len(g.type_index_all) else 1
    key = g.point_index_all.astype(np.int64) * n_types + g.type_index_all
    keys, n_cand = np.unique(key, return_counts=True)
    valid_key = g.point_index.astype(np.int64) * n_types + g.type_index
    n_valid = np.bincount(np.searchsorted(keys, valid_key), minlength=len(keys))
    n_kept = np.bincount(np.searchsorted(keys, valid_key[alive]), minlength=len(keys))
    point_index = keys // n_types
    points_world = g.points @ o.pose[:3, :3].T + o.pose[:3, 3]
    return {"instance": np.full(len(keys), o.instance), "object_id": [o.object_id] * len(keys),
            "point_index": point_index, "type_index": keys % n_types, "point": points_world[point_index],
            "candidates": n_cand, "valid": n_valid, "kept": n_kept}


def _merge(parts: list[dict[str, Any]]) -> dict[str, Any]:
    """Concatenate per-object column dicts (lists of names stay lists)."""
    if not parts:
        return {}
    out = {}
    for name in parts[0]:
        values = [p[name] for p in parts]
        out[name] = [v for part in values for v in part] if isinstance(values[0], list) else np.concatenate(values)
    return out

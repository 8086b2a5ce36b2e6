"""The hand as python-fcl collision geometry at any configuration.

One ``fcl.CollisionObject`` per primitive, kept in a DynamicAABBTree manager and moved with
``setTransform``. The batched check of many wrist poses at one theta (the sample stage's
pre-filter) moves the *object* into the palm frame instead of the hand: the hand is then built
once per theta and each pose costs one transform update and one manager query.
"""

from __future__ import annotations

import fcl
import numpy as np

from graspforge.core.errors import InvalidInputError
from graspforge.core.transforms import quat_to_matrix
from graspforge.hand.kinematics import forward_kinematics
from graspforge.hand.spec import GeomSpec, HandSpec


def fcl_geometry(g: GeomSpec) -> fcl.CollisionGeometry:
    """The fcl shape of one primitive, in the primitive's own frame (capsule along local z)."""
    if g.type == "capsule":
        return fcl.Capsule(g.radius, g.length)
    if g.type == "box":
        return fcl.Box(*(2.0 * np.asarray(g.half_size)))
    return fcl.Sphere(g.radius)


def _pose_matrix(pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = quat_to_matrix(np.asarray(quat, dtype=float))
    t[:3, 3] = pos
    return t


class HandCollision:
    """FCL collision geometry of ``hand``.

    Example::

        hc = HandCollision(hand).set_pose(wrist_pos, wrist_quat_wxyz, theta)
        hc.collide(obj)        # obj: fcl.CollisionObject in the same (world) frame
    """

    def __init__(self, hand: HandSpec) -> None:
        self.hand = hand
        self.geom_link: list[int] = []  # link index of each primitive
        self._local: list[np.ndarray] = []  # (4, 4) primitive → link transforms
        self.objects: list[fcl.CollisionObject] = []
        for li, link in enumerate(hand.links):
            for g in link.geoms:
                local = np.eye(4)
                local[:3, :3] = g.rotation
                local[:3, 3] = g.centre
                self.geom_link.append(li)
                self._local.append(local)
                self.objects.append(fcl.CollisionObject(fcl_geometry(g), fcl.Transform()))
        self._local_stack = np.stack(self._local)
        self._link_of = np.asarray(self.geom_link)
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        self.manager.registerObjects(self.objects)
        self.manager.setup()
        self.world_transforms = np.tile(np.eye(4), (len(self.objects), 1, 1))
        self.set_pose(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(hand.n_joints))

    def set_pose(self, wrist_pos: np.ndarray, wrist_quat: np.ndarray, theta: np.ndarray) -> HandCollision:
        """Move the geometry: wrist_pos (3,) metres, wrist_quat (4,) (w, x, y, z), theta (J,) radians.

        Couplings are applied to theta first. Returns self.
        """
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.hand.n_joints,):
            raise InvalidInputError(f"theta must have shape ({self.hand.n_joints},), got {theta.shape}")
        frames = forward_kinematics(self.hand, wrist_pos, wrist_quat, self.hand.couple(theta))
        self.world_transforms = frames[self._link_of] @ self._local_stack
        for obj, t in zip(self.objects, self.world_transforms):
            obj.setTransform(fcl.Transform(t[:3, :3], t[:3, 3]))
        self.manager.update()
        return self

    def collide(self, obj: fcl.CollisionObject) -> bool:
        """Whether the hand intersects ``obj`` (same frame as the wrist pose)."""
        data = fcl.CollisionData(request=fcl.CollisionRequest())
        self.manager.collide(obj, data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)

    def colliding_links(self, obj: fcl.CollisionObject) -> set[int]:
        """Indices of the hand links that intersect ``obj``."""
        req = fcl.CollisionRequest()
        return {li for li, o in zip(self.geom_link, self.objects) if fcl.collide(o, obj, req, fcl.CollisionResult())}

    def distance(self, obj: fcl.CollisionObject) -> float:
        """Minimum distance (metres) between the hand and ``obj``; 0 when they intersect."""
        if self.collide(obj):
            return 0.0
        data = fcl.DistanceData(request=fcl.DistanceRequest())
        self.manager.distance(obj, data, fcl.defaultDistanceCallback)
        return float(max(data.result.min_distance, 0.0))

    def penetration(self, obj: fcl.CollisionObject) -> float:
        """Largest contact penetration depth (metres) between the hand and ``obj``; 0 when free."""
        req = fcl.CollisionRequest(num_max_contacts=64, enable_contact=True)
        depth = 0.0
        for o in self.objects:
            res = fcl.CollisionResult()
            if fcl.collide(o, obj, req, res):
                depth = max(depth, max(c.penetration_depth for c in res.contacts))
        return float(depth)

    def self_collisions(self, wrist_pos: np.ndarray, wrist_quat: np.ndarray, theta: np.ndarray,
                        clearance: float = 0.0) -> list[tuple[str, str, float]]:
        """Pairs of non-adjacent links (neither is the other's parent) closer than ``clearance``
        (metres; 0 = intersecting), with their distance, at the given configuration."""
        self.set_pose(wrist_pos, wrist_quat, theta)
        links = self.hand.links
        out = []
        for a in range(len(self.objects)):
            for b in range(a + 1, len(self.objects)):
                la, lb = self.geom_link[a], self.geom_link[b]
                if la == lb or links[la].parent == lb or links[lb].parent == la:
                    continue
                res = fcl.DistanceResult()
                d = fcl.distance(self.objects[a], self.objects[b], fcl.DistanceRequest(), res)
                if fcl.collide(self.objects[a], self.objects[b], fcl.CollisionRequest(), fcl.CollisionResult()):
                    d = -1.0
                if d < clearance or d <= 0.0:
                    out.append((links[la].name, links[lb].name, float(max(d, -1.0))))
        return out

    def collide_many(self, obj: fcl.CollisionObject, wrist_pos: np.ndarray, wrist_quat: np.ndarray,
                     theta: np.ndarray) -> np.ndarray:
        """Collision of the hand at one theta, at N wrist poses, against one object.

        Args:
            obj: the object, its transform in the world (object) frame; restored on return.
            wrist_pos: (N, 3) float, metres, world frame. wrist_quat: (N, 4) float, (w, x, y, z).
            theta: (J,) float, radians.

        Returns:
            (N,) bool, True where the hand intersects the object.
        """
        wrist_pos = np.asarray(wrist_pos, dtype=float).reshape(-1, 3)
        wrist_quat = np.asarray(wrist_quat, dtype=float).reshape(-1, 4)
        if len(wrist_pos) != len(wrist_quat):
            raise InvalidInputError(f"wrist_pos and wrist_quat differ in length: {len(wrist_pos)} vs {len(wrist_quat)}")
        self.set_pose(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), theta)
        saved = obj.getTransform()
        obj_world = _pose_matrix(obj.getTranslation(), obj.getQuatRotation())
        rot_t = np.swapaxes(quat_to_matrix(wrist_quat), 1, 2)  # world → palm rotations
        # object pose in the palm frame: R_w^T (R_o, p_o - p_w)
        obj_rot = rot_t @ obj_world[:3, :3]
        obj_pos = np.einsum("nij,nj->ni", rot_t, obj_world[:3, 3] - wrist_pos)
        out = np.zeros(len(wrist_pos), dtype=bool)
        request = fcl.CollisionRequest()
        callback = fcl.defaultCollisionCallback
        for n in range(len(wrist_pos)):
            obj.setTransform(fcl.Transform(obj_rot[n], obj_pos[n]))
            data = fcl.CollisionData(request=request)
            self.manager.collide(obj, data, callback)
            out[n] = data.result.is_collision
        obj.setTransform(saved)
        return out

"""Scene grasps: object grasps moved into a scene and kept where the hand is collision-free (paper §IV-B).

``SceneGraspFilter`` moves the simulated grasps of every object of a scene (``ObjectGrasps``, object
frame) into the scene and checks them with ``graspforge.hand.scene_collision.SceneCollider``: all the
scene's grasps together, one batch per pose of ``POSES`` (per sampled pose of the approach), each batch
only with the grasps that survived the previous one. Units: metres, world frame, quaternions (w, x, y, z).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from graspforge.core.errors import InvalidInputError
from graspforge.core.transforms import matrix_to_quat, quat_to_matrix
from graspforge.hand.scene_collision import FREE, OBJECT, TABLE, ConvexObject, SceneCollider, thinnest
from graspforge.hand.spec import HandSpec

#: The checks in the order they run: the open hand at a pre-grasp pose backed off along the approach, the
#: open hand at the wrist pose, the hand at its final θ, the hand on its way from the open pose to θ at the
#: wrist pose, the open hand on its straight approach between the pre-grasp and the wrist pose. A removed
#: grasp counts under the first that hit.
POSES = ("pregrasp", "open", "grasp", "closing", "approach")
#: Why a grasp was removed, its first hit: ``<pose>_table`` or ``<pose>_object`` (another object), or
#: ``approach_own``: the approach sweeps the open hand through the grasp's own object.
REMOVAL_REASONS = (*(f"{pose}_{hit}" for pose in POSES for hit in ("table", "object")), "approach_own")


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
        closing_poses: hand configurations checked on the closing, evenly spaced between the open pose and
            the final θ (joint angles interpolated linearly; the ends are ``open`` and ``grasp``); 0: none.
    """

    def __init__(self, hand: HandSpec, *, margin: float, pregrasp: float, approach_step: float,
                 approach_tolerance: float, closing_poses: int = 0) -> None:
        if approach_step <= 0 or not 0 <= approach_tolerance < thinnest(hand):
            raise InvalidInputError(f"approach step must be > 0 m and tolerance in [0, {thinnest(hand)}) m (the "
                                    f"hand's thinnest primitive), got {approach_step} and {approach_tolerance}")
        if closing_poses < 0:
            raise InvalidInputError(f"closing poses must be >= 0, got {closing_poses}")
        self.hand, self.margin, self.pregrasp, self.tolerance = hand, margin, pregrasp, approach_tolerance
        #: fractions of the way from the open pose to the final θ at which the closing hand is checked
        self.closing = np.arange(1, closing_poses + 1) / (closing_poses + 1)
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
        """Check the moved grasps pose by pose (``POSES`` but the approach; the closing at each fraction of
        ``closing``) against the table and the other objects, clearing ``alive`` and counting ``removed`` per
        hit; set their world ``wrist_quat``; return the configurations checked."""
        wrist_quat = matrix_to_quat(moved["wrist_rot"]).reshape(-1, 4)
        open_theta, theta = moved["open_theta"], moved["theta"].astype(float)
        poses = [("pregrasp", moved["wrist_pos"] - self.pregrasp * moved["wrist_rot"][:, :, 0], open_theta),
                 ("open", moved["wrist_pos"], open_theta), ("grasp", moved["wrist_pos"], theta),
                 *(("closing", moved["wrist_pos"], open_theta + s * (theta - open_theta)) for s in self.closing)]
        checks = 0
        for pose, at, joints in poses:
            idx = np.flatnonzero(alive)
            if not len(idx):
                break
            hit = collider.check(at[idx], wrist_quat[idx], joints[idx], ignore=moved["k"][idx])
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

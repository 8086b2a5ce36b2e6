"""Dense per-point labels of a scene view from its scene grasps (paper §IV-B "Point Cloud Labelling").

``label_points`` takes one view's sampled points (world frame, with the segmentation label of the
object each lies on) and the scene's grasp points and surviving grasps (a ``collide`` artifact),
and returns, per point:

- **graspness** per grasp type, ``POSITIVE`` / ``NEGATIVE`` / ``UNKNOWN``: positive when a grasp
  point of the *same object* lies within ``radius`` (paper: 5 mm) and at least one of its candidates of
  that type survived ``collide``; else negative when such a grasp point lies within ``radius`` and all
  its candidates of that type failed in simulation or were removed; else unknown (table and
  background points included; the train stage draws its table negatives itself). Positive takes
  precedence over negative. No random extra negatives are added.
- **affordance**: positive inside its object's affordance box, negative elsewhere on an object with
  a box and on the table, unknown on objects whose affordance is unknown (and the background).
- **targets** per positive point and type whose winning grasp point lies within ``target_radius``
  (default: ``radius``): the winning scene grasp's depth, wrist quaternion and θ
  normalised between the type's open and close poses (``normalise_theta``), and its row in the
  scene's grasps table. Winner: a robust grasp point before a non-robust one, then the nearest grasp
  point; among a grasp point's grasps of one type, a robust grasp before a non-robust one, then the
  lowest candidate id.

One scipy ``cKDTree`` pair search (``sparse_distance_matrix``, distance ≤ ``radius``) between the
view's object points and the scene's grasp points finds every (point, grasp point) pair; coordinates
carry the object's label as a fourth coordinate, so a point only meets grasp points of its own object.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from graspforge.hand.spec import HandSpec
from graspforge.objectlib.types import AffordanceBox

POSITIVE, NEGATIVE, UNKNOWN = 1, 0, -1
BACKGROUND, TABLE = 0, 1  # segmentation labels; objects are 2, 3, ...
_INSTANCE_SCALE = 1.0e3  # metres between two objects' grasp points in the fourth coordinate
#: Sliding-midpoint trees with 16-point leaves: measured 1.6x faster to build and query here than scipy's default.
_TREE = {"leafsize": 16, "balanced_tree": False, "compact_nodes": False}


@dataclass
class SceneGraspPoints:
    """The grasp points of one scene (rows of ``GRASP_POINTS_TABLE``): ``instance`` (G,), ``type_index``
    (G,), ``point`` (G, 3) m world, ``kept`` (G,) surviving grasps, ``candidates`` (G,)."""

    instance: np.ndarray
    type_index: np.ndarray
    point: np.ndarray
    kept: np.ndarray
    candidates: np.ndarray
    point_index: np.ndarray


@dataclass
class SceneGrasps:
    """The surviving grasps of one scene (rows of ``SCENE_GRASPS_TABLE``, in table order): ``instance``,
    ``point_index``, ``type_index``, ``candidate``, ``robust`` (S,), ``depth_m`` (S,), ``wrist_quat`` (S, 4),
    ``theta`` (S, J)."""

    instance: np.ndarray
    point_index: np.ndarray
    type_index: np.ndarray
    candidate: np.ndarray
    robust: np.ndarray
    depth_m: np.ndarray
    wrist_quat: np.ndarray
    theta: np.ndarray


@dataclass
class PointLabels:
    """Labels of N points for T grasp types: ``graspness`` (N, T) int8 and ``affordance`` (N,) int8, and the
    regression targets of the K positive (point, type) pairs, in (point, type) order: ``target_point`` (K,)
    int32 (row among the N points), ``target_type`` (K,) int8, ``grasp_row`` (K,) int64 (the winning grasp's
    row in the scene's grasps table), ``depth_m`` (K,) float32, ``quat`` (K, 4) float32 (wxyz, world) and
    ``theta`` (K, J) float32 (normalised, ``normalise_theta``)."""

    graspness: np.ndarray
    affordance: np.ndarray
    target_point: np.ndarray
    target_type: np.ndarray
    grasp_row: np.ndarray
    depth_m: np.ndarray
    quat: np.ndarray
    theta: np.ndarray


def theta_span(hand: HandSpec) -> tuple[np.ndarray, np.ndarray]:
    """Per grasp type, the open pose (T, J) and the span (T, J) that ``normalise_theta`` divides by:
    close - open, or the joint's full range where a type does not move the joint (|close - open| < 1e-3)."""
    open_ = np.array([hand.couple(g.open) for g in hand.grasp_types])
    close = np.array([hand.couple(g.close) for g in hand.grasp_types])
    span = close - open_
    full = np.broadcast_to(np.asarray(hand.upper) - np.asarray(hand.lower), span.shape)
    return open_, np.where(np.abs(span) < 1e-3, full, span)


def normalise_theta(hand: HandSpec, theta: np.ndarray, type_index: np.ndarray) -> np.ndarray:
    """θ (..., J) rad → (θ - open) / span of its grasp type (0 at the open pose, 1 at the close pose)."""
    open_, span = theta_span(hand)
    return (theta - open_[type_index]) / span[type_index]


def denormalise_theta(hand: HandSpec, value: np.ndarray, type_index: np.ndarray) -> np.ndarray:
    """The inverse of ``normalise_theta``."""
    open_, span = theta_span(hand)
    return open_[type_index] + value * span[type_index]


def lift_by_instance(points: np.ndarray, instance: np.ndarray) -> np.ndarray:
    """(N, 4): ``points`` (N, 3) m with their object label ``instance`` (N,) as a fourth coordinate, 1 km a
    label apart, so a KD-tree search within any scene's size only meets points of the same object."""
    return np.column_stack([points, instance.astype(float) * _INSTANCE_SCALE])


def _winners(grasp_points: SceneGraspPoints, grasps: SceneGrasps) -> np.ndarray:
    """(G,) per grasp point, the row of its winning grasp among its type's grasps (robust first, then the
    lowest candidate id); -1 where none survived."""
    def key(instance, point_index, type_index):
        return (instance.astype(np.int64) << 40) | (point_index.astype(np.int64) << 8) | type_index.astype(np.int64)

    out = np.full(len(grasp_points.instance), -1, dtype=np.int64)
    if not len(grasps.instance):
        return out
    grasp_key = key(grasps.instance, grasps.point_index, grasps.type_index)
    order = np.lexsort((grasps.candidate, ~grasps.robust.astype(bool), grasp_key))
    keys, first = np.unique(grasp_key[order], return_index=True)
    point_key = key(grasp_points.instance, grasp_points.point_index, grasp_points.type_index)
    at = np.clip(np.searchsorted(keys, point_key), 0, len(keys) - 1)
    found = keys[at] == point_key
    out[found] = order[first[at[found]]]
    return out


class SceneLabeler:
    """Labels the views of one scene: the grasp points' winners, classes and KD-tree are built once.

    ``radius``: the paper's r = 5 mm; a pair counts when its distance is at most ``radius``.
    ``target_radius``: a positive (point, type) carries a regression target only when its winning grasp
    point is at most this far (None: ``radius``), so a wide graspness radius on a sparse grid does not make
    the pose targets of far points; a positive without one is graspness only.
    """

    def __init__(self, grasp_points: SceneGraspPoints, grasps: SceneGrasps, hand: HandSpec, *,
                 radius: float = 0.005, target_radius: float | None = None) -> None:
        self.hand, self.grasps, self.radius = hand, grasps, radius
        self.target_radius = radius if target_radius is None else target_radius
        self.n_types = len(hand.grasp_types)
        self.winner = _winners(grasp_points, grasps)
        # class of each grasp point: 0 robust winner, 1 non-robust winner, 2 all failed, 3 no candidates
        cls = np.full(len(self.winner), 3, dtype=np.int64)
        cls[grasp_points.candidates > 0] = 2
        has_winner = self.winner >= 0
        cls[has_winner] = np.where(grasps.robust[self.winner[has_winner]], 0, 1)
        usable = np.flatnonzero(cls < 3)
        self._cls, self._winner = cls[usable], self.winner[usable]
        self._type = grasp_points.type_index[usable].astype(np.int64)
        self._tree = (cKDTree(lift_by_instance(grasp_points.point[usable], grasp_points.instance[usable]), **_TREE)
                      if len(usable) else None)

    def label(self, points: np.ndarray, instance: np.ndarray,
              affordance: dict[int, np.ndarray | None] | None = None) -> PointLabels:
        """Label N points (``points`` (N, 3) m world, ``instance`` (N,) segmentation labels) of one view.

        ``affordance``: per object label of the scene, None (the object's affordance is unknown) or the
        (N,) bool mask of the points inside its affordance box (read only where ``instance`` is that
        label); objects missing from it count as unknown.
        """
        n, n_types = len(points), self.n_types
        graspness = np.full((n, n_types), UNKNOWN, dtype=np.int8)
        target_point = np.zeros(0, dtype=np.int32)
        target_type = np.zeros(0, dtype=np.int8)
        grasp_row = np.zeros(0, dtype=np.int64)
        on_object = np.flatnonzero(instance >= 2)
        if len(on_object) and self._tree is not None:
            pairs = cKDTree(lift_by_instance(points[on_object], instance[on_object]), **_TREE).sparse_distance_matrix(
                self._tree, self.radius, output_type="ndarray")
            i, j = pairs["i"], pairs["j"]
            t, cls = self._type[j], self._cls[j]
            order = np.lexsort((pairs["v"], cls, t, i))  # per (point, type): robust, non-robust, failed; nearest
            _, first = np.unique(i[order] * n_types + t[order], return_index=True)  # sorted: (point, type) order
            best = order[first]
            rows, types, positive = on_object[i[best]], t[best], cls[best] <= 1
            graspness[rows, types] = np.where(positive, POSITIVE, NEGATIVE)
            targeted = positive & (pairs["v"][best] <= self.target_radius)
            target_point, target_type = rows[targeted].astype(np.int32), types[targeted].astype(np.int8)
            grasp_row = self._winner[j[best[targeted]]]
        g = self.grasps
        theta = (normalise_theta(self.hand, g.theta[grasp_row], target_type) if len(grasp_row)
                 else np.zeros((0, self.hand.n_joints)))
        return PointLabels(
            graspness=graspness, affordance=_affordance(instance, affordance or {}), target_point=target_point,
            target_type=target_type, grasp_row=grasp_row, depth_m=g.depth_m[grasp_row].astype(np.float32),
            quat=g.wrist_quat[grasp_row].reshape(-1, 4).astype(np.float32), theta=theta.astype(np.float32))


def label_points(points: np.ndarray, instance: np.ndarray, grasp_points: SceneGraspPoints, grasps: SceneGrasps,
                 hand: HandSpec, *, radius: float = 0.005, target_radius: float | None = None,
                 affordance: dict[int, np.ndarray | None] | None = None) -> PointLabels:
    """``SceneLabeler(grasp_points, grasps, hand, radius=…, target_radius=…).label(points, instance, affordance)``."""
    return SceneLabeler(grasp_points, grasps, hand, radius=radius, target_radius=target_radius).label(
        points, instance, affordance)


def affordance_masks(boxes: Sequence[tuple[int, np.ndarray, AffordanceBox | None]], points: np.ndarray,
                     instance: np.ndarray) -> dict[int, np.ndarray | None]:
    """Per scene object (its segmentation label, its pose (4, 4) object → world, its affordance box in the
    object frame or None when its affordance is unknown): the (N,) mask of its own points (``instance``
    (N,) is its label) among ``points`` (N, 3) m world that lie inside the box, or None."""
    out: dict[int, np.ndarray | None] = {}
    for label, pose, box in boxes:
        if box is None:
            out[label] = None
            continue
        mine = np.flatnonzero(instance == label)
        out[label] = np.zeros(len(points), dtype=bool)
        out[label][mine] = box.contains((np.asarray(points[mine], dtype=float) - pose[:3, 3]) @ pose[:3, :3])
    return out


def _affordance(instance: np.ndarray, boxes: dict[int, np.ndarray | None]) -> np.ndarray:
    out = np.full(len(instance), UNKNOWN, dtype=np.int8)
    out[instance == TABLE] = NEGATIVE
    for label, inside in boxes.items():
        if inside is None:
            continue
        mine = instance == label
        out[mine] = np.where(inside[mine], POSITIVE, NEGATIVE)
    return out

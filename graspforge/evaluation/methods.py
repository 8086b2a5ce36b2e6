"""The methods the clutter benchmark compares: where each one's grasps come from (docs/evaluate.md "Methods").

- ``oracle``: the collide artifact's robust scene grasps of each object, drawn at random (no score);
- ``labels``: the label artifact's own targets at the view's points, decoded and ranked through the
  model's decoder (``graspforge.model.predict.Predictor.decode``): what a perfect network would score;
- ``random``: a random candidate at a random observed point of each object;
- ``model`` / ``model+go``: the trained network without / with its grasp optimisation.

World frame: metres; quaternions (w, x, y, z), palm +x the approach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa

from graspforge.core.transforms import matrix_to_quat
from graspforge.hand import HandSpec
from graspforge.hand.sampling import approach_frames, wrist_positions
from graspforge.scene.types import Scene

#: Every method, in report order.
METHODS = ("oracle", "labels", "random", "model")
#: Random candidates' depth range (m): the sample stage's default span of grasp-centre depths.
RANDOM_DEPTH_M = (-0.035, 0.025)


@dataclass
class Choice:
    """One grasp to execute: ``object_index`` into the scene's placements, world-frame pose, and the
    joint angles ``theta`` (J,) rad the fingers close toward (None: the type's close pose)."""

    object_index: int
    type_index: int
    score: float
    point: np.ndarray
    wrist_pos: np.ndarray
    wrist_quat: np.ndarray
    theta: np.ndarray | None = None


@dataclass(frozen=True)
class Observation:
    """What the methods see of a scene: ``points`` (N, 3) float32 m and ``normals`` (N, 3) world frame,
    ``labels`` (N,) segmentation labels, ``cam_to_world`` (4, 4) of the view (None: the objects'
    surface samples posed in the scene, without views), ``instances`` (O,) each object's label."""

    points: np.ndarray
    normals: np.ndarray
    labels: np.ndarray
    cam_to_world: np.ndarray | None
    instances: np.ndarray

    @classmethod
    def of_view(cls, views, scene_id: str, view: int, instances: np.ndarray) -> Observation:
        """A rendered view as the methods see it (``views``: a ``ViewsReader``)."""
        cloud = views.cloud(scene_id, view)
        return cls(cloud.points, cloud.normals, cloud.labels.astype(int), views.cam_to_world(scene_id, view), instances)

    def object_of(self, rows: np.ndarray) -> np.ndarray:
        """(n,) int: the object index of each point row, -1 for table and background."""
        lookup = {int(i): k for k, i in enumerate(self.instances)}
        return np.array([lookup.get(int(v), -1) for v in self.labels[rows]], dtype=int)


def oracle_grasps(grasps: pa.Table, scene: Scene, k: int) -> list[Choice]:
    """Object ``k``'s robust scene grasps (its valid ones when none is robust), in the table's order."""
    instance = grasps.column("instance").to_numpy()
    robust = grasps.column("robust").to_numpy(zero_copy_only=False)
    rows = np.flatnonzero((instance == scene.objects[k].instance) & robust)
    if not len(rows):
        rows = np.flatnonzero(instance == scene.objects[k].instance)
    return [Choice(k, int(g["type_index"]), 1.0, np.array(g["point"]), np.array(g["wrist_pos"]),
                   np.array(g["wrist_quat"])) for g in grasps.take(rows).to_pylist()]


def oracle(grasps: pa.Table, scene: Scene, per_object: int, rng: np.random.Generator) -> list[Choice]:
    """``per_object`` of each object's robust scene grasps (or its valid ones when none is robust), at random."""
    out = []
    for k in range(len(scene.objects)):
        choices = oracle_grasps(grasps, scene, k)
        out += [choices[i] for i in rng.permutation(len(choices))[:per_object]]
    return out


def random_grasps(hand: HandSpec, seen: Observation, per_object: int, rng: np.random.Generator) -> list[Choice]:
    """Per object, ``per_object`` random candidates at random points of it (``random_at``)."""
    owner = seen.object_of(np.arange(len(seen.points)))
    out = []
    for k in range(len(seen.instances)):
        rows = np.flatnonzero(owner == k)
        if len(rows):
            out += random_at(hand, seen, rng.choice(rows, size=per_object, replace=len(rows) < per_object), rng)
    return out


def random_at(hand: HandSpec, seen: Observation, rows: np.ndarray, rng: np.random.Generator) -> list[Choice]:
    """A random candidate at each observed point ``rows``: a random grasp type, in-plane rotation and depth in
    ``RANDOM_DEPTH_M``, approaching along the inward normal; best (uniform) score first."""
    owner = seen.object_of(rows)
    scores = rng.uniform(size=len(rows))
    out = []
    for i in sorted(range(len(rows)), key=lambda i: -scores[i]):
        row = rows[i]
        t = int(rng.integers(len(hand.grasp_types)))
        rot = approach_frames(seen.normals[row][None], np.array([rng.uniform(0, 2 * math.pi)]))  # (1, 1, 3, 3)
        depth = np.array([rng.uniform(*RANDOM_DEPTH_M)])
        point = seen.points[row].astype(float)
        wrist = wrist_positions(point[None], rot, depth, hand.grasp_centre_of(hand.grasp_types[t].name))[0, 0, 0]
        out.append(Choice(int(owner[i]), t, float(scores[i]), point, wrist, matrix_to_quat(rot[0, 0])))
    return out


def ranked(grasps: list[Any], seen: Observation, present: tuple[int, ...], execute_theta: bool) -> list[Choice]:
    """Predicted grasps (``PredictedGrasp``) on the objects ``present``, best score first."""
    owner = seen.object_of(np.array([g.point_row for g in grasps], dtype=int)) if grasps else np.zeros(0, int)
    return [choice(g, k, execute_theta) for g, k in sorted(zip(grasps, owner), key=lambda x: -float(x[0].score))
            if k in present]


def best_per_object(grasps: list[Any], owner: np.ndarray, per_object: int, execute_theta: bool) -> list[Choice]:
    """Each object's ``per_object`` highest-scored grasps, by object then score (a grasp belongs to the
    object its point lies on: ``owner`` (G,) object index per grasp, -1 for table/background, dropped)."""
    out, taken = [], {}
    for g, k in sorted(zip(grasps, owner), key=lambda x: -float(x[0].score)):
        if k < 0 or taken.get(k, 0) >= per_object:
            continue
        taken[k] = taken.get(k, 0) + 1
        out.append(choice(g, k, execute_theta))
    return sorted(out, key=lambda c: c.object_index)


def choice(g: Any, k: int, execute_theta: bool) -> Choice:
    """A predicted grasp ``g`` of object ``k`` as a Choice (its θ executed when ``execute_theta``)."""
    return Choice(int(k), int(g.type_index), float(g.score), np.asarray(g.point, dtype=float),
                  np.asarray(g.wrist_pos, dtype=float), np.asarray(g.wrist_quat, dtype=float),
                  np.asarray(g.theta, dtype=float) if execute_theta else None)

"""CloudCollider: the hand against observed points agrees with the mesh collider; the table; the approach."""

from __future__ import annotations

import numpy as np
import trimesh

from graspforge.hand import load_hand
from graspforge.hand.cloud_collision import CloudCollider
from graspforge.hand.scene_collision import FREE, ConvexObject, SceneCollider

HAND = load_hand()
BOX = trimesh.creation.box(extents=(0.06, 0.08, 0.10))
DEPTH = 0.002


def _poses(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-0.12, 0.12, (n, 3))
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    theta = np.array([HAND.grasp_types[i % 5].open for i in range(n)])
    return pos, quat, theta


def test_a_dense_surface_sample_agrees_with_the_mesh_collider() -> None:
    """On random open-hand poses about a box, "a surface point deeper than 2 mm inside a primitive" and the
    mesh collider's "penetrates deeper than 2 mm" (margin −2 mm) agree but for grazing poses."""
    surface, _ = trimesh.sample.sample_surface_even(BOX, 60_000, seed=3)
    cloud = CloudCollider(HAND, surface, table_top_z=None)
    mesh = SceneCollider(HAND, [(ConvexObject.from_parts([BOX.vertices]), np.eye(4))], table_top_z=None,
                         margin=-DEPTH)
    pos, quat, theta = _poses(400, seed=1)
    t = cloud.primitive_transforms(pos, quat, theta)
    by_points = cloud.hits(t, DEPTH)
    by_mesh = mesh.check(pos, quat, theta) != FREE
    assert 0.2 < by_mesh.mean() < 0.8  # the draw has both kinds
    assert (by_points == by_mesh).mean() >= 0.97
    assert not (by_points & ~by_mesh).any()  # a sampled surface point inside means the mesh is inside too


def test_the_table_counts_without_points() -> None:
    """A hand counts as hitting the table when its lowest point is more than ``DEPTH`` below the top: each
    random pose is moved so its lowest point sits 3 or 1 mm below the top, or 1 mm above it."""
    pos, quat, theta = _poses(40, seed=2)
    table = SceneCollider(HAND, [], table_top_z=0.0)
    lo, hi = np.full(len(pos), -0.5), np.full(len(pos), 0.5)  # z shifts: lowest point above / below the top
    for _ in range(40):  # bisect the shift at which the hand just touches the top
        mid = (lo + hi) / 2
        touching = table.check(pos + np.c_[0 * mid, 0 * mid, mid], quat, theta) != FREE
        lo, hi = np.where(touching, mid, lo), np.where(touching, hi, mid)
    cloud = CloudCollider(HAND, np.array([[10.0, 10.0, 10.0]]), table_top_z=0.0)
    for below, expected in ((0.003, True), (0.001, False), (-0.001, False)):
        shifted = pos + np.c_[0 * hi, 0 * hi, hi - below]
        assert (cloud.hits(cloud.primitive_transforms(shifted, quat, theta), DEPTH) == expected).all(), below
    untabled = CloudCollider(HAND, np.array([[10.0, 10.0, 10.0]]), table_top_z=None)
    assert not untabled.hits(untabled.primitive_transforms(pos - [0, 0, 0.2], quat, theta), DEPTH).any()


def test_the_approach_is_checked_back_to_the_pregrasp() -> None:
    """A point at the palm's centre when the wrist is at the origin; the grasp's wrist 6 cm further along the
    approach (palm +x): its final pose is clear of the point, its approach from 6 cm back passes through it."""
    grasp, quat = HAND.grasp_types[0], np.array([[1.0, 0.0, 0.0, 0.0]])
    probe = CloudCollider(HAND, np.zeros((1, 3)), table_top_z=None)
    palm_centre = probe.primitive_transforms(np.zeros((1, 3)), quat, grasp.open[None])[0, 0, :3, 3]
    cloud = CloudCollider(HAND, palm_centre[None], table_top_z=None)
    wrist = np.array([[0.06, 0.0, 0.0]])
    assert not cloud.approach_hits(wrist, quat, grasp.open[None], 0.0, 1, DEPTH).any()
    assert not cloud.approach_hits(wrist, quat, grasp.open[None], 0.02, 3, DEPTH).any()
    assert cloud.approach_hits(wrist, quat, grasp.open[None], 0.06, 7, DEPTH).all()

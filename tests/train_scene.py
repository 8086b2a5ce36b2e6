"""A tiny labelled view built by hand for the train tests: a table and a 6 cm box, labels a function of
where a point lies (so a network can learn them)."""

from __future__ import annotations

import numpy as np

from graspforge.model.data import ViewSample
from graspforge.model.normals import estimate_normals, estimate_tangents


def tiny_view(n_table: int = 256, n_object: int = 256, seed: int = 0, n_types: int = 5, n_joints: int = 20
              ) -> ViewSample:
    """Table points (z = 0, 30 cm square) and points on a box (6 × 6 × 8 cm) at the origin. Graspness of
    type c positive on the box's upper half for even c, lower half for odd c (the rest negative); affordance
    positive on its top face. Targets: fixed depth, identity-ish quaternion, θ = 0.5."""
    rng = np.random.default_rng(seed)
    table = np.column_stack([rng.uniform(-0.15, 0.15, (n_table, 2)), np.zeros(n_table)])
    face = rng.integers(0, 5, n_object)
    u = rng.uniform(-1, 1, (n_object, 2))
    box = np.zeros((n_object, 3))
    half = np.array([0.03, 0.03, 0.04])
    for f, (axis, sign) in enumerate([(0, 1), (0, -1), (1, 1), (1, -1), (2, 1)]):
        m = face == f
        others = [a for a in range(3) if a != axis]
        box[m, axis] = sign * half[axis]
        box[m, others[0]] = u[m, 0] * half[others[0]]
        box[m, others[1]] = u[m, 1] * half[others[1]]
    box[:, 2] += half[2]
    points = np.concatenate([table, box]).astype(np.float32)
    n = len(points)
    seg = np.concatenate([np.ones(n_table), np.full(n_object, 2)]).astype(np.uint8)
    on = seg == 2
    upper = points[:, 2] > half[2]
    graspness = np.full((n, n_types), -1, dtype=np.int8)
    for c in range(n_types):
        graspness[on, c] = (upper[on] if c % 2 == 0 else ~upper[on]).astype(np.int8)
    affordance = np.where(on, (points[:, 2] > 2 * half[2] - 1e-6).astype(np.int8), 0).astype(np.int8)
    rows, types = np.nonzero(graspness == 1)
    k = len(rows)
    quat = np.tile(np.array([[0.7071068, 0.0, 0.7071068, 0.0]], dtype=np.float32), (k, 1))
    normals = np.zeros_like(box)
    for f, (axis, sign) in enumerate([(0, 1), (0, -1), (1, 1), (1, -1), (2, 1)]):
        normals[face == f, axis] = sign
    viewpoint = np.array([0.0, -0.5, 0.6], dtype=np.float32)
    cloud = points.astype(np.float64)
    observed = estimate_normals(cloud, viewpoint, np.arange(n))
    return ViewSample(points=points, segmentation=seg, affordance=affordance, graspness=graspness,
                      target_point=rows.astype(np.int32), target_type=types.astype(np.int8),
                      depth_m=np.full(k, 0.01, dtype=np.float32), quat=quat,
                      theta=np.full((k, n_joints), 0.5, dtype=np.float32),
                      scene_points=box.astype(np.float32), scene_normals=normals.astype(np.float32),
                      viewpoint=viewpoint,
                      normals=observed.astype(np.float32),
                      tangents=estimate_tangents(cloud, observed, viewpoint, np.arange(n)).astype(np.float32))

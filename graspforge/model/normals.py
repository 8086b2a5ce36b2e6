"""Local frames of an observed point cloud: each point's outward normal and in-surface reference direction
(the network's optional input, the decoder's approach and in-plane reference, the test-time optimisation's
signed distance)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

#: Radius (m) of the in-surface reference direction's neighbourhood: wider than the normal's, to see an
#: object's elongation (a can's axis, a box's long side).
TANGENT_RADIUS_M = 0.03


def estimate_normals(points: np.ndarray, viewpoint: np.ndarray, rows: np.ndarray, k: int = 16,
                     tree: cKDTree | None = None) -> np.ndarray:
    """(len(rows), 3) unit normals of ``points[rows]`` (points (N, 3)): the smallest principal axis of each
    one's ``k`` nearest neighbours, turned toward ``viewpoint`` (3,) (the camera sees the outside).
    ``tree``: a KD-tree over ``points`` when the caller has one."""
    tree = cKDTree(points) if tree is None else tree
    _, nn = tree.query(points[rows], k=min(k, len(points)))
    nbrs = points[nn] - points[nn].mean(1, keepdims=True)
    _, vecs = np.linalg.eigh(np.einsum("mki,mkj->mij", nbrs, nbrs))
    normals = vecs[:, :, 0]
    flip = ((viewpoint - points[rows]) * normals).sum(-1) < 0
    normals[flip] *= -1
    return normals


def estimate_tangents(points: np.ndarray, normals: np.ndarray, viewpoint: np.ndarray, rows: np.ndarray,
                      radius: float = TANGENT_RADIUS_M, tree: cKDTree | None = None) -> np.ndarray:
    """(len(rows), 3) unit in-surface directions of ``points[rows]``: the largest principal axis of the points
    within ``radius`` of each, projected on the plane normal to its ``normals`` row (len(rows), 3), its sign
    turned toward ``viewpoint`` (3,) seen from the point (so a rotation of the scene and the camera turns the
    directions with it). Zero where the neighbourhood has no direction in that plane. The neighbourhoods'
    moments are summed over one KD-tree pair search (``sparse_distance_matrix``)."""
    tree = cKDTree(points) if tree is None else tree
    pairs = cKDTree(points[rows]).sparse_distance_matrix(tree, radius, output_type="ndarray")
    i, nbr = pairs["i"], points[pairs["j"]]
    m = len(rows)
    count = np.maximum(np.bincount(i, minlength=m), 1).astype(np.float64)
    mean = np.stack([np.bincount(i, nbr[:, a], minlength=m) for a in range(3)], 1) / count[:, None]
    second = np.stack([np.bincount(i, nbr[:, a] * nbr[:, b], minlength=m) for a in range(3) for b in range(3)],
                      1).reshape(m, 3, 3) / count[:, None, None]
    _, vecs = np.linalg.eigh(second - mean[:, :, None] * mean[:, None, :])
    axis = vecs[:, :, 2]
    axis = axis - (axis * normals).sum(-1, keepdims=True) * normals
    length = np.linalg.norm(axis, axis=1, keepdims=True)
    axis = np.where(length > 1e-6, axis / np.maximum(length, 1e-12), 0.0)
    flip = ((viewpoint - points[rows]) * axis).sum(-1) < 0
    axis[flip] *= -1
    return axis

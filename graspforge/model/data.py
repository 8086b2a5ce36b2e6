"""Training samples: one labelled view as arrays, point subsampling, augmentation and batching.

A ``ViewSample`` holds one view's points and labels (``graspforge.artifacts.labels``) plus the scene's
object surface points for the contact and collision losses. ``ViewDataset`` draws ``num_points`` of a
view's points and augments, both from a generator seeded by (seed, epoch, index), so an epoch is the
same however it is split across workers or resumed. Augmentation (docs/train.md): a rotation about the
table normal (world +z) through the cloud's centroid, which keeps the table plane and gravity, and
Gaussian jitter of the input points only.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
import torch

from graspforge.core.transforms import matrix_to_quat, quat_to_matrix


@dataclass
class ViewSample:
    """One view. ``points`` (N, 3) float32 m world; ``segmentation`` (N,) uint8 (0 background, 1 table,
    2.. objects); ``affordance`` (N,) int8 and ``graspness`` (N, T) int8 (1 / 0 / -1); K positive (point,
    type) targets: ``target_point`` (K,) int32 rows, ``target_type`` (K,) int8, ``depth_m`` (K,) float32,
    ``quat`` (K, 4) float32 wxyz world, ``theta`` (K, J) float32 normalised; ``scene_points`` /
    ``scene_normals`` (P, 3) float32: N_o object surface points then N_f affordance points, world frame;
    ``viewpoint`` (3,) float32 the camera's position (world); ``normals`` (N, 3) float32 the points' outward
    normals estimated from the cloud (``graspforge.model.normals.estimate_normals``, toward the viewpoint) and
    ``tangents`` (N, 3) float32 their in-surface reference directions (``estimate_tangents``)."""

    points: np.ndarray
    segmentation: np.ndarray
    affordance: np.ndarray
    graspness: np.ndarray
    target_point: np.ndarray
    target_type: np.ndarray
    depth_m: np.ndarray
    quat: np.ndarray
    theta: np.ndarray
    scene_points: np.ndarray
    scene_normals: np.ndarray
    viewpoint: np.ndarray
    normals: np.ndarray
    tangents: np.ndarray


def subsample(view: ViewSample, num_points: int, rng: np.random.Generator) -> ViewSample:
    """``num_points`` rows drawn without replacement (with replacement when the view has fewer); targets
    follow their point (a point drawn twice keeps its targets on its first copy)."""
    n = len(view.points)
    rows = rng.choice(n, num_points, replace=n < num_points)
    first = np.full(n, -1, dtype=np.int64)
    first[rows[::-1]] = np.arange(num_points)[::-1]
    new_row = first[view.target_point]
    keep = new_row >= 0
    return replace(view, points=view.points[rows], segmentation=view.segmentation[rows], normals=view.normals[rows],
                   tangents=view.tangents[rows],
                   affordance=view.affordance[rows], graspness=view.graspness[rows],
                   target_point=new_row[keep].astype(np.int32), target_type=view.target_type[keep],
                   depth_m=view.depth_m[keep], quat=view.quat[keep], theta=view.theta[keep])


def augment(view: ViewSample, rng: np.random.Generator, jitter_m: float) -> ViewSample:
    """Rotate the whole view (points, their normals and tangents, scene points and normals, viewpoint, wrists)
    by a uniform angle about world +z through the cloud's centroid; then add N(0, ``jitter_m``²) noise to the
    input points."""
    angle = rng.uniform(0.0, 2 * np.pi)
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    centre = view.points.mean(0) * np.array([1.0, 1.0, 0.0])

    def turn(p: np.ndarray) -> np.ndarray:
        return ((p - centre) @ rot.T + centre).astype(np.float32)

    points = turn(view.points) + rng.normal(0.0, jitter_m, view.points.shape).astype(np.float32)
    return replace(view, points=points.astype(np.float32), scene_points=turn(view.scene_points),
                   viewpoint=turn(view.viewpoint[None])[0], normals=(view.normals @ rot.T).astype(np.float32),
                   tangents=(view.tangents @ rot.T).astype(np.float32),
                   scene_normals=(view.scene_normals @ rot.T).astype(np.float32),
                   quat=_rotate_quats(rot, view.quat))


def _rotate_quats(rot: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """(K, 4) wxyz palm → world, turned by ``rot`` (3, 3) in the world frame."""
    if not len(quat):
        return quat
    turned = rot @ quat_to_matrix(quat.astype(float)).reshape(-1, 3, 3)
    return matrix_to_quat(turned).reshape(-1, 4).astype(np.float32)


class ViewDataset(torch.utils.data.Dataset):
    """``load(key) -> ViewSample`` over ``keys``, subsampled to ``num_points`` and (``augment``) augmented.

    Set ``epoch`` before each epoch: item i of epoch e draws from ``default_rng((seed, e, i))``."""

    def __init__(self, keys: Sequence, load: Callable[[object], ViewSample], num_points: int, *, seed: int,
                 augment: bool = True, jitter_m: float = 0.001) -> None:
        self.keys, self.load, self.num_points = list(keys), load, num_points
        self.seed, self.augment, self.jitter_m, self.epoch = seed, augment, jitter_m, 0

    def __len__(self) -> int:
        return len(self.keys)

    def __getitem__(self, index: int) -> ViewSample:
        rng = np.random.default_rng((self.seed, self.epoch, index))
        view = subsample(self.load(self.keys[index]), self.num_points, rng)
        return augment(view, rng, self.jitter_m) if self.augment else view


def collate(views: list[ViewSample]) -> dict[str, torch.Tensor]:
    """Stack per-point arrays to (B, N, ...); concatenate the targets with ``target_batch`` (K,) naming the view."""
    out: dict[str, torch.Tensor] = {}
    for f in fields(ViewSample):
        values = [getattr(v, f.name) for v in views]
        if f.name.startswith("target") or f.name in ("depth_m", "quat", "theta"):
            out[f.name] = torch.from_numpy(np.concatenate(values))
        else:
            out[f.name] = torch.from_numpy(np.stack(values))
    out["target_batch"] = torch.cat([torch.full((len(v.target_point),), b, dtype=torch.long)
                                     for b, v in enumerate(views)])
    for name in ("target_point", "target_type", "segmentation", "affordance", "graspness"):
        out[name] = out[name].long()
    return out


def scene_surface(placed: Sequence[tuple[np.ndarray, Any]], n_object: int, n_affordance: int,
                  rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Surface points and normals of a scene's objects for the contact and collision losses, world frame,
    (n_object + n_affordance, 3) float32 each: ``n_object`` drawn from every object's surface samples, then
    ``n_affordance`` from those inside affordance boxes (from all of them when no object has a box).

    ``placed``: (the object's (4, 4) object-to-world pose, its ``ObjectRecord``) per object."""
    pts, nrm, inside = [], [], []
    for matrix, record in placed:
        rot, pos = matrix[:3, :3], matrix[:3, 3]
        pts.append(record.surface_points @ rot.T + pos)
        nrm.append(record.surface_normals @ rot.T)
        inside.append(record.affordance.contains(record.surface_points) if record.affordance is not None
                      else np.zeros(len(record.surface_points), dtype=bool))
    p, n, a = np.concatenate(pts), np.concatenate(nrm), np.concatenate(inside)
    rows = rng.choice(len(p), n_object, replace=len(p) < n_object)
    pool = np.flatnonzero(a)
    extra = (rng.choice(pool, n_affordance, replace=len(pool) < n_affordance) if len(pool)
             else rng.choice(len(p), n_affordance, replace=len(p) < n_affordance))
    rows = np.concatenate([rows, extra])
    return p[rows].astype(np.float32), n[rows].astype(np.float32)


def split_by_scene(views: list[tuple[str, int]], val_fraction: float, seed: int
                   ) -> tuple[list[tuple[str, int]], list[tuple[str, int]]]:
    """(train, validation) (scene id, view) keys: the scenes (sorted) are permuted with ``seed`` and the first
    ``val_fraction`` of them (at least one of two or more) validate."""
    ids = sorted({s for s, _ in views})
    n_val = min(len(ids) - 1, max(1, round(val_fraction * len(ids)))) if val_fraction > 0 else 0
    order = np.random.default_rng(seed).permutation(len(ids))
    val = {ids[i] for i in order[:max(n_val, 0)]}
    return [v for v in views if v[0] not in val], [v for v in views if v[0] in val]

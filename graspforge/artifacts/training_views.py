"""The labelled views a training run reads, joined from four artifacts (labels, render, scene-build, objects),
and the sample grid the labels came from."""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from functools import lru_cache

import numpy as np
from scipy.spatial import cKDTree

from graspforge.artifacts.labels import LabelsReader
from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.artifacts.views import ViewsReader
from graspforge.core.errors import InvalidInputError
from graspforge.model.data import ViewSample, scene_surface, split_by_scene
from graspforge.model.normals import estimate_normals, estimate_tangents
from graspforge.store.workspace import Artifact, Workspace


def train_validation_views(labels: LabelsReader, scenes: ScenesReader, val_fraction: float, seed: int
                           ) -> tuple[list[tuple[str, int]], list[tuple[str, int]]]:
    """(training views, validation views) of the labelled views of train-split scenes, as a training run with
    ``val_fraction`` and ``seed`` splits them (``split_by_scene``)."""
    train_scenes = set(scenes.scene_ids("train"))
    return split_by_scene([v for v in labels.views() if v[0] in train_scenes], val_fraction, seed)


class LabelledViews:
    """Loads one labelled view as a ``ViewSample``: its points and their estimated normals and tangents
    (computed once per view), its labels, and ``object_points`` + ``affordance_points`` scene surface points
    (``scene_surface``, drawn once per scene from (``seed``, scene id)). ``inputs``: the ``labels``,
    ``render``, ``scenes`` and ``objects`` artifacts."""

    def __init__(self, inputs: Mapping[str, Artifact], *, seed: int, object_points: int, affordance_points: int
                 ) -> None:
        self.labels, self.views = LabelsReader(inputs["labels"]), ViewsReader(inputs["render"])
        self.scenes, self.objects = ScenesReader(inputs["scenes"]), ObjectsReader(inputs["objects"])
        self.seed, self.object_points, self.affordance_points = seed, object_points, affordance_points
        self.scene_surface = lru_cache(maxsize=64)(self._scene_surface)
        self._frames: dict[tuple[str, int], tuple[np.ndarray, np.ndarray]] = {}

    def observed_frames(self, key: tuple[str, int], points: np.ndarray, viewpoint: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
        """The view's estimated point normals and tangents (N, 3) float32 each, computed once per view."""
        if key not in self._frames:
            cloud, rows = points.astype(np.float64), np.arange(len(points))
            tree = cKDTree(cloud)
            normals = estimate_normals(cloud, viewpoint, rows, tree=tree)
            tangents = estimate_tangents(cloud, normals, viewpoint, rows, tree=tree)
            self._frames[key] = normals.astype(np.float32), tangents.astype(np.float32)
        return self._frames[key]

    def load(self, key: tuple[str, int]) -> ViewSample:
        """The view ``key`` = (scene id, view index)."""
        scene_id, view = key
        cloud, lab = self.views.cloud(scene_id, view), self.labels.view(scene_id, view)
        if len(lab.affordance) != len(cloud.points):
            raise InvalidInputError(f"{self.labels.ref}: view {view} of {scene_id} has {len(lab.affordance)} labels "
                                    f"for {len(cloud.points)} points")
        points, normals = self.scene_surface(scene_id)
        viewpoint = self.views.cam_to_world(scene_id, view)[:3, 3]
        observed, tangents = self.observed_frames(key, cloud.points, viewpoint)
        return ViewSample(points=cloud.points.astype(np.float32), segmentation=cloud.labels, normals=observed,
                          tangents=tangents,
                          affordance=lab.affordance, graspness=lab.graspness, target_point=lab.target_point,
                          target_type=lab.target_type, depth_m=lab.depth_m, quat=lab.quat, theta=lab.theta,
                          scene_points=points, scene_normals=normals,
                          viewpoint=viewpoint.astype(np.float32))

    def _scene_surface(self, scene_id: str) -> tuple[np.ndarray, np.ndarray]:
        """``scene_surface`` of the scene's objects, drawn from (seed, scene id)."""
        rng = np.random.default_rng((self.seed, int(hashlib.sha256(scene_id.encode()).hexdigest()[:8], 16)))
        placed = [(p.matrix, self.objects.object(p.object_id)) for p in self.scenes.scene(scene_id).objects]
        if not placed:
            raise InvalidInputError(f"{self.scenes.ref}: scene {scene_id} has no objects")
        return scene_surface(placed, self.object_points, self.affordance_points, rng)


def sample_depths(workspace: Workspace, labels_ref: str) -> list[float]:
    """The depths (m) of the sample grid the labels' grasps came from (label → collide → sample manifests)."""
    labels = workspace.resolve(labels_ref)
    collide = workspace.resolve(f"collide:{labels.inputs['collide']}")
    sample = workspace.resolve(f"sample:{collide.inputs['candidates']}")
    depths = sample.manifest["summary"].get("depths_m")
    if not depths:
        raise InvalidInputError(f"{sample.ref}: its manifest lists no depths_m; pass depth_bins_m")
    return [float(d) for d in depths]

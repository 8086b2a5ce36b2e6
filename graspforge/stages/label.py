"""Stage ``label``: dense per-point labels of every rendered view (paper §IV-B "Point Cloud Labelling").

Inputs: a ``render`` artifact (``render``: the views' point clouds with segmentation labels) and a
``collide`` artifact (``collide``: the scenes' surviving grasps and grasp points) of the same
scene-build artifact; that artifact (``scenes``: object poses) and its ``objects`` artifact
(affordance boxes) are found through the manifests. Per view, ``graspforge.scene.labeling.SceneLabeler``
gives graspness per type, affordance and regression targets (rules: docs/collide.md). Units are
blocks of scenes; a worker opens the inputs once for all its units (``LabelInputs``); outputs:
``graspforge.artifacts.labels``.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from graspforge.artifacts.base import column_array, table_version, write_table
from graspforge.artifacts.labels import LABEL_ARRAYS, LABEL_VIEWS_DIR, LABEL_VIEWS_TABLE, LABELS_ZARR, view_group
from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scene_grasps import SceneGraspsReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.artifacts.views import ViewsReader
from graspforge.core.errors import InvalidInputError
from graspforge.core.zarrio import write_arrays, write_root_group
from graspforge.hand import load_hand
from graspforge.objectlib.types import AffordanceBox
from graspforge.scene.labeling import (
    NEGATIVE,
    POSITIVE,
    UNKNOWN,
    SceneGraspPoints,
    SceneGrasps,
    SceneLabeler,
    affordance_masks,
)
from graspforge.scene.types import Scene
from graspforge.stages.base import FinalizeResult, Inputs, Stage, Upstream, WorkerCache, artifact_key, inherit_inputs
from graspforge.store.workspace import UnitRecord, Workspace


@dataclass
class LabelConfig:
    """Parameters of the label stage."""

    render: str = field(default="render:latest", metadata={
        "identity": False, "help": "The render artifact whose views are labelled."})
    collide: str = field(default="collide:latest", metadata={
        "identity": False, "help": "The collide artifact of the same scenes."})
    scenes: str = field(default="", metadata={
        "identity": False, "help": "The scene-build artifact; empty: the one the views were rendered from."})
    objects: str = field(default="", metadata={
        "identity": False, "help": "The objects artifact; empty: the one the scenes were built from."})
    hand: str = field(default="hit_dlr2", metadata={"help": "The hand (spec name or YAML path)."})
    radius_m: float = field(default=0.005, metadata={
        "help": "KD-tree query radius r: a point takes the labels of grasp points within r, m (paper 5 mm)."})
    target_radius_m: float = field(default=0.0, metadata={
        "help": "A positive point carries a pose target only from a grasp point within this, m (0: radius_m)."})
    scenes_per_unit: int = field(default=16, metadata={"help": "Scenes per unit of work."})

    def __post_init__(self) -> None:
        if self.radius_m <= 0:
            raise ValueError(f"radius_m must be > 0, got {self.radius_m}")
        if not 0 <= self.target_radius_m <= self.radius_m:
            raise ValueError(f"target_radius_m must be in [0, radius_m = {self.radius_m}], got {self.target_radius_m}")
        if self.scenes_per_unit < 1:
            raise ValueError(f"scenes_per_unit must be >= 1, got {self.scenes_per_unit}")

    @property
    def target_radius(self) -> float:
        """The target radius in effect, m: ``target_radius_m``, or ``radius_m`` where it is 0."""
        return self.target_radius_m or self.radius_m


class LabelStage(Stage):
    name = "label"
    work_item = "view"
    schema_version = 1
    config_type = LabelConfig
    shardable = True
    _inputs: ClassVar[WorkerCache[LabelInputs]] = WorkerCache()

    def bind(self, config: LabelConfig, workspace: Workspace, input_ids: dict[str, str]) -> LabelConfig:
        return inherit_inputs(config, workspace, input_ids, (("scenes", "render", "scene-build"),
                                                             ("objects", "scenes", "objects")))

    def input_refs(self, config: LabelConfig) -> dict[str, str]:
        return {"render": config.render, "collide": config.collide, "scenes": config.scenes,
                "objects": config.objects}

    def input_files(self, config: LabelConfig) -> list[Path]:
        return [Path(load_hand(config.hand).source)]

    def validate(self, config: LabelConfig, inputs: Inputs) -> None:
        views, collide = ViewsReader(inputs["render"]), SceneGraspsReader(inputs["collide"])
        scenes_id = inputs["scenes"].id
        for reader, built_from in ((views, views.scenes_id), (collide, collide.scenes_id)):
            if built_from != scenes_id:
                raise InvalidInputError(f"{reader.ref}: made from scene-build:{built_from[:12]}, "
                                        f"not from the given scene-build:{scenes_id[:12]}")
        if ScenesReader(inputs["scenes"]).objects_id != inputs["objects"].id:
            raise InvalidInputError(f"{inputs['scenes'].ref}: not built from the given {inputs['objects'].ref}")

    def opened(self, inputs: Inputs) -> LabelInputs:
        """This process's ``LabelInputs`` of ``inputs`` (made on first use)."""
        names = ("render", "collide", "scenes", "objects")
        return self._inputs.get(artifact_key(*(inputs[n] for n in names)), lambda: LabelInputs(inputs))

    def units(self, config: LabelConfig, inputs: Inputs) -> list[str]:
        n = len(self.opened(inputs).scene_views)
        return [f"{b:05d}" for b in range(math.ceil(n / config.scenes_per_unit))]

    def work_items(self, config: LabelConfig, inputs: Inputs, units: list[str]) -> int:
        """Views labelled in ``units``."""
        opened = self.opened(inputs)
        return sum(len(opened.scene_views[s]) for u in units for s in opened.unit_scenes(u, config.scenes_per_unit))

    def estimate_work(self, config: LabelConfig, upstream: Upstream) -> tuple[int, int] | None:
        if "render" not in upstream or "collide" not in upstream:
            return None
        scenes, views = upstream["collide"].items, upstream["render"].items  # collide's work items are scenes
        return math.ceil(scenes / config.scenes_per_unit), views

    def run_unit(self, config: LabelConfig, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> dict[str, Any]:
        hand, opened = load_hand(config.hand), self.opened(inputs)
        rows: list[dict[str, Any]] = []
        totals: Counter = Counter()
        scene_ids = opened.unit_scenes(unit, config.scenes_per_unit)
        for scene_id in scene_ids:
            labeler = SceneLabeler(scene_grasp_points(opened.collide, scene_id), scene_grasps(opened.collide, scene_id),
                                   hand, radius=config.radius_m, target_radius=config.target_radius)
            boxes = opened.affordance_boxes(opened.scenes.scene(scene_id))
            for view in sorted(opened.scene_views[scene_id]):
                cloud = opened.views.cloud_arrays(scene_id, view, ("points", "labels"))
                points = cloud["points"].astype(float)
                labels = labeler.label(points, cloud["labels"], affordance_masks(boxes, points, cloud["labels"]))
                write_arrays(out / view_group(scene_id, view),
                             {name: getattr(labels, name).astype(dtype) for name, dtype in LABEL_ARRAYS.items()})
                rows.append(_view_row(scene_id, view, labels))
                totals["views"] += 1
                totals["points"] += len(points)
                totals["targets"] += len(labels.target_point)
                totals["graspness_positive"] += int((labels.graspness == POSITIVE).any(axis=1).sum())
                totals["affordance_positive"] += int((labels.affordance == POSITIVE).sum())
        columns = {f.name: [r[f.name] for r in rows] for f in LABEL_VIEWS_TABLE}
        write_table(out / LABEL_VIEWS_DIR / f"{unit}.parquet", columns, LABEL_VIEWS_TABLE)
        per_type = np.zeros((3, len(hand.grasp_types)), dtype=np.int64)
        for r in rows:
            per_type += np.array([r["graspness_positive"], r["graspness_negative"], r["graspness_unknown"]])
        return {**totals, "per_type": per_type.tolist(), "scenes": len(scene_ids)}

    def finalize(self, config: LabelConfig, inputs: Inputs, units: dict[str, UnitRecord],
                 out: Path) -> FinalizeResult:
        write_root_group(out / LABELS_ZARR, {"graspforge.artifact": "label", "frame": "world"})
        totals: Counter = Counter()
        per_type = np.zeros((3, len(load_hand(config.hand).grasp_types)), dtype=np.int64)
        for record in units.values():
            totals.update({k: v for k, v in record.result.items() if k != "per_type"})
            per_type += np.array(record.result["per_type"], dtype=np.int64)
        points = totals["points"]
        names = load_hand(config.hand).grasp_type_names
        summary = {
            "grasp_types": names,  # the order of the graspness columns (the manifest sorts dict keys)
            "graspness": {name: {"positive": int(per_type[0, t]), "negative": int(per_type[1, t]),
                                 "unknown": int(per_type[2, t])} for t, name in enumerate(names)},
            "positive_affordance_share": totals["affordance_positive"] / points if points else 0.0,
            "radius_m": config.radius_m,
            "target_radius_m": config.target_radius,
        }
        counts = {k: int(totals[k]) for k in ("scenes", "views", "points", "targets")}
        return FinalizeResult(counts=counts, summary=summary,
                              tables={"label_views": table_version(LABEL_VIEWS_TABLE)})

    def render_summary(self, manifest: dict[str, Any]) -> Any:
        from rich.table import Table

        summary = manifest.get("summary", {})
        table = Table("grasp type", "positive", "negative", "unknown", title="graspness labels (points)",
                      title_justify="left", box=None)
        for name in summary.get("grasp_types", []):
            c = summary["graspness"][name]
            table.add_row(name.replace("_", " "), f"{c['positive']:,}", f"{c['negative']:,}", f"{c['unknown']:,}")
        share = summary.get("positive_affordance_share", 0.0)
        table.caption = f"positive affordance share: {100 * share:.1f} % of points"
        return table


class LabelInputs:
    """The inputs a worker's units share: the readers, and each scene's views (render artifact order)."""

    def __init__(self, inputs: Inputs) -> None:
        self.views, self.collide = ViewsReader(inputs["render"]), SceneGraspsReader(inputs["collide"])
        self.scenes, self.objects = ScenesReader(inputs["scenes"]), ObjectsReader(inputs["objects"])
        self.scene_views: dict[str, list[int]] = {}
        for r in self.views.table.select(["scene_id", "view"]).to_pylist():
            self.scene_views.setdefault(r["scene_id"], []).append(r["view"])

    def unit_scenes(self, unit: str, scenes_per_unit: int) -> list[str]:
        """The scenes of ``unit``."""
        start = int(unit) * scenes_per_unit
        return list(self.scene_views)[start:start + scenes_per_unit]

    def affordance_boxes(self, scene: Scene) -> list[tuple[int, np.ndarray, AffordanceBox | None]]:
        """Per scene object: its label, its pose (4, 4) object → world and its affordance box (object frame)."""
        return [(p.instance, p.matrix, self.objects.affordance(p.object_id)) for p in scene.objects]


def scene_grasp_points(collide: SceneGraspsReader, scene_id: str) -> SceneGraspPoints:
    """The scene's grasp points as ``SceneLabeler`` takes them."""
    t = collide.grasp_points(scene_id)
    return SceneGraspPoints(**{name: column_array(t, name) for name in
                               ("instance", "type_index", "point", "kept", "candidates", "point_index")})


def scene_grasps(collide: SceneGraspsReader, scene_id: str) -> SceneGrasps:
    """The scene's surviving grasps as ``SceneLabeler`` takes them."""
    t = collide.grasps(scene_id)
    return SceneGrasps(**{name: column_array(t, name) for name in
                          ("instance", "point_index", "type_index", "candidate", "robust", "depth_m", "wrist_quat",
                           "theta")})


def _view_row(scene_id: str, view: int, labels: Any) -> dict[str, Any]:
    g, a = labels.graspness, labels.affordance
    return {"scene_id": scene_id, "view": view, "n_points": len(a),
            "graspness_positive": (g == POSITIVE).sum(axis=0).tolist(),
            "graspness_negative": (g == NEGATIVE).sum(axis=0).tolist(),
            "graspness_unknown": (g == UNKNOWN).sum(axis=0).tolist(),
            "affordance_positive": int((a == POSITIVE).sum()), "affordance_negative": int((a == NEGATIVE).sum()),
            "affordance_unknown": int((a == UNKNOWN).sum()), "targets": len(labels.target_point),
            "labels": view_group(scene_id, view)}

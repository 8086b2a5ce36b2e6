"""The evaluate stage's inputs: checked against each other before any work, opened per scene, and the work
they are (attempt slots)."""

from __future__ import annotations

from typing import Any

from graspforge.artifacts.labels import LabelsReader
from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scene_grasps import SceneGraspsReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.artifacts.views import ViewsReader
from graspforge.core.errors import InvalidInputError
from graspforge.evaluation.scene_run import SceneInputs
from graspforge.stages.base import Inputs, SceneCounts


def check_inputs(config: Any, inputs: Inputs) -> None:
    """InvalidInputError (exit 3) when the inputs are not of the same scenes, objects and views, or a
    method lacks what it needs (labels and model need the views)."""
    scenes, grasps = ScenesReader(inputs["scenes"]), SceneGraspsReader(inputs["grasps"])
    if grasps.scenes_id != scenes.artifact.id:
        raise InvalidInputError(f"{grasps.ref}: collided in scene-build:{grasps.scenes_id[:12]}, "
                                f"not in the given {scenes.ref}")
    if scenes.objects_id != inputs["objects"].id:
        raise InvalidInputError(f"{scenes.ref}: built from objects:{scenes.objects_id[:12]}, "
                                f"not from the given {inputs['objects'].ref}")
    if "views" in inputs:
        views = ViewsReader(inputs["views"])
        if views.scenes_id != scenes.artifact.id:
            raise InvalidInputError(f"{views.ref}: rendered from scene-build:{views.scenes_id[:12]}, "
                                    f"not from the given {scenes.ref}")
    for method in ("labels", "model"):
        if method in config.methods and getattr(config, method) and "views" not in inputs:
            raise InvalidInputError(f"evaluate: the {method} method needs the scenes' views (--views REF)")
    if "labels" in inputs:
        labels = LabelsReader(inputs["labels"])
        if labels.render_id != inputs["views"].id or labels.collide_id != grasps.artifact.id:
            raise InvalidInputError(f"{labels.ref}: labels of render:{labels.render_id[:12]} and collide:"
                                    f"{labels.collide_id[:12]}, not of the given {inputs['views'].ref} and "
                                    f"{grasps.ref}")


def scene_inputs(config: Any, inputs: Inputs, scene_id: str) -> SceneInputs:
    """Scene ``scene_id`` and everything the methods read of it."""
    scene = ScenesReader(inputs["scenes"]).scene(scene_id)
    objects = ObjectsReader(inputs["objects"])
    wants = set(config.methods)
    labels = LabelsReader(inputs["labels"]) if "labels" in inputs and "labels" in wants else None
    return SceneInputs(scene=scene, records=[objects.object(p.object_id) for p in scene.objects],
                       grasps=SceneGraspsReader(inputs["grasps"]).grasps(scene_id),
                       views=ViewsReader(inputs["views"]) if "views" in inputs else None, labels=labels,
                       predictor=_predictor(config, inputs, labels is not None))


def _predictor(config: Any, inputs: Inputs, decode_labels: bool) -> Any:
    """The model's predictor; a decoder without a network when only the labels need one; else None."""
    if "model" in inputs and "model" in config.methods:
        from graspforge.artifacts.model import ModelReader

        return ModelReader(inputs["model"]).predictor(device=config.device)
    if decode_labels:
        from graspforge.hand import load_hand
        from graspforge.model.losses import GraspGeometry
        from graspforge.model.predict import Predictor

        return Predictor(None, GraspGeometry(load_hand(config.hand)))
    return None


def open_scene_run(config: Any, inputs: Inputs, scene_id: str, seed: Any, out: Any) -> Any:
    """A ``SceneRun`` of scene ``scene_id`` with the stage config's settings (``seed``: its SeedSequence,
    ``out``: the folder its pictures go to)."""
    from graspforge.evaluation.scene_run import SceneRun
    from graspforge.hand import load_hand

    return SceneRun(load_hand(config.hand), scene_inputs(config, inputs, scene_id), config.run_settings(), seed, out)


def attempt_slots(config: Any, n_objects: int) -> int:
    """The most attempts the stage config's variants make on a scene of ``n_objects``: ``per_object`` per
    object in the parallel protocol, ``max_failures`` per object (one round each) in the sequential one."""
    return n_objects * sum(config.per_object if v.protocol == "parallel" else config.max_failures
                           for v in config.variants())


def scene_attempt_slots(config: Any, inputs: Inputs, scene_ids: list[str]) -> int:
    """Attempt slots of the scenes ``scene_ids``, each with its own objects."""
    scenes = ScenesReader(inputs["scenes"])
    return sum(attempt_slots(config, len(scenes.scene(s).objects)) for s in scene_ids)


def planned_attempt_slots(config: Any, scenes: SceneCounts) -> tuple[int, int]:
    """(scenes of the config's split, their attempt slots) of planned scenes not built yet."""
    n = scenes.per_split.get(config.split, 0)
    return n, n * attempt_slots(config, scenes.objects_per_scene)

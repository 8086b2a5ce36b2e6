"""The pipeline's stages, one module each; looked up by name (imported lazily)."""

from __future__ import annotations

import importlib

from graspforge.core.errors import InvalidInputError
from graspforge.stages.base import Stage

#: Stage name -> "module:class", in pipeline order.
STAGES: dict[str, str] = {
    "objects": "graspforge.stages.objects:ObjectsStage",
    "sample": "graspforge.stages.sample:SampleStage",
    "simulate": "graspforge.stages.simulate:SimulateStage",
    "scene-build": "graspforge.stages.scene_build:SceneBuildStage",
    "render": "graspforge.stages.render:RenderStage",
    "collide": "graspforge.stages.collide:CollideStage",
    "label": "graspforge.stages.label:LabelStage",
    "train": "graspforge.stages.train:TrainStage",
    "evaluate": "graspforge.stages.evaluate:EvaluateStage",
}

#: Stage name -> what its command makes, in plain words (its line in ``graspforge --help``).
SUMMARIES: dict[str, str] = {
    "objects": "Build the object library: watertight meshes, convex parts, mass and surface samples.",
    "sample": "Sample grasp candidates on every object; drop those whose open hand penetrates it.",
    "simulate": "Label every grasp candidate by closing, holding and shaking the hand in MuJoCo.",
    "scene-build": "Build cluttered scenes: objects dropped and settled on a table in MuJoCo.",
    "render": "Render RGB-D views of every scene and their labelled point clouds.",
    "collide": "Move each object's valid grasps into the scenes; drop those that collide.",
    "label": "Label every view's points: graspness per grasp type, affordance, pose targets.",
    "train": "Train the grasp network on the labelled views of the train scenes.",
    "evaluate": "Run the simulated clutter benchmark: success and clearance rates per method.",
}


def get_stage(name: str) -> Stage:
    """The stage called ``name`` (InvalidInputError if there is none)."""
    try:
        target = STAGES[name]
    except KeyError:
        raise InvalidInputError(f"unknown stage {name!r} (known: {', '.join(STAGES)})") from None
    module, cls = target.split(":")
    return getattr(importlib.import_module(module), cls)()

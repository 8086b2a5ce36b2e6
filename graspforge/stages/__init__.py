"""The pipeline's stages, one module each; looked up by name (imported lazily)."""

from __future__ import annotations

import importlib

from graspforge.errors import InvalidInputError
from graspforge.stage import Stage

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


def get_stage(name: str) -> Stage:
    """The stage called ``name`` (InvalidInputError if there is none)."""
    try:
        target = STAGES[name]
    except KeyError:
        raise InvalidInputError(f"unknown stage {name!r} (known: {', '.join(STAGES)})") from None
    module, cls = target.split(":")
    return getattr(importlib.import_module(module), cls)()

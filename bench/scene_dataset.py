"""A small scene dataset built with the real stages, shared by bench/collide.py and bench/label.py."""

from __future__ import annotations

from pathlib import Path

from graspforge.artifacts.objects import ObjectsReader
from graspforge.executors import LocalExecutor
from graspforge.runner import run_stage
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.sample import SampleConfig, SampleStage
from graspforge.stages.scene_build import SceneBuildConfig, SceneBuildStage
from graspforge.stages.simulate import SimulateConfig, SimulateStage
from graspforge.store import Artifact, Workspace

REPO = Path(__file__).resolve().parent.parent


def build(ws: Workspace, *, objects: int, points: int, scenes: int, objects_per_scene: int) -> dict[str, Artifact]:
    """The default library; ``objects`` train objects spread over it, sampled (``points`` points x 3 depths
    x 4 rotations x 5 types) and simulated; ``scenes`` settled train scenes of them. By stage name."""
    pool = LocalExecutor(2)
    library = run_stage(ObjectsStage(), ObjectsConfig(manifest=REPO / "objects_manifest.yaml"), ws).artifact
    ids = ObjectsReader(library).split("train")[:: max(1, 161 // objects)][:objects]
    sample = run_stage(SampleStage(), SampleConfig(objects=library.ref, object_ids=ids, num_points=points, depths=3,
                                                   depth_step_m=0.03, rotations=4), ws, executor=pool).artifact
    simulate = run_stage(SimulateStage(), SimulateConfig(candidates=sample.ref, chunk_size=1024), ws,
                         executor=pool).artifact
    built = run_stage(SceneBuildStage(), SceneBuildConfig(
        objects=library.ref, train_scenes=scenes, test_scenes=0, block_size=4, object_ids=ids,
        objects_per_scene=min(objects_per_scene, len(ids))), ws, executor=pool).artifact
    return {"objects": library, "sample": sample, "simulate": simulate, "scene-build": built}

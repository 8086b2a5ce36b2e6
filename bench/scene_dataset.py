"""A small scene dataset built with the real stages, shared by bench/collide.py and bench/label.py."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from graspforge.artifacts.objects import ObjectsReader
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.sample import SampleConfig, SampleStage
from graspforge.stages.scene_build import SceneBuildConfig, SceneBuildStage
from graspforge.stages.simulate import SimulateConfig, SimulateStage
from graspforge.store.workspace import Artifact, Workspace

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


def time_units(stage: Any, config: Any, ws: Workspace,
               out: Path) -> tuple[Any, dict[str, Artifact], list, float, float]:
    """Bind ``config``, then run every unit of ``stage`` in this process into ``out``: the bound config, the
    inputs, the units' results, and the process CPU and wall seconds they took (one core: units are
    single-threaded)."""
    config = stage.bind(config, ws, {})
    inputs = {name: ws.resolve(ref) for name, ref in stage.input_refs(config).items()}
    stage.validate(config, inputs)
    cpu = wall = 0.0
    results = []
    for unit in stage.units(config, inputs):
        c, w = time.process_time(), time.perf_counter()
        results.append(stage.run_unit(config, inputs, unit, None, out / unit))
        cpu += time.process_time() - c
        wall += time.perf_counter() - w
    return config, inputs, results, cpu, wall


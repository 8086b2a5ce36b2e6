"""Benchmark the scene-build stage: seconds of one core per scene, projected to the paper's 5,000 scenes.

Builds the default 179-object library into a temporary workspace (about 10 s), then runs the
stage's own unit of work (draw, drop, settle, write the block's Parquet files) in this process
for ``--scenes`` train scenes in blocks of ``--block``, timing process CPU time (= one core: a
unit is single-threaded). Target: 5,000 scenes in at most 3 core-hours (2.16 s per scene).

Run: ``python bench/scenes.py [--scenes 64] [--objects-per-scene 10] [--block 16]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from graspforge.orchestration.runner import run_stage
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.scene_build import SceneBuildConfig, SceneBuildStage
from graspforge.store.workspace import Workspace

REPO = Path(__file__).resolve().parent.parent
PAPER_SCENES = 5000
TARGET_CORE_HOURS = 3.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", type=int, default=64)
    parser.add_argument("--objects-per-scene", type=int, default=10)
    parser.add_argument("--block", type=int, default=16)
    parser.add_argument("--manifest", type=Path, default=REPO / "objects_manifest.yaml")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        ws = Workspace(Path(tmp) / "ws")
        objects = run_stage(ObjectsStage(), ObjectsConfig(manifest=args.manifest), ws).artifact
        stage = SceneBuildStage()
        config = SceneBuildConfig(train_scenes=args.scenes, test_scenes=0, objects_per_scene=args.objects_per_scene,
                                  block_size=args.block)
        inputs = {"objects": objects}
        stage.validate(config, inputs)
        cpu = wall = 0.0
        results = []
        for unit in stage.units(config, inputs):
            out = Path(tmp) / "out" / unit
            c, w = time.process_time(), time.perf_counter()
            results.append(stage.run_unit(config, inputs, unit, None, out))
            cpu += time.process_time() - c
            wall += time.perf_counter() - w
    per_scene = cpu / args.scenes
    core_hours = per_scene * PAPER_SCENES / 3600
    kept = sum(r["objects"] for r in results)
    removed = {k: sum(r["removed"][k] for r in results) for k in results[0]["removed"]}
    sim = sum(r["sim_time_s"] for r in results) / args.scenes
    print(f"{args.scenes} scenes x {args.objects_per_scene} objects: {cpu:.1f} s CPU ({wall:.1f} s wall), "
          f"{per_scene:.3f} s/scene/core; kept {kept / args.scenes:.2f} objects/scene, removed {removed}; "
          f"{sim:.2f} s simulated per scene; deepest contact "
          f"{1000 * max(r['max_penetration_m'] for r in results):.2f} mm")
    print(f"projected: {PAPER_SCENES} scenes in {core_hours:.2f} core-hours (target <= {TARGET_CORE_HOURS})")


if __name__ == "__main__":
    main()

"""Benchmark the evaluate stage's pieces on an existing workspace: process CPU seconds per grasp
attempt (the whole-scene MuJoCo model: approach, close, Int, lift), per re-rendered view of the
sequential protocol (the scene less one object, captured at the render artifact's settings) and
per diagnosis of a failed oracle grasp (up to three re-runs on the object alone).

The workspace needs a ``collide`` and a ``render`` artifact of the same test scenes (e.g. the smoke
pipeline's). Every oracle grasp of every test scene is attempted once; every scene is re-rendered
once without each of its objects.

Run: ``python bench/evaluate.py --workspace WS [--grasps collide:latest] [--views render:latest]``
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("EGL_PLATFORM", "surfaceless")

import numpy as np

from graspforge.evaluation.inputs import open_scene_run
from graspforge.evaluation.methods import oracle_grasps
from graspforge.stages.evaluate import EvaluateConfig, EvaluateStage
from graspforge.store.workspace import Workspace


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workspace", required=True)
    parser.add_argument("--grasps", default="collide:latest")
    parser.add_argument("--views", default="render:latest")
    args = parser.parse_args()
    ws = Workspace(args.workspace)
    stage = EvaluateStage()
    config = stage.bind(EvaluateConfig(grasps=args.grasps, views=args.views), ws, {})
    inputs = {name: ws.resolve(ref) for name, ref in stage.input_refs(config).items()}
    attempt_s, capture_s, diagnose_s, points = [], [], [], []
    for unit in stage.units(config, inputs):
        run = open_scene_run(config, inputs, unit, np.random.SeedSequence(0), ws.root)
        everything = tuple(range(len(run.scene.objects)))
        run.executor(everything)
        for k in everything:
            for c in oracle_grasps(run.source.grasps, run.scene, k):
                name = run.hand.grasp_types[c.type_index].name
                start = time.process_time()
                run.executor(everything).attempt(k, name, c.wrist_pos, c.wrist_quat)
                attempt_s.append(time.process_time() - start)
                start = time.process_time()
                run.diagnose(c, everything, name)
                diagnose_s.append(time.process_time() - start)
            start = time.process_time()
            seen = run.observation(tuple(j for j in everything if j != k))
            capture_s.append(time.process_time() - start)
            points.append(len(seen.points))
    settings = inputs["views"].params
    print(f"{len(capture_s)} re-rendered views ({settings['camera']['width']} x {settings['camera']['height']}, "
          f"{settings['points']} points; mean {np.mean(points):.0f} kept): "
          f"{np.mean(capture_s):.3f} s CPU each (max {np.max(capture_s):.3f})")
    if attempt_s:
        print(f"{len(attempt_s)} oracle attempts: {np.mean(attempt_s):.3f} s CPU each (max {np.max(attempt_s):.3f}); "
              f"diagnosis (as if failed): {np.mean(diagnose_s):.3f} s CPU each")


if __name__ == "__main__":
    main()

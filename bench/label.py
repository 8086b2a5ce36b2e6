"""Benchmark the label stage: points labelled per second of one core.

Builds, in a temporary workspace, with the real stages: the default 179-object library, candidates
of ``--objects`` train objects (``--points`` grasp points x 3 depths x 4 rotations x 5 types), their
simulation, ``--scenes`` settled train scenes of those objects, their render (4 views, ``--cloud``
points per view, 640 x 480) and collide (``success`` grasps, so that there are positives to find).
It then runs label's own unit of work in this process, timing process CPU time (one core).
Target: >= 1,000,000 points labelled/s/core. Reading each view's cloud and writing its labels
(Zarr, zstd) are inside the timed unit.

Run: ``python bench/label.py [--objects 10] [--points 64] [--scenes 4] [--cloud 40000]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("EGL_PLATFORM", "surfaceless")

import pyarrow.compute as pc
import scene_dataset  # noqa: E402  (bench/scene_dataset.py)

from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scene_grasps import SceneGraspsReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.artifacts.views import ViewsReader
from graspforge.hand import load_hand
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage  # noqa: E402
from graspforge.scene.labeling import SceneLabeler, affordance_masks  # noqa: E402
from graspforge.stages.collide import CollideConfig, CollideStage  # noqa: E402
from graspforge.stages.label import LabelConfig, LabelStage, scene_grasp_points, scene_grasps  # noqa: E402
from graspforge.stages.render import RenderConfig, RenderStage  # noqa: E402
from graspforge.store.workspace import Workspace  # noqa: E402

PAPER_POINTS = 20000 * 40000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--objects", type=int, default=10)
    parser.add_argument("--points", type=int, default=64)
    parser.add_argument("--scenes", type=int, default=4)
    parser.add_argument("--cloud", type=int, default=40000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        ws, pool = Workspace(Path(tmp) / "ws"), LocalExecutor(2)
        built = scene_dataset.build(ws, objects=args.objects, points=args.points, scenes=args.scenes,
                                    objects_per_scene=args.objects)
        scenes, simulate = built["scene-build"], built["simulate"]
        render = run_stage(RenderStage(), RenderConfig(scenes=scenes.ref, points=args.cloud), ws,
                           executor=pool).artifact
        collide = run_stage(CollideStage(), CollideConfig(scenes=scenes.ref, grasps=simulate.ref,
                                                          criterion="success"), ws, executor=pool).artifact
        label = LabelConfig(render=render.ref, collide=collide.ref, scenes_per_unit=1)
        config, inputs, results, cpu, wall = scene_dataset.time_units(LabelStage(), label, ws, Path(tmp) / "out")
        rules_points, rules_cpu = labelling_alone(config, inputs)
    points = sum(r["points"] for r in results)
    views = sum(r["views"] for r in results)
    positive = sum(r["graspness_positive"] for r in results)
    rate = points / cpu
    targets = sum(r["targets"] for r in results)
    print(f"{views} views of {args.scenes} scenes x {args.objects} objects, {points:,} points "
          f"({100 * positive / max(points, 1):.1f} % positive for some type), {targets:,} targets")
    print(f"throughput      : {rate:,.0f} points/s/core ({cpu:.2f} s CPU, {wall:.2f} s wall; target >= 1,000,000)")
    print(f"paper projection: 20,000 views x 40,000 points in {PAPER_POINTS / rate / 3600:.2f} core-hours")
    print(f"labelling alone : {rules_points / rules_cpu:,.0f} points/s/core (KD-tree pairs, rules and targets; "
          f"no Zarr reads or writes; {rules_cpu:.2f} s CPU)")


def labelling_alone(config: LabelConfig, inputs: dict) -> tuple[int, float]:
    """Points and CPU seconds of ``SceneLabeler`` alone over every view (clouds read before the clock starts)."""
    views, collide = ViewsReader(inputs["render"]), SceneGraspsReader(inputs["collide"])
    scenes, objects, hand = ScenesReader(inputs["scenes"]), ObjectsReader(inputs["objects"]), load_hand(config.hand)
    points, cpu = 0, 0.0
    for scene_id in dict.fromkeys(views.table.column("scene_id").to_pylist()):
        scene = scenes.scene(scene_id)
        grasp_points, grasps = scene_grasp_points(collide, scene_id), scene_grasps(collide, scene_id)
        clouds = [views.cloud(scene_id, k) for k in range(len(views.table.filter(
            pc.equal(views.table.column("scene_id"), scene_id))))]
        c = time.process_time()
        labeler = SceneLabeler(grasp_points, grasps, hand, radius=config.radius_m)
        boxes = [(p.instance, p.matrix, objects.affordance(p.object_id)) for p in scene.objects]
        for cloud in clouds:
            xyz = cloud.points.astype(float)
            labeler.label(xyz, cloud.labels, affordance_masks(boxes, xyz, cloud.labels))
            points += len(xyz)
        cpu += time.process_time() - c
    return points, cpu


if __name__ == "__main__":
    main()

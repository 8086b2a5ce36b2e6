"""Benchmark the collide stage: hand-configuration checks per second of one core, projected to the paper.

Builds, in a temporary workspace, with the real stages: the default 179-object library, candidates
of ``--objects`` train objects (``--points`` points x 3 depths x 4 rotations x 5 types), their
simulation (``success`` and ``robust`` labels), and ``--scenes`` settled train scenes of
``--objects-per-scene`` of those objects. It then runs collide's own unit of work in this process,
timing process CPU time (one core: a unit is single-threaded). A "check" is one hand configuration
(pre-grasp, open or final hand of one scene grasp, or one pose of its approach) against the whole scene
(on the approach, also against the grasped object). Target: >= 20,000 checks/s/core (issue: the
predecessor rebuilt a BVH per check); scene grasps/s/core is the figure that compares across the
checks' count per grasp.

The stage figure depends on how many grasps a scene holds: the per-scene set-up (FCL shapes placed,
one batch per pose) is paid once per scene. This bench's small grid gives a few hundred valid grasps
per scene where the paper's has about a million, so it also times the checks alone at the paper's
batch sizes: every sampled (non-pruned) candidate of the scene's objects, open hand and closed hand,
in one batch per scene through the same ``SceneCollider``.

Run: ``python bench/collide.py [--objects 10] [--points 16] [--scenes 48] [--criterion success]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import scene_dataset  # bench/scene_dataset.py

from graspforge.artifacts.candidates import CandidatesReader
from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scene_grasps import REMOVAL_REASONS
from graspforge.artifacts.scenes import ScenesReader
from graspforge.core.transforms import matrix_to_quat, quat_to_matrix
from graspforge.hand import load_hand
from graspforge.hand.scene_collision import ConvexObject, SceneCollider
from graspforge.stages.collide import CollideConfig, CollideStage
from graspforge.store.workspace import Workspace

PAPER_SCENES, PAPER_OBJECTS_PER_SCENE, PAPER_VALID_PER_OBJECT = 5000, 10, 17.6e6 / 179


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--objects", type=int, default=10)
    parser.add_argument("--points", type=int, default=16)
    parser.add_argument("--scenes", type=int, default=48,
                        help="settled scenes; 48 time the stage for ~3 s of CPU (16 gave 1-2 s and a 2x spread)")
    parser.add_argument("--objects-per-scene", type=int, default=10)
    parser.add_argument("--criterion", default="success", choices=["robust", "success"])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        ws = Workspace(Path(tmp) / "ws")
        built = scene_dataset.build(ws, objects=args.objects, points=args.points, scenes=args.scenes,
                                    objects_per_scene=args.objects_per_scene)
        scenes, simulate = built["scene-build"], built["simulate"]
        n_objects = len(ScenesReader(scenes).scene(ScenesReader(scenes).scene_ids()[0]).objects)
        collide = CollideConfig(scenes=scenes.ref, grasps=simulate.ref, criterion=args.criterion, scenes_per_unit=4)
        config, inputs, results, cpu, wall = scene_dataset.time_units(CollideStage(), collide, ws, Path(tmp) / "out")
        dense_checks, dense_cpu = dense_check_rate(inputs, load_hand(config.hand), config.margin_m)
    checks = sum(r["checks"] for r in results)
    grasps_in = sum(r["grasps_in"] for r in results)
    kept = sum(r["kept"] for r in results)
    rate = checks / cpu
    per_grasp = checks / max(grasps_in, 1)
    paper_checks = PAPER_SCENES * PAPER_OBJECTS_PER_SCENE * PAPER_VALID_PER_OBJECT * per_grasp
    kept_pct = 100 * kept / max(grasps_in, 1)
    print(f"{args.scenes} scenes x {n_objects} of {args.objects} objects, "
          f"{args.criterion} grasps: {grasps_in:,} scene grasps in, {kept:,} kept ({kept_pct:.1f} %)")
    print(f"checks          : {checks:,} hand configurations ({per_grasp:.2f} per scene grasp)")
    print(f"throughput      : {rate:,.0f} checks/s/core ({cpu:.2f} s CPU, {wall:.2f} s wall; target >= 20,000), "
          f"{grasps_in / cpu:,.0f} scene grasps/s/core")
    print(f"paper projection: {paper_checks:.3g} checks = {paper_checks / rate / 3600:,.0f} core-hours "
          f"(5,000 scenes x 10 objects x {PAPER_VALID_PER_OBJECT:,.0f} valid grasps per object)")
    removed = {k: sum(r.get(k, 0) for r in results) for k in REMOVAL_REASONS}
    print(f"removed         : {removed}")
    print(f"checks alone    : {dense_checks / dense_cpu:,.0f} checks/s/core ({dense_checks:,} configurations in "
          f"{dense_cpu:.2f} s CPU, one batch per scene; paper projection "
          f"{paper_checks / (dense_checks / dense_cpu) / 3600:,.0f} core-hours)")


def dense_check_rate(inputs: dict, hand, margin: float) -> tuple[int, float]:
    """Check every non-pruned candidate of every scene object (open and closed hand) against its scene."""
    scenes, objects = ScenesReader(inputs["scenes"]), ObjectsReader(inputs["objects"])
    candidates = CandidatesReader(inputs["candidates"])
    shapes = {oid: ConvexObject.from_parts(objects.object(oid).parts) for oid in candidates.object_ids}
    open_theta = np.array([hand.couple(g.open) for g in hand.grasp_types])
    close_theta = np.array([hand.couple(g.close) for g in hand.grasp_types])
    checks, cpu = 0, 0.0
    for scene_id in scenes.scene_ids():
        scene = scenes.scene(scene_id)
        pos, quat, theta, ignore = [], [], [], []
        for k, p in enumerate(scene.objects):
            table = candidates.candidates(p.object_id, ["wrist_pos", "wrist_quat", "type_index", "pruned"])
            keep = ~table.column("pruned").to_numpy(zero_copy_only=False)
            rot = p.matrix[:3, :3]
            wrist_pos = np.array(table.column("wrist_pos").to_pylist())[keep] @ rot.T + p.matrix[:3, 3]
            wrist_quat = matrix_to_quat(rot @ quat_to_matrix(np.array(table.column("wrist_quat").to_pylist())[keep]))
            types = table.column("type_index").to_numpy()[keep]
            for thetas in (open_theta, close_theta):
                pos.append(wrist_pos)
                quat.append(wrist_quat)
                theta.append(thetas[types])
                ignore.append(np.full(len(types), k))
        c = time.process_time()
        collider = SceneCollider(hand, [(shapes[p.object_id], p.matrix) for p in scene.objects],
                                 table_size_xy=tuple(scene.table_size_m[:2]), margin=margin)
        collider.check(np.vstack(pos), np.vstack(quat), np.vstack(theta), ignore=np.concatenate(ignore))
        cpu += time.process_time() - c
        checks += sum(len(x) for x in pos)
    return checks, cpu


if __name__ == "__main__":
    main()

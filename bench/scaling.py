"""Scaling of the simulate stage: 1 vs 2 workers, and 1x vs 2x the work (twice the grasp points).

    python bench/scaling.py [--objects mug_000,can_000] [--points 16] [--chunk 128]

Builds (once, in a bench workspace) the default object library and small candidate sets,
then times the real ``simulate`` stage through ``run_stage`` (pool start-up, unit commits
and publishing included):
  - speedup = wall(1 worker) / wall(2 workers) on the same candidates (target >= 1.8);
  - work ratio = wall(2x candidates) / wall(1x candidates), 2 workers (target <= 2.1).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("EGL_PLATFORM", "surfaceless")

from graspforge.orchestration.executors import LocalExecutor, available_cores  # noqa: E402
from graspforge.orchestration.runner import run_stage  # noqa: E402
from graspforge.stages.objects import ObjectsConfig, ObjectsStage  # noqa: E402
from graspforge.stages.sample import SampleConfig, SampleStage  # noqa: E402
from graspforge.stages.simulate import SimulateConfig, SimulateStage  # noqa: E402
from graspforge.store.workspace import Workspace  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def timed_simulate(ws: Workspace, candidates_id: str, workers: int, chunk: int) -> tuple[float, int]:
    """Wall seconds of a forced simulate run and the number of candidates it simulated."""
    start = time.perf_counter()
    result = run_stage(SimulateStage(), SimulateConfig(candidates=f"sample:{candidates_id}", chunk_size=chunk), ws,
                       executor=LocalExecutor(workers), force=True)
    return time.perf_counter() - start, int(result.artifact.counts["candidates"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objects", default="mug_000,can_000,bottle_000,box_000")
    parser.add_argument("--points", type=int, default=16)
    parser.add_argument("--depths", type=int, default=4)
    parser.add_argument("--rotations", type=int, default=4)
    parser.add_argument("--chunk", type=int, default=128)
    parser.add_argument("--workspace", type=Path, default=Path(tempfile.gettempdir()) / "graspforge-bench-scaling")
    args = parser.parse_args()

    ws = Workspace(args.workspace)
    objects = run_stage(ObjectsStage(), ObjectsConfig(manifest=REPO / "objects_manifest.yaml"), ws).artifact
    ids = args.objects.split(",")

    def candidates(points: int) -> str:
        cfg = SampleConfig(objects=f"objects:{objects.id}", object_ids=ids, num_points=points,
                           depths=args.depths, rotations=args.rotations)
        return run_stage(SampleStage(), cfg, ws).artifact_id

    small, large = candidates(args.points), candidates(2 * args.points)
    print(f"machine: {available_cores()} cores; objects {ids}; {args.points} (1x) and {2 * args.points} (2x) "
          f"points per object; chunk {args.chunk}")
    t1, n_small = timed_simulate(ws, small, 1, args.chunk)
    t2, _ = timed_simulate(ws, small, 2, args.chunk)
    t2_large, n_large = timed_simulate(ws, large, 2, args.chunk)
    print(f"1x work ({n_small} candidates): 1 worker {t1:.1f} s, 2 workers {t2:.1f} s -> speedup {t1 / t2:.2f} "
          f"(target >= 1.8)")
    print(f"2x work ({n_large} candidates), 2 workers: {t2_large:.1f} s -> time ratio {t2_large / t2:.2f} "
          f"for work ratio {n_large / n_small:.2f} (target <= 2.1)")


if __name__ == "__main__":
    main()

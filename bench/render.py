"""Benchmark the render stage: views per second on this machine's cores, back-projection and writes included.

Builds the default 179-object library and ``--scenes`` train scenes of 10 objects into a temporary
workspace, then

1. renders ``--cpu-scenes`` of them in this process (the stage's own ``render_scene``: render RGB,
   depth and labels, back-project, crop, sample, mesh normals, PNG + Zarr writes) and reports
   process CPU seconds per view (MuJoCo's EGL renderer here is Mesa's llvmpipe, whose threads
   count in the process's CPU time);
2. runs the whole stage on ``--workers`` local worker processes and reports wall-clock views/s and
   the CPU seconds its worker processes used (polled with psutil every 0.1 s), from which the
   views/s the same run gives on that many free cores follows.

Target: at least 5 views/s on 2 cores at 640 x 480 with 40,000 points per view.

Run: ``python bench/render.py [--scenes 12] [--cpu-scenes 4] [--workers 2]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import threading
import time
from pathlib import Path
from typing import Self

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.render import RenderConfig, RenderStage, render_scene
from graspforge.stages.scene_build import SceneBuildConfig, SceneBuildStage
from graspforge.store.workspace import Workspace

REPO = Path(__file__).resolve().parent.parent
TARGET_VIEWS_PER_S = 5.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", type=int, default=12)
    parser.add_argument("--cpu-scenes", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--manifest", type=Path, default=REPO / "objects_manifest.yaml")
    args = parser.parse_args()
    config = RenderConfig()
    with tempfile.TemporaryDirectory() as tmp:
        ws = Workspace(Path(tmp) / "ws")
        objects = run_stage(ObjectsStage(), ObjectsConfig(manifest=args.manifest), ws).artifact
        scenes = run_stage(SceneBuildStage(), SceneBuildConfig(objects=objects.ref, train_scenes=args.scenes,
                                                               test_scenes=0, block_size=4), ws).artifact
        reader, library = ScenesReader(scenes), ObjectsReader(objects)
        ids = reader.scene_ids()[:args.cpu_scenes]
        render_scene(config, reader.scene(ids[0]), library, Path(tmp) / "warm")  # imports, EGL, object caches
        cpu, wall = time.process_time(), time.perf_counter()
        for sid in ids:
            render_scene(config, reader.scene(sid), library, Path(tmp) / "cpu" / sid)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        views = len(ids) * config.views
        print(f"in-process: {views} views ({config.camera.width}x{config.camera.height}, {config.points:,} points): "
              f"{cpu / views:.3f} CPU s/view, {wall / views:.3f} wall s/view")
        with WorkerCPU() as workers:
            start = time.perf_counter()
            result = run_stage(RenderStage(), config, ws, executor=LocalExecutor(args.workers))
            elapsed = time.perf_counter() - start
        children = workers.seconds
        n = result.artifact.counts["views"]
        size = sum(f.stat().st_size for f in result.artifact.path.rglob("*") if f.is_file()) / n / 1e6
        print(f"stage on {args.workers} workers: {n} views in {elapsed:.1f} s wall = {n / elapsed:.2f} views/s as "
              f"measured; workers used {children:.1f} CPU s = {children / n:.3f} CPU s/view (worker start-up, "
              f"EGL contexts and object loading included) -> {args.workers * n / children:.2f} views/s on "
              f"{args.workers} free cores (target >= {TARGET_VIEWS_PER_S}); {size:.2f} MB per view on disk")


class WorkerCPU(threading.Thread):
    """Polls the CPU time of this process's descendants (the worker pool) every 0.1 s while in use."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.latest: dict[int, float] = {}
        self.done = threading.Event()

    def run(self) -> None:
        import psutil

        me = psutil.Process()
        while not self.done.wait(0.1):
            for child in me.children(recursive=True):
                try:
                    t = child.cpu_times()
                    self.latest[child.pid] = t.user + t.system
                except psutil.Error:
                    continue

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.done.set()
        self.join()

    @property
    def seconds(self) -> float:
        return sum(self.latest.values())

if __name__ == "__main__":
    main()

"""Shared test set-up: headless rendering, the toy stage, and small workspaces."""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("EGL_PLATFORM", "surfaceless")

import pytest  # noqa: E402

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
sys.path.insert(0, str(TESTS))

from graspforge.stages import STAGES  # noqa: E402

STAGES.setdefault("toy", "toy_stage:ToyStage")


@pytest.fixture
def workspace(tmp_path: Path):
    from graspforge.store.workspace import Workspace

    return Workspace(tmp_path / "ws")


def subprocess_env() -> dict[str, str]:
    """Environment for a graspforge subprocess that also knows the toy stage."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), str(REPO), env.get("PYTHONPATH", "")])
    return env


def kill_after_units(proc, workspace, units: int, timeout_s: float = 300.0) -> None:
    """SIGKILL ``proc`` once its (only) unpublished run in ``workspace`` has committed ``units`` units."""
    import signal
    import time

    from graspforge.orchestration.runner import staging_status

    deadline = time.time() + timeout_s
    while time.time() < deadline:
        status = staging_status(workspace)
        if status and status[0].done >= units:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()


def tiny_scene_pipeline(root: Path, manifest: str, *, train_scenes: int, test_scenes: int, objects_per_scene: int):
    """objects -> sample (8 points x 2 depths x 4 rotations) -> simulate (``success`` valid) -> scene-build,
    with the real stages, in the workspace ``root/ws`` built from the object manifest text ``manifest``."""
    from graspforge.orchestration.executors import LocalExecutor
    from graspforge.orchestration.runner import run_stage
    from graspforge.stages.objects import ObjectsConfig, ObjectsStage
    from graspforge.stages.sample import SampleConfig, SampleStage
    from graspforge.stages.scene_build import SceneBuildConfig, SceneBuildStage
    from graspforge.stages.simulate import SimulateConfig, SimulateStage
    from graspforge.store.workspace import Workspace

    (root / "objects.yaml").write_text(manifest)
    ws, one = Workspace(root / "ws"), LocalExecutor(1)
    objects = run_stage(ObjectsStage(), ObjectsConfig(manifest=root / "objects.yaml", surface_samples=256), ws,
                        executor=one).artifact
    sample = run_stage(SampleStage(), SampleConfig(objects=objects.ref, num_points=8, depths=2, depth_step_m=0.03,
                                                   rotations=4), ws, executor=one).artifact
    run_stage(SimulateStage(), SimulateConfig(candidates=sample.ref, valid_criterion="success"), ws,
              executor=LocalExecutor(2))
    run_stage(SceneBuildStage(), SceneBuildConfig(objects=objects.ref, train_scenes=train_scenes,
                                                  test_scenes=test_scenes, objects_per_scene=objects_per_scene,
                                                  block_size=3), ws, executor=one)
    return ws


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
    from graspforge.store import Workspace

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

    from graspforge.runner import staging_status

    deadline = time.time() + timeout_s
    while time.time() < deadline:
        status = staging_status(workspace)
        if status and status[0].done >= units:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()

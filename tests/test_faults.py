"""Faults and scale-out: dead workers, concurrent runs, a real Dask cluster."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import subprocess_env
from toy_stage import ToyConfig, ToyStage

from graspforge.orchestration.audit import audit
from graspforge.orchestration.executors import DaskExecutor, LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.store.workspace import Workspace


def test_worker_killed_mid_unit_is_redone(tmp_path: Path) -> None:
    marker = tmp_path / "crashed"
    ws = Workspace(tmp_path / "ws")
    result = run_stage(ToyStage(), ToyConfig(n_units=6, crash_once_file=str(marker)), ws,
                       executor=LocalExecutor(2))
    assert marker.exists(), "the test hook must have killed a worker"
    clean = run_stage(ToyStage(), ToyConfig(n_units=6), Workspace(tmp_path / "clean"), executor=LocalExecutor(1))
    assert result.artifact.manifest["files"] == clean.artifact.manifest["files"]


CONCURRENT = """
import sys
from conftest import *
from toy_stage import ToyConfig, ToyStage
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.store.workspace import Workspace
r = run_stage(ToyStage(), ToyConfig(n_units=6, sleep_s=0.05), Workspace(sys.argv[1]), executor=LocalExecutor(1))
print(r.status.value)
"""


def test_two_runs_on_one_workspace_at_once(tmp_path: Path) -> None:
    ws_root = tmp_path / "ws"
    procs = [subprocess.Popen([sys.executable, "-c", CONCURRENT, str(ws_root)], env=subprocess_env(),
                              stdout=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = [p.communicate(timeout=120)[0].strip() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert set(outputs) <= {"built", "up to date"}
    ws = Workspace(ws_root)
    (artifact,) = ws.artifacts("toy")
    assert audit(ws, artifact).ok
    clean = run_stage(ToyStage(), ToyConfig(n_units=6), Workspace(tmp_path / "clean"), executor=LocalExecutor(1))
    assert artifact.manifest["files"] == clean.artifact.manifest["files"]


def test_dask_local_cluster_matches_local_executor(tmp_path: Path) -> None:
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        dask = run_stage(ToyStage(), ToyConfig(n_units=5), Workspace(tmp_path / "dask"),
                         executor=DaskExecutor(cluster.scheduler_address))
    local = run_stage(ToyStage(), ToyConfig(n_units=5), Workspace(tmp_path / "local"), executor=LocalExecutor(2))
    assert dask.artifact.manifest["content_hash"] == local.artifact.manifest["content_hash"]

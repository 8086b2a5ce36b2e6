"""Cluster-scale mechanics on the real stages: Dask, shards + commit, SIGKILL + resume (tiny inputs)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import kill_after_units, subprocess_env

from graspforge.orchestration.executors import DaskExecutor, LocalExecutor
from graspforge.orchestration.runner import run_stage, staging_status
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.sample import SampleConfig, SampleStage
from graspforge.stages.simulate import SimulateConfig, SimulateStage
from graspforge.store.workspace import Workspace

MANIFEST = """
version: 1
procedural:
  seed: 5
  density: 500.0
  friction: 0.8
  test_count: 0
  categories:
    can: {count: 1, affordance: false}
    mug: {count: 1, affordance: true}
"""
CHUNK = 16


@pytest.fixture(scope="module")
def seeded(tmp_path_factory) -> Path:
    """A workspace holding a tiny objects and sample artifact (copied per test)."""
    root = tmp_path_factory.mktemp("scale")
    (root / "objects.yaml").write_text(MANIFEST)
    ws = Workspace(root / "ws")
    objects = run_stage(ObjectsStage(), ObjectsConfig(manifest=root / "objects.yaml", surface_samples=256), ws,
                        executor=LocalExecutor(1)).artifact
    run_stage(SampleStage(), SampleConfig(objects=objects.ref, num_points=4, depths=2, rotations=2), ws,
              executor=LocalExecutor(1))
    return root / "ws"


@pytest.fixture
def ws(seeded: Path, tmp_path: Path) -> Workspace:
    shutil.copytree(seeded, tmp_path / "ws")
    return Workspace(tmp_path / "ws")


def simulate(ws: Workspace, executor=None, **kw):
    return run_stage(SimulateStage(), SimulateConfig(chunk_size=CHUNK), ws, executor=executor or LocalExecutor(1), **kw)


def test_dask_local_cluster_gives_the_local_content_hash(ws: Workspace, tmp_path: Path) -> None:
    from distributed import LocalCluster

    local = simulate(ws).artifact
    other = Workspace(tmp_path / "ws")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        dask = simulate(other, DaskExecutor(cluster.scheduler_address), force=True).artifact
    assert dask.manifest["content_hash"] == local.manifest["content_hash"]
    assert dask.counts == local.counts


def gf(ws: Workspace, *args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "graspforge", "-q", "-w", str(ws.root), *args],
                            env=subprocess_env(), **kw)


def test_two_shard_processes_then_commit_equal_one_run(ws: Workspace, tmp_path: Path) -> None:
    whole = Workspace(tmp_path / "whole")
    shutil.copytree(ws.root, whole.root)
    reference = simulate(whole).artifact
    procs = [gf(ws, "simulate", "--set", f"chunk_size={CHUNK}", "--workers", "1", "--shard", f"{i}/2")
             for i in range(2)]
    assert [p.wait(timeout=300) for p in procs] == [0, 0]
    commit = subprocess.run([sys.executable, "-m", "graspforge", "-w", str(ws.root), "artifacts", "commit",
                             f"simulate:{reference.id}"], env=subprocess_env(), capture_output=True, text=True)
    assert commit.returncode == 0, commit.stderr
    published = ws.resolve("simulate:latest")
    assert published.id == reference.id
    assert published.manifest["content_hash"] == reference.manifest["content_hash"]


def test_sigkill_mid_simulate_then_resume_is_identical(ws: Workspace, tmp_path: Path) -> None:
    whole = Workspace(tmp_path / "whole")
    shutil.copytree(ws.root, whole.root)
    reference = simulate(whole).artifact
    proc = gf(ws, "simulate", "--set", f"chunk_size={CHUNK}", "--workers", "1")
    kill_after_units(proc, ws, 2)
    assert ws.artifacts("simulate") == []
    (before,) = staging_status(ws)
    assert 0 < before.done < before.total
    resumed = simulate(ws)
    assert resumed.units_run == before.total - before.done  # no committed unit is redone
    assert resumed.artifact.manifest["content_hash"] == reference.manifest["content_hash"]


READER = """
import sys, json, glob
import duckdb, pyarrow.parquet as pq, zarr
root = sys.argv[1]
objects = glob.glob(root + "/objects/*/objects.parquet")[0]
ids = pq.read_table(objects).column("id").to_pylist()
group = zarr.open_group(objects.replace("objects.parquet", "objects.zarr"), mode="r")
assert group[ids[0]]["vertices"].shape[1] == 3
sim = glob.glob(root + "/simulate/*/")[0]
rows = duckdb.sql(f"SELECT count(*), sum(success::INT) FROM read_parquet('{sim}grasps/*/*.parquet')").fetchall()[0]
assert "graspforge" not in sys.modules
print(json.dumps({"rows": rows[0], "valid": rows[1], "objects": len(ids)}))
"""


def test_artifacts_readable_without_graspforge(ws: Workspace) -> None:
    import json

    art = simulate(ws).artifact
    proc = subprocess.run([sys.executable, "-c", READER, str(ws.root)], capture_output=True, text=True, check=True)
    out = json.loads(proc.stdout)
    assert out == {"rows": art.counts["candidates"], "valid": art.counts["valid"], "objects": 2}


def test_simulate_follows_the_candidates_it_is_given_not_the_latest(ws: Workspace, tmp_path: Path) -> None:
    given = ws.resolve("sample:latest")
    (tmp_path / "other.yaml").write_text(MANIFEST.replace("seed: 5", "seed: 6"))
    other = run_stage(ObjectsStage(), ObjectsConfig(manifest=tmp_path / "other.yaml", surface_samples=256), ws,
                      executor=LocalExecutor(1)).artifact
    newer = run_stage(SampleStage(), SampleConfig(objects=other.ref, num_points=4, depths=2, rotations=2), ws,
                      executor=LocalExecutor(1)).artifact
    assert ws.resolve("sample:latest").id == newer.id != given.id
    result = run_stage(SimulateStage(), SimulateConfig(chunk_size=CHUNK), ws, executor=LocalExecutor(1),
                       input_ids={"candidates": given.id})
    assert result.artifact.inputs == {"candidates": given.id, "objects": given.inputs["objects"]}

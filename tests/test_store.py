"""The artifact store and the stage runner, on the toy stage (real files, real processes)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import zarr
from conftest import kill_after_units, subprocess_env
from toy_stage import ToyConfig, ToyStage

from graspforge.core.errors import ArtifactNotFoundError, StageFailedError
from graspforge.orchestration.audit import audit, diff, lineage
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import RunStatus, Shard, plan_stage, run_stage, staging_status
from graspforge.store.workspace import Workspace


def run(ws: Workspace, workers: int = 1, **kw):
    force = kw.pop("force", False)
    shard = kw.pop("shard", None)
    return run_stage(ToyStage(), ToyConfig(**kw), ws, executor=LocalExecutor(workers), force=force, shard=shard)


def test_id_is_deterministic_and_ignores_non_identity_fields(workspace: Workspace) -> None:
    a = plan_stage(ToyStage(), ToyConfig(), workspace).artifact_id
    assert a == plan_stage(ToyStage(), ToyConfig(), workspace).artifact_id
    assert a == plan_stage(ToyStage(), ToyConfig(sleep_s=1.0), workspace).artifact_id
    assert a != plan_stage(ToyStage(), ToyConfig(seed=1), workspace).artifact_id
    assert a != plan_stage(ToyStage(), ToyConfig(values=51), workspace).artifact_id


def test_rerun_is_noop_and_force_recomputes_identically(workspace: Workspace) -> None:
    first = run(workspace)
    assert first.status is RunStatus.BUILT and first.units_run == 4
    assert run(workspace).status is RunStatus.UP_TO_DATE
    forced = run(workspace, force=True)
    assert forced.status is RunStatus.BUILT and forced.units_run == 4
    assert forced.artifact.manifest["content_hash"] == first.artifact.manifest["content_hash"]
    assert len(workspace.artifacts("toy")) == 1


def test_manifest_records_what_it_must(workspace: Workspace) -> None:
    m = run(workspace, seed=7).artifact.manifest
    for key in ("stage", "schema_version", "params", "inputs", "graspforge_version", "git_commit", "seed",
                "created", "host", "counts", "files", "content_hash"):
        assert key in m
    assert m["seed"] == 7 and m["params"]["seed"] == 7 and m["counts"] == {"units": 4, "values": 200}
    assert all(len(f["sha256"]) == 64 for f in m["files"].values())
    assert not any(p.startswith(".") for p in m["files"])


def test_artifact_readable_without_graspforge(workspace: Workspace) -> None:
    art = run(workspace).artifact
    table = pq.read_table(art.path / "values")
    assert table.num_rows == 200
    group = zarr.open_group(str(art.path / "data.zarr"), mode="r")
    assert sorted(group.array_keys()) == ["u000", "u001", "u002", "u003"]


def test_same_artifact_whatever_the_worker_count(tmp_path: Path) -> None:
    one = run(Workspace(tmp_path / "a"), workers=1, n_units=6).artifact
    two = run(Workspace(tmp_path / "b"), workers=2, n_units=6).artifact
    assert one.manifest["files"] == two.manifest["files"]


def test_shards_then_publish_equal_unsharded(tmp_path: Path) -> None:
    whole = run(Workspace(tmp_path / "a"), n_units=5).artifact
    ws = Workspace(tmp_path / "b")
    first = run(ws, n_units=5, shard=Shard(0, 2))
    assert first.status is RunStatus.SHARD_DONE and ws.artifacts("toy") == []
    status = staging_status(ws)
    assert status[0].missing_shards == [1] and status[0].done == 3
    second = run(ws, n_units=5, shard=Shard(1, 2))
    assert second.status is RunStatus.BUILT
    assert second.artifact.manifest["files"] == whole.manifest["files"]


def test_resolve_references(workspace: Workspace) -> None:
    a = run(workspace, seed=1).artifact
    b = run(workspace, seed=2).artifact
    assert workspace.resolve("toy:latest").id == b.id
    assert workspace.resolve(a.id[:6]).id == a.id
    assert workspace.resolve(f"toy:{a.id[:6]}").id == a.id
    with pytest.raises(ArtifactNotFoundError):
        workspace.resolve("toy:ffffffffffff")
    with pytest.raises(ArtifactNotFoundError):
        workspace.resolve("nope:latest")


def test_audit_catches_a_flipped_byte(workspace: Workspace) -> None:
    art = run(workspace).artifact
    assert audit(workspace, art).ok
    target = sorted((art.path / "data.zarr").rglob("c/*"))[0]
    data = bytearray(target.read_bytes())
    data[len(data) // 2] ^= 0x01
    target.write_bytes(bytes(data))
    report = audit(workspace, art)
    assert not report.ok
    rel = target.relative_to(art.path).as_posix()
    assert any(rel in p and "hash mismatch" in p for p in report.problems)


def test_audit_catches_edited_params_and_extra_files(workspace: Workspace) -> None:
    art = run(workspace).artifact
    (art.path / "stray.txt").write_text("x")
    import json

    m = json.loads((art.path / "manifest.json").read_text())
    m["identity_params"]["values"] = 999
    (art.path / "manifest.json").write_text(json.dumps(m))
    from graspforge.store.workspace import Artifact

    problems = audit(workspace, Artifact.load(art.path)).problems
    assert any("stray.txt" in p for p in problems)
    assert any("does not match its parameters" in p for p in problems)


def test_lineage_and_diff(workspace: Workspace) -> None:
    up = run(workspace).artifact
    down = run(workspace, upstream=f"toy:{up.id}", values=10).artifact
    tree = lineage(workspace, down)
    assert tree.artifact_id == down.id and [c.artifact_id for c in tree.inputs] == [up.id]
    rows = {(d.section, d.key) for d in diff(up, down)}
    assert ("params", "values") in rows and ("params", "upstream") in rows and ("counts", "values") in rows


def test_failed_unit_publishes_nothing_and_is_retried(workspace: Workspace, monkeypatch) -> None:
    calls = {"n": 0}
    original = ToyStage.run_unit

    def flaky(self, config, inputs, unit, seed, out):
        if unit == "u002" and calls["n"] == 0:
            calls["n"] += 1
            raise RuntimeError("disk on fire")
        return original(self, config, inputs, unit, seed, out)

    monkeypatch.setattr(ToyStage, "run_unit", flaky)
    with pytest.raises(StageFailedError, match="u002"):
        run(workspace)
    assert workspace.artifacts("toy") == []
    assert "u002" in staging_status(workspace)[0].failed
    again = run(workspace)
    assert again.status is RunStatus.BUILT and again.units_run == 1


KILL_SCRIPT = """
import sys
from conftest import *  # registers the toy stage
from toy_stage import ToyConfig, ToyStage
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.store.workspace import Workspace
run_stage(ToyStage(), ToyConfig(n_units=8, sleep_s=float(sys.argv[2])), Workspace(sys.argv[1]),
          executor=LocalExecutor(1))
"""


def test_sigkill_mid_stage_leaves_no_artifact_and_resume_redoes_no_unit(tmp_path: Path) -> None:
    ws_root = tmp_path / "ws"
    env = subprocess_env()
    env["TOY_RUN_LOG"] = str(tmp_path / "first.log")
    proc = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(ws_root), "0.4"], env=env)
    ws = Workspace(ws_root)
    kill_after_units(proc, ws, 3)
    assert ws.artifacts("toy") == [], "a killed run must not publish"
    committed = set(staging_status(ws)[0].missing)
    done_before = {f"u{i:03d}" for i in range(8)} - committed
    assert len(done_before) >= 3

    env["TOY_RUN_LOG"] = str(tmp_path / "second.log")
    subprocess.run([sys.executable, "-c", KILL_SCRIPT, str(ws_root), "0"], env=env, check=True)
    rerun_units = (tmp_path / "second.log").read_text().split()
    assert set(rerun_units) == committed and len(rerun_units) == len(committed)
    resumed = ws.resolve("toy:latest")
    clean = run(Workspace(tmp_path / "clean"), n_units=8).artifact
    assert resumed.manifest["files"] == clean.manifest["files"]


def test_id_depends_on_which_input_file_holds_which_content(tmp_path: Path) -> None:
    from graspforge.orchestration.runner import hash_input_files
    from graspforge.store.workspace import artifact_id

    a, b = tmp_path / "a.obj", tmp_path / "b.obj"
    a.write_text("mug")
    b.write_text("hammer")
    before = artifact_id("objects", 1, {}, {}, hash_input_files([a, b]))
    a.write_text("hammer")
    b.write_text("mug")
    assert artifact_id("objects", 1, {}, {}, hash_input_files([a, b])) != before
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    for f in (a, b):
        (moved / f.name).write_text(f.read_text())
    assert hash_input_files([moved / "a.obj", moved / "b.obj"]) == hash_input_files([a, b])


def test_a_unit_dir_survives_another_attempt_removing_the_shared_parent(tmp_path: Path, monkeypatch) -> None:
    """Two workers: one attempt's end removes the emptied ``.tmp/<stage>-<id>`` parent just as another
    attempt creates its directory in it; the second attempt still gets its directory."""
    from graspforge.store.workspace import Staging

    staging = Staging(tmp_path / ".staging" / "toy" / "abc")
    mkdir, raced = Path.mkdir, []

    def racing(self: Path, *args, **kwargs) -> None:
        if self.parent == staging.tmp_root and staging.tmp_root.exists() and not raced:
            raced.append(self)
            staging.tmp_root.rmdir()  # the other attempt's cleanup, between the parent's mkdir and ours
        mkdir(self, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", racing)
    with staging.unit_dir("unit-0") as tmp:
        assert tmp.is_dir() and tmp.parent == staging.tmp_root
    assert raced and not staging.tmp_root.exists()


def test_a_unit_dir_survives_the_parent_vanishing_inside_mkdir(tmp_path: Path, monkeypatch) -> None:
    """``mkdir(exist_ok=True)`` raises FileExistsError when the folder it found existing is removed by
    another attempt's cleanup before its own is_dir() check (the CI flake of 2026-12-24); the attempt
    retries instead of failing the unit."""
    from graspforge.store.workspace import Staging

    staging = Staging(tmp_path / ".staging" / "toy" / "abc")
    staging.tmp_root.mkdir(parents=True)
    mkdir, raced = Path.mkdir, []

    def racing(self: Path, *args, **kwargs) -> None:
        if self == staging.tmp_root and not raced:
            raced.append(self)
            staging.tmp_root.rmdir()  # the other attempt's cleanup, after os.mkdir saw the folder
            raise FileExistsError(17, "File exists", str(self))
        mkdir(self, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", racing)
    with staging.unit_dir("unit-0") as tmp:
        assert tmp.is_dir() and tmp.parent == staging.tmp_root
    assert raced

"""Stage ``train`` on a tiny real pipeline (objects → … → render → collide → label): the artifact, its
reader and the predictor that loads it; a killed training resumes to the same weights."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import subprocess_env, tiny_scene_pipeline
from safetensors.numpy import load_file

from graspforge.artifacts.model import CONFIG_FILE, ModelReader
from graspforge.artifacts.views import ViewsReader
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.scene.rgbd import Camera
from graspforge.stages.collide import CollideConfig, CollideStage
from graspforge.stages.label import LabelConfig, LabelStage
from graspforge.stages.render import RenderConfig, RenderStage
from graspforge.stages.train import TrainConfig, TrainStage
from graspforge.store.workspace import Workspace

MANIFEST = """
version: 1
procedural:
  seed: 3
  density: 500.0
  friction: 0.8
  test_count: 0
  categories:
    can: {count: 1, affordance: false}
    box: {count: 1, affordance: false}
    mug: {count: 1, affordance: true}
"""
TINY = {"epochs": 2, "batch_size": 2, "num_points": 512, "object_points": 256, "affordance_points": 64,
        "grasps_per_view": 2, "width": 0.25, "centres": [64, 16]}


@pytest.fixture(scope="module")
def labelled(tmp_path_factory) -> Workspace:
    ws = tiny_scene_pipeline(tmp_path_factory.mktemp("train"), MANIFEST, train_scenes=3, test_scenes=0,
                             objects_per_scene=3)
    one = LocalExecutor(1)
    render = run_stage(RenderStage(), RenderConfig(views=1, points=4000, camera=Camera(width=160, height=120)), ws,
                       executor=one).artifact
    collide = run_stage(CollideStage(), CollideConfig(), ws, executor=one).artifact
    run_stage(LabelStage(), LabelConfig(render=render.ref, collide=collide.ref), ws, executor=one)
    return ws


def test_train_writes_a_model_the_predictor_loads(labelled: Workspace) -> None:
    model = run_stage(TrainStage(), TrainConfig(**TINY), labelled, executor=LocalExecutor(1)).artifact
    reader = ModelReader(model)
    assert model.counts["train_views"] == 2 and model.counts["val_views"] == 1  # 3 scenes, split by scene
    assert model.manifest["work_items"] == 2 * 2 and model.manifest["work_item"] == "view pass"  # epochs x views
    steps, epochs = reader.steps(), reader.epochs()
    assert steps.num_rows == 2 and epochs.num_rows == 2  # one batch of the 2 training views per epoch
    seconds = reader.epoch_seconds()  # measured, apart from the results
    assert "seconds" not in epochs.column_names and seconds.column("epoch").to_pylist() == [0, 1]
    assert all(s > 0 for s in seconds.column("seconds").to_pylist())
    assert np.all(np.isfinite(steps.column("total").to_numpy()))
    assert (model.path / "metrics/loss_curve.png").read_bytes()[:4] == b"\x89PNG"
    timing = json.loads((model.path / "manifest.json").read_text())["summary"]["timing"]
    assert timing["epochs_timed"] == 2 and timing["wall_s"] > 0 and timing["cpu_s"] > 0
    views = ViewsReader(labelled.resolve("render:latest"))
    scene_id, view = views.table.column("scene_id")[0].as_py(), 0
    grasps = ModelReader(model).predictor().predict(views.cloud(scene_id, view).points,
                                                    views.cam_to_world(scene_id, view), top_k=5)
    assert 0 < len(grasps) <= 5
    weights = load_file(reader.weights_path)
    assert weights and all(np.isfinite(w).all() for w in weights.values())


def test_predict_command_reads_a_cloud_file(labelled: Workspace, tmp_path: Path) -> None:
    views = ViewsReader(labelled.resolve("render:latest"))
    scene_id = views.table.column("scene_id")[0].as_py()
    np.save(tmp_path / "cloud.npy", views.cloud(scene_id, 0).points)
    if not list(labelled.root.glob("train/*/manifest.json")):
        run_stage(TrainStage(), TrainConfig(**TINY), labelled, executor=LocalExecutor(1))
    base = [sys.executable, "-m", "graspforge", "-w", str(labelled.root), "predict", "train:latest"]
    done = subprocess.run([*base, str(tmp_path / "cloud.npy"), "--top-k", "3", "--out", str(tmp_path / "g.json")],
                          env=subprocess_env(), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    grasps = json.loads((tmp_path / "g.json").read_text())
    assert 0 < len(grasps) <= 3 and len(grasps[0]["theta"]) == 20
    (tmp_path / "bad.npy").write_bytes(b"not an array")
    (tmp_path / "bad.ply").write_text("solid cube\nendsolid cube\n")  # an ASCII STL, not a PLY
    for name in ("bad.npy", "bad.ply"):
        bad = subprocess.run([*base, str(tmp_path / name)], env=subprocess_env(), capture_output=True, text=True)
        assert bad.returncode == 3 and name in bad.stderr, bad.stderr
        assert "internal error" not in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    negative = subprocess.run([*base, str(tmp_path / "cloud.npy"), "--top-k", "-3"], env=subprocess_env(),
                              capture_output=True, text=True)
    assert negative.returncode == 2 and "--top-k" in negative.stderr and "grasps" not in negative.stdout
    heavy = subprocess.run([*base, str(tmp_path / "cloud.npy"), "--mu", "1.5"], env=subprocess_env(),
                           capture_output=True, text=True)
    assert heavy.returncode == 3 and "--mu" in heavy.stderr and len(heavy.stderr.strip().splitlines()) == 1


def test_predict_names_damaged_weights_or_config_and_exits_5(labelled: Workspace, tmp_path: Path) -> None:
    if not list(labelled.root.glob("train/*/manifest.json")):
        run_stage(TrainStage(), TrainConfig(**TINY), labelled, executor=LocalExecutor(1))
    shutil.copytree(labelled.root, tmp_path / "ws", ignore=shutil.ignore_patterns(".cache"))
    model = ModelReader(Workspace(tmp_path / "ws").resolve("train:latest"))
    np.save(tmp_path / "cloud.npy", np.random.default_rng(0).uniform(-0.1, 0.1, (500, 3)))
    command = [sys.executable, "-m", "graspforge", "-w", str(tmp_path / "ws"), "predict", "train:latest",
               str(tmp_path / "cloud.npy")]
    for damaged in (model.weights_path, model.root / CONFIG_FILE):
        intact = damaged.read_bytes()
        damaged.write_bytes(intact[:len(intact) // 2])
        done = subprocess.run(command, env=subprocess_env(), capture_output=True, text=True)
        damaged.write_bytes(intact)
        assert done.returncode == 5, done.stderr
        assert damaged.name in done.stderr and "graspforge artifacts audit" in done.stderr
        assert "internal error" not in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_a_killed_training_resumes_to_the_same_weights(labelled: Workspace, tmp_path: Path) -> None:
    params = {**TINY, "epochs": 4}
    for copy in ("a", "b"):
        shutil.copytree(labelled.root, tmp_path / copy, ignore=shutil.ignore_patterns("train", ".cache"))
    (tmp_path / "train.yaml").write_text("\n".join(f"{k}: {v}" for k, v in params.items()) + "\n")
    def cmd(copy: str) -> list[str]:
        return [sys.executable, "-m", "graspforge", "-q", "-w", str(tmp_path / copy), "train", "-c",
                str(tmp_path / "train.yaml"), "-j", "1"]

    proc = subprocess.Popen(cmd("b"), env=subprocess_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 300
    while time.time() < deadline and not list((tmp_path / "b" / ".cache" / "train").glob("*/state.json")):
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    assert not list((tmp_path / "b").glob("train/*/manifest.json")), "killed too late: the run had finished"
    for copy in ("b", "a"):  # resumed; uninterrupted (both in a fresh process: same torch thread count)
        done = subprocess.run(cmd(copy), env=subprocess_env(), capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
    interrupted = ModelReader(Workspace(tmp_path / "b").resolve("train:latest"))
    straight = ModelReader(Workspace(tmp_path / "a").resolve("train:latest"))
    assert interrupted.artifact.id == straight.artifact.id
    # equal results: the measured epoch times differ and sit under measurements/, out of the content hash
    assert interrupted.artifact.manifest["content_hash"] == straight.artifact.manifest["content_hash"]
    assert interrupted.epoch_seconds().num_rows == straight.epoch_seconds().num_rows == 4
    a, b = load_file(straight.weights_path), load_file(interrupted.weights_path)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_mlflow_without_the_package_stops_with_one_line(labelled: Workspace) -> None:
    before = sorted(p.name for p in labelled.root.glob("train/*"))
    code = ("import runpy, sys; sys.modules['mlflow'] = None; "  # None in sys.modules: `import mlflow` raises
            f"sys.argv = ['graspforge', '-w', {str(labelled.root)!r}, 'train', '--mlflow', 'file:/tmp/x', "
            "'--epochs', '1', '--seed', '9']; runpy.run_module('graspforge', run_name='__main__')")
    done = subprocess.run([sys.executable, "-c", code], env=subprocess_env(), capture_output=True, text=True)
    assert done.returncode == 3, done.stderr
    assert "mlflow is not installed" in done.stderr and "Traceback" not in done.stderr
    assert sorted(p.name for p in labelled.root.glob("train/*")) == before


def test_mlflow_logs_the_training_run(labelled: Workspace, tmp_path: Path, monkeypatch) -> None:
    mlflow = pytest.importorskip("mlflow")  # the optional extra (scripts/setup.sh installs it for the tests)
    monkeypatch.setenv("MLFLOW_ALLOW_FILE_STORE", "true")  # mlflow 3 refuses a file: store without it
    uri = f"file:{tmp_path / 'mlruns'}"
    model = run_stage(TrainStage(), TrainConfig(**TINY, seed=7, mlflow=uri), labelled,
                      executor=LocalExecutor(1)).artifact
    client = mlflow.tracking.MlflowClient(tracking_uri=uri)
    (run,) = client.search_runs([client.get_experiment_by_name("graspforge-train").experiment_id])
    assert run.data.tags["graspforge.artifact"] == f"train:{model.id}"
    assert run.data.params["epochs"] == "2" and run.data.params["seed"] == "7"
    assert [m.step for m in client.get_metric_history(run.info.run_id, "total")] == [0, 1]  # one per epoch
    assert "timing.cpu_s" in run.data.metrics

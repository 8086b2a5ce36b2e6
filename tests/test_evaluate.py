"""Stage evaluate on a tiny test scene built by the real stages: the oracle scores high and random lower
(in the sequential protocol: no higher), the artifact holds every attempt, a summary, a report with plots
and pictures; the sequential protocol's stops and re-rendered views; the oracle's diagnosis; the nightly gate."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pyarrow as pa
import pyarrow.compute  # noqa: F401  (pa.compute)
import pytest
from conftest import subprocess_env, tiny_scene_pipeline

from graspforge.artifacts.evaluation import EvaluationReader
from graspforge.artifacts.views import ViewsReader
from graspforge.core.errors import RegressionError
from graspforge.evaluation.summary import gate
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.stages.collide import CollideConfig, CollideStage
from graspforge.stages.evaluate import EvaluateConfig, EvaluateStage
from graspforge.stages.label import LabelConfig, LabelStage
from graspforge.stages.render import Camera, RenderConfig, RenderStage
from graspforge.store.workspace import Workspace

MANIFEST = """
version: 1
procedural:
  seed: 5
  density: 500.0
  friction: 0.8
  test_count: 3
  categories:
    can: {count: 1, affordance: false}
    box: {count: 1, affordance: false}
    mug: {count: 1, affordance: true}
"""


@pytest.fixture(scope="module")
def ws(tmp_path_factory) -> Workspace:
    """objects -> sample -> simulate -> scene-build (one test scene) -> collide, tiny, with the real stages."""
    ws = tiny_scene_pipeline(tmp_path_factory.mktemp("evaluate"), MANIFEST, train_scenes=0, test_scenes=1,
                             objects_per_scene=3)
    one = LocalExecutor(1)
    run_stage(CollideStage(), CollideConfig(), ws, executor=one)
    run_stage(RenderStage(), RenderConfig(views=1, points=2000, camera=Camera(width=160, height=120)), ws,
              executor=one)
    # the tiny scene's few grasp points are sparse in its 2,000-point view: a 2 cm radius gives the labels targets
    run_stage(LabelStage(), LabelConfig(radius_m=0.02), ws, executor=one)
    return ws


@pytest.fixture(scope="module")
def evaluation(ws: Workspace):
    return run_stage(EvaluateStage(), EvaluateConfig(views="render:latest", labels="label:latest", n_boot=200,
                                                     pictures=1, protocols=["parallel", "sequential"]), ws,
                     executor=LocalExecutor(1)).artifact


def test_the_oracle_scores_high_and_random_lower(evaluation) -> None:
    summary = evaluation.manifest["summary"]["variants"]
    assert set(summary) == {"oracle", "labels", "random", "seq oracle", "seq random"}
    oracle, random = summary["oracle"], summary["random"]
    # the tiny scene keeps few robust grasps: whether the mug's wrap lifts moves with the labels, and the can's
    # parallel extension, re-centred by simulate, drops once its object is loose (docs/simulate.md, "Re-centring")
    assert oracle["attempts"] >= 1 and oracle["sr"]["value"] > 0
    assert random["sr"]["value"] < oracle["sr"]["value"]
    assert oracle["sr"]["ci95"][0] <= oracle["sr"]["value"] <= oracle["sr"]["ci95"][1]
    paired = oracle["vs_random"]["sr"]  # the oracle against random, on the same scene
    assert paired["value"] == pytest.approx(oracle["sr"]["value"] - random["sr"]["value"])
    assert "vs_random" not in random and summary["seq oracle"]["vs_random"]["cr"]["value"] is not None


def test_the_artifact_holds_every_attempt_a_summary_and_a_report(evaluation) -> None:
    reader = EvaluationReader(evaluation)
    attempts = reader.attempts
    assert attempts.num_rows == sum(m["attempts"] for m in reader.summary.values())
    parallel = attempts.filter(pa.compute.equal(attempts.column("protocol"), "parallel"))
    per_object = parallel.group_by(["variant", "object_index"]).aggregate([("rank", "count")])
    assert max(per_object.column("rank_count").to_pylist()) <= 2  # two grasps per object at most (one ranking)
    assert set(attempts.column("failure_reason").to_pylist()) <= {"", "no_contact", "dropped", "slipped",
                                                                  "approach", "unstable_physics"}
    report = (evaluation.path / "report.md").read_text()
    assert "Table II layout" in report and "published" in report and "Against the random baseline" in report
    for png in ("sr_per_type.png", "score_vs_success.png"):
        assert (evaluation.path / "report" / png).stat().st_size > 1000
    assert list((evaluation.path / "report").glob("*_good0.png")) or list((evaluation.path / "report").glob(
        "*_failed0.png"))
    assert json.loads((evaluation.path / "summary.json").read_text()) == reader.summary
    # attempt slots: 3 objects x (2 per object x 3 parallel variants + 3 max failures x 2 sequential ones)
    assert evaluation.manifest["work_item"] == "attempt slot" and evaluation.manifest["work_items"] == 36
    assert 0 < attempts.num_rows <= 36


def test_random_grasps_lie_on_the_observed_points_of_their_object(ws: Workspace, evaluation) -> None:
    cloud = ViewsReader(ws.resolve("render:latest")).cloud("test_00000", 0)
    attempts = EvaluationReader(evaluation).attempts.to_pylist()
    random = [a for a in attempts if a["method"] == "random" and a["round"] == 0]  # later rounds: re-rendered
    assert random
    for a in random:
        row = np.argmin(np.linalg.norm(cloud.points - np.array(a["point"]), axis=1))
        assert np.allclose(cloud.points[row], a["point"], atol=1e-6) and cloud.labels[row] == a["instance"]


def test_a_variants_draws_do_not_depend_on_the_variants_run_before_it(ws: Workspace) -> None:
    """Random's grasps are the same whether the oracle drew from its pool first or not: each variant has a
    stream of its own."""
    from graspforge.evaluation.inputs import open_scene_run

    stage = EvaluateStage()
    config = stage.bind(EvaluateConfig(views="render:latest"), ws, {})
    inputs = {name: ws.resolve(ref) for name, ref in stage.input_refs(config).items()}
    oracle, random = (v for v in config.variants() if v.method in ("oracle", "random"))
    rows = []
    for before in ([oracle], []):
        run = open_scene_run(config, inputs, "test_00000", np.random.SeedSequence(3), ws.root)
        for variant in (*before, random):
            run.parallel(variant)
        rows.append([(r["object_index"], r["grasp_type"], *r["wrist_pos"]) for r in run.rows
                     if r["method"] == "random"])
    assert rows[0] and rows[0] == rows[1]


def test_the_gate_passes_on_an_equal_reference_and_fails_on_a_better_one(ws: Workspace, evaluation) -> None:
    now = evaluation.manifest["summary"]["variants"]
    assert gate(now, now, 2.0) == []
    better = json.loads(json.dumps(now))
    better["oracle"]["sr"]["value"] = min(1.0, now["oracle"]["sr"]["value"] + 0.03)
    better["oracle"]["sr"]["ci95"] = [better["oracle"]["sr"]["value"]] * 2
    assert now["oracle"]["sr"]["value"] < 1.0 or better["oracle"]["sr"]["value"] == 1.0
    better["random"]["cr"]["value"] = now["random"]["cr"]["value"] + 0.025
    better["random"]["cr"]["ci95"] = None
    failed = gate(now, better, 2.0)
    assert any(line.startswith("random CR") for line in failed)
    assert gate(now, better, 3.0) == [line for line in failed if "interval" in line]
    stage = EvaluateStage()
    config = EvaluateConfig(views="render:latest", n_boot=200, pictures=1, compare=evaluation.ref)
    stage.verdict(config, evaluation.manifest, ws)  # equal: passes
    worse = json.loads(json.dumps(evaluation.manifest))
    worse["summary"]["variants"]["random"]["cr"]["value"] -= 0.05
    with pytest.raises(RegressionError, match="random CR"):
        stage.verdict(config, worse, ws)


def test_cli_exits_non_zero_when_the_reference_is_better(ws: Workspace, evaluation) -> None:
    """The same evaluation compared with itself passes (exit 0)."""
    cmd = [sys.executable, "-m", "graspforge", "--workspace", str(ws.root), "evaluate", "--views", "render:latest",
           "--labels", "label:latest", "--n-boot", "200", "--pictures", "1", "--protocols", "parallel",
           "--protocols", "sequential", "--compare", evaluation.ref]
    done = subprocess.run(cmd, env=subprocess_env(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "up to date" in done.stdout and "Table II layout" in done.stdout and "Table IV layout" in done.stdout


def test_each_object_gets_its_two_best_grasps_by_the_object_its_point_lies_on() -> None:
    from types import SimpleNamespace

    from graspforge.evaluation.methods import best_per_object

    def g(score: float) -> SimpleNamespace:
        return SimpleNamespace(score=score, type_index=1, point=np.zeros(3), wrist_pos=np.zeros(3),
                               wrist_quat=np.array([1.0, 0.0, 0.0, 0.0]))

    grasps = [g(0.9), g(0.8), g(0.7), g(0.95), g(0.6), g(0.99)]
    owner = np.array([0, 0, 0, 1, 1, -1])  # the last lies on the table
    chosen = best_per_object(grasps, owner, 2, execute_theta=False)
    assert [(c.object_index, c.score) for c in chosen] == [(0, 0.9), (0, 0.8), (1, 0.95), (1, 0.6)]


def test_the_sequential_oracle_clears_what_it_can(evaluation) -> None:
    """Sequential protocol: round by round the oracle tries its robust labels until one lifts, each round
    seeing the scene without the objects already lifted; its attempts lift no less often than random's."""
    summary = evaluation.manifest["summary"]["variants"]
    oracle, random = summary["seq oracle"], summary["seq random"]
    attempts = EvaluationReader(evaluation).attempts.to_pylist()
    seq = [a for a in attempts if a["variant"] == "seq oracle"]
    assert seq and oracle["protocol"] == "sequential"
    # on one tiny scene of three objects a random grasp may clear as much as the oracle (its three tries per
    # round, against the oracle's robust labels); per attempt the labels lift at least as often. That the
    # oracle clears more is the benchmarks' figure over many scenes (BENCHMARKS.md "evaluate")
    assert oracle["sr"]["value"] >= random["sr"]["value"] and oracle["sr"]["value"] > 0
    assert oracle["cr"]["ci95"][0] <= oracle["cr"]["value"] <= oracle["cr"]["ci95"][1]
    lifted = [a["object_index"] for a in seq if a["success"]]
    assert len(lifted) == len(set(lifted))  # a lifted object is gone from later rounds
    assert [a["round"] for a in seq if a["success"]] == list(range(len(lifted)))
    assert sum(oracle["stops"].values()) == 1 and "seq oracle" in (evaluation.path / "report.md").read_text()


def test_three_consecutive_failures_stop_a_sequential_scene(evaluation) -> None:
    for label, m in evaluation.manifest["summary"]["variants"].items():
        if m["protocol"] != "sequential":
            continue
        runs = [a["success"] for a in EvaluationReader(evaluation).attempts.to_pylist() if a["variant"] == label]
        failed_run = 0
        for i, success in enumerate(runs):
            failed_run = 0 if success else failed_run + 1
            assert failed_run < 3 or i == len(runs) - 1  # nothing is tried after the third failure in a row
        assert (m["stops"]["failures"] == 1) == (failed_run == 3)


def test_a_lifted_object_is_absent_from_the_re_rendered_view(ws: Workspace, evaluation) -> None:
    """The sequential protocol's re-rendered view of the scene without one object: none of its points are
    left, the other objects keep theirs, the table shows where the object stood; re-rendering again
    gives the same cloud."""
    from graspforge.evaluation.inputs import open_scene_run

    stage, config = EvaluateStage(), EvaluateConfig(views="render:latest")
    config = stage.bind(config, ws, {})
    inputs = {name: ws.resolve(ref) for name, ref in stage.input_refs(config).items()}
    run = open_scene_run(config, inputs, "test_00000", np.random.SeedSequence(0), ws.root)
    whole = run.observation((0, 1, 2))
    gone = int(np.bincount(whole.object_of(np.arange(len(whole.points))) + 1)[1:].argmax())  # the most visible
    rest = tuple(k for k in range(3) if k != gone)
    seen = run.observation(rest)
    owner = seen.object_of(np.arange(len(seen.points)))
    assert gone not in owner and len(seen.points) == len(whole.points)
    for k in rest:
        assert (owner == k).sum() > 0.5 * (whole.object_of(np.arange(len(whole.points))) == k).sum()
    assert (seen.labels == 1).sum() > (whole.labels == 1).sum()  # the table where the object stood
    again = open_scene_run(config, inputs, "test_00000", np.random.SeedSequence(0), ws.root).observation(rest)
    assert np.array_equal(again.points, seen.points) and np.array_equal(again.normals, seen.normals)


def test_the_oracle_diagnosis_re_runs_a_grasp_on_its_object_alone(ws: Workspace) -> None:
    """A robust grasp of the tiny scene lifts its object alone too (a failure of it in the scene would be
    the neighbours'); moved 15 cm back along its approach it touches nothing in any re-run."""
    from graspforge.core.transforms import quat_to_matrix
    from graspforge.evaluation.inputs import open_scene_run
    from graspforge.evaluation.methods import oracle_grasps

    stage = EvaluateStage()
    config = stage.bind(EvaluateConfig(views="render:latest"), ws, {})
    inputs = {name: ws.resolve(ref) for name, ref in stage.input_refs(config).items()}
    run = open_scene_run(config, inputs, "test_00000", np.random.SeedSequence(0), ws.root)
    everything = tuple(range(len(run.scene.objects)))
    robust = [c for k in everything for c in oracle_grasps(run.source.grasps, run.scene, k)]
    assert robust
    held = [c for c in robust if run.diagnose(c, everything, run.hand.grasp_types[c.type_index].name) == "neighbours"]
    assert held  # at least one of the scene's robust grasps lifts its object alone
    choice = held[0]
    grasp_type = run.hand.grasp_types[choice.type_index].name
    back = dataclasses.replace(choice, wrist_pos=choice.wrist_pos - 0.15 * quat_to_matrix(choice.wrist_quat)[:, 0])
    assert run.diagnose(back, everything, grasp_type) == "table"


def test_the_labels_method_decodes_the_label_targets_and_executes_them(ws: Workspace, evaluation) -> None:
    """The labels method's grasps are the label artifact's targets of the view, decoded through the model's
    decoder: each grasp's point is a positive (point, type) of the labels, its wrist the target's depth
    and quaternion applied at that point; and they were executed like any method's."""
    import torch

    from graspforge.artifacts.labels import LabelsReader
    from graspforge.hand import load_hand
    from graspforge.model.losses import GraspGeometry

    labels = LabelsReader(ws.resolve("label:latest")).view("test_00000", 0)
    cloud = ViewsReader(ws.resolve("render:latest")).cloud("test_00000", 0)
    rows = [a for a in EvaluationReader(evaluation).attempts.to_pylist() if a["variant"] == "labels"]
    assert rows and len(labels.target_point)
    geometry = GraspGeometry(load_hand("hit_dlr2"))
    targets = {(int(p), int(t)): k for k, (p, t) in enumerate(zip(labels.target_point, labels.target_type))}
    for a in rows:
        row = int(np.argmin(np.linalg.norm(cloud.points - np.array(a["point"]), axis=1)))
        k = targets[(row, a["type_index"])]
        wrist = geometry.wrist_pos(torch.tensor(cloud.points[row][None]), torch.tensor(labels.depth_m[k:k + 1]),
                                   torch.tensor(labels.quat[k:k + 1]), torch.tensor([a["type_index"]]))[0]
        assert np.allclose(wrist.numpy(), a["wrist_pos"], atol=1e-5)
        assert a["failure_reason"] in ("", "no_contact", "dropped", "slipped", "approach", "unstable_physics")
    assert evaluation.manifest["summary"]["variants"]["labels"]["attempts"] == len(rows)


def test_a_bad_compare_reference_fails_before_anything_runs(ws: Workspace, evaluation) -> None:
    """``--compare`` resolves first: a reference that does not exist is one line and exit 6, and no new
    evaluation is made (different parameters, so it would not be up to date)."""
    before = len(ws.artifacts("evaluate"))
    cmd = [sys.executable, "-m", "graspforge", "--workspace", str(ws.root), "evaluate", "--views", "render:latest",
           "--n-boot", "100", "--compare", "evaluate:0badc0de"]
    done = subprocess.run(cmd, env=subprocess_env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 6, done.stderr
    assert len((done.stdout + done.stderr).strip().splitlines()) == 1 and "0badc0de" in done.stderr
    assert len(ws.artifacts("evaluate")) == before and not list((ws.root / ".staging").glob("evaluate/*"))

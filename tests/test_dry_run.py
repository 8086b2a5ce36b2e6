"""Dry-run core-hours: the workspace's measured rates, else the rates shipped with the project."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys
from pathlib import Path

from conftest import REPO, subprocess_env

from graspforge.orchestration.executors import make_executor
from graspforge.orchestration.pipeline import (
    describe_rates,
    load_pipeline,
    plan_pipeline,
    reference_rate,
    reference_rates,
    run_pipeline,
    shipped_rates,
)
from graspforge.stages import STAGES, get_stage
from graspforge.store.workspace import Workspace


def test_every_stage_has_a_shipped_reference_rate() -> None:
    assert set(reference_rates()) == set(STAGES) - {"toy"}
    for rate in shipped_rates():
        assert rate.seconds_per_item > 0 and rate.item == get_stage(rate.stage).work_item  # the item work_items counts
        assert rate.machine and rate.command
        assert re.fullmatch(r"\d{4}-\d\d-\d\d", rate.date) and re.fullmatch(r"[0-9a-f]{7,40}", rate.commit)


def test_a_fresh_workspace_plans_the_paper_with_the_reference_rates(tmp_path: Path) -> None:
    plans = plan_pipeline(load_pipeline(REPO / "pipelines" / "paper.yaml"), Workspace(tmp_path / "ws"))
    estimated = [p for p in plans if p.work_items is not None]
    assert {p.step.stage for p in estimated} >= {"objects", "sample", "simulate", "scene-build", "render", "collide",
                                                 "label"}
    assert all(p.rate_source == "reference" and p.seconds_per_item > 0 for p in estimated)
    simulate = next(p for p in plans if p.step.stage == "simulate")
    assert simulate.seconds_per_item == reference_rates()["simulate"].seconds_per_item
    lines = describe_rates(plans)
    shipped = reference_rates()["simulate"]
    assert any(line.startswith(f"rate of simulate: shipped reference {1 / shipped.seconds_per_item:,.3g} "
                               "candidates/s/core (") and f"commit {shipped.commit}" in line for line in lines)
    assert not any("measured in this workspace" in line for line in lines)


def test_a_measured_run_replaces_the_reference(tmp_path: Path) -> None:
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text("name: t\nsteps:\n  - {stage: toy, name: first, params: {n_units: 2, sleep_s: 0.01}}\n")
    ws = Workspace(tmp_path / "ws")
    assert plan_pipeline(load_pipeline(pipeline), ws)[0].rate_source is None  # no run, no reference for a toy
    run_pipeline(load_pipeline(pipeline), ws, make_executor("local", workers=1))
    plan = plan_pipeline(load_pipeline(pipeline), ws, forced={"first"})[0]
    assert plan.rate_source == "workspace" and plan.seconds_per_item > 0
    assert describe_rates([plan]) == ["rates measured in this workspace: first"]
    manifest = next(ws.root.glob("toy/*/manifest.json"))  # a run that counted another item is no measure
    manifest.write_text(json.dumps({**json.loads(manifest.read_text()), "work_item": "object"}))
    assert plan_pipeline(load_pipeline(pipeline), ws, forced={"first"})[0].rate_source is None


SMALL = """
version: 1
procedural:
  seed: 5
  density: 500.0
  friction: 0.8
  test_count: 2
  categories:
    can: {count: 2, affordance: false}
    mug: {count: 2, affordance: true}
"""


def small_pipeline(tmp_path: Path, *, epochs: int = 2, methods: str = "[oracle, labels, random, model]") -> Path:
    """A whole pipeline, objects to evaluate, at toy sizes (only ever planned here)."""
    (tmp_path / "objects.yaml").write_text(SMALL)
    pipeline = tmp_path / f"small-{epochs}-{len(methods)}.yaml"
    pipeline.write_text(f"""name: small
steps:
  - {{stage: objects, params: {{manifest: objects.yaml}}}}
  - {{stage: sample, inputs: {{objects: objects}}, params: {{num_points: 4, depths: 1, rotations: 2}}}}
  - {{stage: simulate, inputs: {{candidates: sample}}}}
  - {{stage: scene-build, inputs: {{objects: objects}},
     params: {{train_scenes: 6, test_scenes: 2, objects_per_scene: 2}}}}
  - {{stage: render, inputs: {{scenes: scene-build}}, params: {{views: 2, points: 1000}}}}
  - {{stage: collide, inputs: {{scenes: scene-build, grasps: simulate}}}}
  - {{stage: label, inputs: {{render: render, collide: collide}}}}
  - {{stage: train, inputs: {{labels: label}}, params: {{epochs: {epochs}, val_fraction: 0.2}}}}
  - {{stage: evaluate, inputs: {{grasps: collide, views: render, labels: label, model: train}},
     params: {{methods: {methods}, mu: [0.0, 0.5], optimise: [false, true]}}}}
""")
    return pipeline


def test_a_fresh_dry_run_prints_core_hours_for_every_step(tmp_path: Path) -> None:
    env = {**subprocess_env(), "COLUMNS": "200"}
    out = subprocess.run([sys.executable, "-m", "graspforge", "--workspace", str(tmp_path / "ws"), "run",
                          str(small_pipeline(tmp_path)), "--dry-run"], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    rows = {line.split()[0]: line for line in out.stdout.splitlines() if line.split()[:1] and line.split()[0] in
            ("objects", "sample", "simulate", "scene-build", "render", "collide", "label", "train", "evaluate")}
    assert len(rows) == 9
    for step, line in rows.items():
        assert re.search(r"~?[0-9.e+-]+ @ [0-9.,e+-]+/s\s+reference$", line.rstrip()), line
    # train: 2 epochs x (6 train scenes x 2 views, less 20 % validation) view passes; evaluate: its 2 test scenes
    # x 2 objects x 2 per object x (oracle, labels, random, model at 2 mu x with/without optimisation)
    assert re.search(r"~1 +~20 ", rows["train"]), rows["train"]
    assert re.search(r"~2 +~56 ", rows["evaluate"]), rows["evaluate"]
    assert "rate of train: shipped reference" in out.stderr and "view passes/s/core" in out.stderr
    assert "rate of evaluate: shipped reference" in out.stderr and "attempt slots/s/core" in out.stderr


def test_train_grows_with_epochs_and_evaluate_with_methods(tmp_path: Path) -> None:
    def plans(**kw) -> dict[str, int]:
        planned = plan_pipeline(load_pipeline(small_pipeline(tmp_path, **kw)), Workspace(tmp_path / "ws"))
        return {p.step.stage: p.work_items for p in planned}

    base, longer, fewer = plans(), plans(epochs=6), plans(methods="[oracle, random]")
    assert longer["train"] == 3 * base["train"] > 0
    assert longer["evaluate"] == base["evaluate"]
    assert fewer["evaluate"] == base["evaluate"] * 2 // 7 and fewer["train"] == base["train"]


def test_a_step_takes_the_reference_rate_of_its_network_size() -> None:
    paper, mini = (next(s for s in load_pipeline(REPO / "pipelines" / f"{name}.yaml").steps if s.stage == "train")
                   for name in ("paper", "cpu-mini"))
    assert reference_rate("train", paper.config).params["num_points"] == 40000
    assert reference_rate("train", mini.config).params["num_points"] == 8192
    other = dataclasses.replace(paper.config, width=0.75)  # no rate of its own: the stage's first
    assert reference_rate("train", other) == reference_rates()["train"]
    assert reference_rates()["train"].seconds_per_item < reference_rate("train", paper.config).seconds_per_item

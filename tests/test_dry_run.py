"""Dry-run core-hours: the workspace's measured rates, else the rates shipped with the project."""

from __future__ import annotations

import re
from pathlib import Path

from conftest import REPO

from graspforge.orchestration.executors import make_executor
from graspforge.orchestration.pipeline import (
    describe_rates,
    load_pipeline,
    plan_pipeline,
    reference_rates,
    run_pipeline,
)
from graspforge.stages import STAGES
from graspforge.store.workspace import Workspace


def test_every_stage_has_a_shipped_reference_rate() -> None:
    rates = reference_rates()
    assert set(rates) == set(STAGES) - {"toy"}
    for rate in rates.values():
        assert rate.seconds_per_item > 0 and rate.item and rate.machine and rate.command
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
    assert any(line.startswith("rate of simulate: shipped reference 51.8 candidates/s/core (") and "commit 9f5b1b5"
               in line for line in lines)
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

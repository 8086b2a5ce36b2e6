"""The CLI: typer's runner for the artifact commands and pipelines, plus real subprocess calls."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from conftest import subprocess_env
from toy_stage import ToyConfig, ToyStage
from typer.testing import CliRunner

import graspforge.cli  # noqa: F401  (registers the commands)
from graspforge import __version__
from graspforge.cli.app import app
from graspforge.core.errors import EXIT_INTEGRITY, EXIT_INVALID_INPUT, EXIT_NOT_FOUND
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.store.workspace import Workspace

runner = CliRunner()


def cli(ws: Path, *args: str):
    """Invoke the CLI in-process the way ``main()`` does (user errors -> one line + exit code)."""
    from graspforge.core.errors import GraspforgeError

    result = runner.invoke(app, ["--workspace", str(ws), *args])
    if isinstance(result.exception, GraspforgeError):
        result.exit_code = result.exception.exit_code
    return result


@pytest.fixture
def toy_ws(tmp_path: Path) -> Path:
    ws = tmp_path / "ws"
    for seed in (1, 2):
        run_stage(ToyStage(), ToyConfig(seed=seed), Workspace(ws), executor=LocalExecutor(1))
    return ws


def test_version() -> None:
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and __version__ in result.output


def test_artifacts_list_show_lineage_diff_audit(toy_ws: Path) -> None:
    listed = cli(toy_ws, "artifacts", "list")
    assert listed.exit_code == 0 and listed.output.count("toy") == 2
    show = cli(toy_ws, "artifacts", "show", "toy:latest")
    assert show.exit_code == 0 and "parameters" in show.output and "seed" in show.output
    assert cli(toy_ws, "artifacts", "lineage", "toy:latest").exit_code == 0
    ws = Workspace(toy_ws)
    a, b = ws.artifacts("toy")
    diff = cli(toy_ws, "artifacts", "diff", a.id, b.id)
    assert diff.exit_code == 0 and "seed" in diff.output
    assert cli(toy_ws, "artifacts", "audit", "toy:latest").exit_code == 0


def test_audit_exit_code_on_corruption(toy_ws: Path) -> None:
    art = Workspace(toy_ws).resolve("toy:latest")
    victim = next(art.path.rglob("*.parquet"))
    data = bytearray(victim.read_bytes())
    data[10] ^= 0xFF
    victim.write_bytes(bytes(data))
    result = cli(toy_ws, "artifacts", "audit", "toy:latest")
    assert result.exit_code == EXIT_INTEGRITY
    assert victim.name in result.output


def test_unknown_reference_exit_code(toy_ws: Path) -> None:
    assert cli(toy_ws, "artifacts", "show", "toy:0000dead").exit_code == EXIT_NOT_FOUND


def test_run_pipeline_skips_up_to_date_steps(tmp_path: Path) -> None:
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text(
        "name: t\nsteps:\n"
        "  - {stage: toy, name: first, params: {n_units: 3}}\n"
        "  - {stage: toy, name: second, inputs: {upstream: first}, params: {n_units: 2, values: 5}}\n"
    )
    ws = tmp_path / "ws"
    first = cli(ws, "run", str(pipeline))
    assert first.exit_code == 0, first.output
    assert first.output.count("built") == 2
    again = cli(ws, "run", str(pipeline))
    assert again.output.count("up to date") == 2
    forced = cli(ws, "run", str(pipeline), "--force", "second")
    assert "first: toy" in forced.output and forced.output.count("built") == 1
    dry = cli(ws, "run", str(pipeline), "--dry-run")
    assert dry.exit_code == 0 and "up to date" in dry.output
    until = cli(tmp_path / "ws2", "run", str(pipeline), "--until", "first")
    assert until.output.count("built") == 1


@pytest.mark.parametrize("body, needle", [
    ("steps: [{stage: nope}]", "unknown stage"),
    ("steps: [{stage: toy, params: {bogus: 1}}]", "unknown key 'bogus'"),
    ("steps: [{stage: toy, inputs: {upstream: later}}]", "not an earlier step"),
    ("steps: [{stage: toy\n", "malformed YAML"),
    ("steps: [{stage: toy, colour: red}]", "bad.yaml: steps[0]: unknown key 'colour'"),
    ("steps: [{name: first}]", "bad.yaml: steps[0]: missing required key 'stage'"),
    ("steps: [{stage: toy, inputs: [a]}]", "bad.yaml: steps[0].inputs: expected a mapping, got list"),
    ("steps: []", "bad.yaml: steps: expected a non-empty list"),
    ("- stage: toy", "bad.yaml: expected a mapping, got list"),
])
def test_bad_pipeline_files(tmp_path: Path, body: str, needle: str) -> None:
    pipeline = tmp_path / "bad.yaml"
    pipeline.write_text(body)
    result = cli(tmp_path / "ws", "run", str(pipeline))
    assert result.exit_code == EXIT_INVALID_INPUT
    assert needle in str(result.exception) and "\n" not in str(result.exception)
    assert not (tmp_path / "ws").exists()


def test_bad_stage_config_file_names_the_file_and_key(tmp_path: Path) -> None:
    config = tmp_path / "toy.yaml"
    config.write_text("n_units: many\n")
    result = cli(tmp_path / "ws", "toy", "--config", str(config))
    assert result.exit_code == EXIT_INVALID_INPUT
    assert str(result.exception) == f"{config}: n_units: expected an integer, got 'many'"
    config.write_text("n_units: 2\nvalues: 3\n")
    assert cli(tmp_path / "ws", "toy", "--config", str(config), "--n-units", "1").exit_code == 0
    (artifact,) = Workspace(tmp_path / "ws").artifacts("toy")
    assert artifact.params["n_units"] == 1 and artifact.params["values"] == 3  # options override the file


def test_exponent_numbers_read_as_floats_from_options_and_files(tmp_path: Path) -> None:
    """PyYAML (YAML 1.1) reads ``1e-3`` as a string; graspforge's loader reads it as the YAML 1.2 float it is,
    in ``--set`` values, typed config fields and free-form mappings alike."""
    from graspforge.core.config import load_yaml_as
    from graspforge.core.yamlio import parse_yaml
    from graspforge.sim.protocol import Protocol

    assert cli(tmp_path / "ws", "toy", "--set", "sleep_s=1e-3").exit_code == 0
    (artifact,) = Workspace(tmp_path / "ws").artifacts("toy")
    assert artifact.params["sleep_s"] == 0.001
    file = tmp_path / "protocol.yaml"
    file.write_text("physics: {tolerance: 1e-6}\nsuccess: {settle_max_rotation_deg: .3e+2}\n")
    protocol = load_yaml_as(Protocol, file)
    assert protocol.physics.tolerance == 1e-6 and protocol.success.settle_max_rotation_deg == 30.0
    assert parse_yaml("{a: 2E5, b: [-1e3], c: 1e}", "x") == {"a": 2e5, "b": [-1000.0], "c": "1e"}  # untyped too
    config = tmp_path / "toy.yaml"
    config.write_text("sleep_s: 1e\n")  # not a number: still refused, in one line
    result = cli(tmp_path / "ws", "toy", "--config", str(config))
    assert result.exit_code == EXIT_INVALID_INPUT
    assert str(result.exception) == f"{config}: sleep_s: expected a number, got '1e'"


def test_real_subprocess_errors_are_one_line(tmp_path: Path) -> None:
    exe = [sys.executable, "-m", "graspforge"]
    ok = subprocess.run([*exe, "--version"], capture_output=True, text=True, env=subprocess_env())
    assert ok.returncode == 0 and __version__ in ok.stdout
    bad = subprocess.run([*exe, "--workspace", str(tmp_path), "artifacts", "show", "objects:latest"],
                         capture_output=True, text=True, env=subprocess_env())
    assert bad.returncode == EXIT_NOT_FOUND
    assert "Traceback" not in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    usage = subprocess.run([*exe, "artifacts", "show"], capture_output=True, text=True, env=subprocess_env())
    assert usage.returncode == 2


def test_artifacts_commit_publishes_a_run_whose_last_shard_died(tmp_path: Path) -> None:
    from graspforge.orchestration.runner import Shard, UnitTask, plan_stage, run_unit_task, write_plan

    ws = Workspace(tmp_path / "ws")
    config = ToyConfig(n_units=3)
    plan = plan_stage(ToyStage(), config, ws)
    staging = ws.staging("toy", plan.artifact_id)
    staging.path.mkdir(parents=True)
    write_plan(staging, plan, Shard(0, 1))
    for unit in plan.units:  # every unit committed, then the shard "died" before publishing
        assert run_unit_task(UnitTask(ToyStage(), plan.config, plan.inputs, staging.path, unit, 0)).ok
    status = cli(ws.root, "status")
    assert f"toy:{plan.artifact_id}" in status.output and "3/3" in status.output
    committed = cli(ws.root, "artifacts", "commit", f"toy:{plan.artifact_id[:8]}")
    assert committed.exit_code == 0, committed.output
    clean = run_stage(ToyStage(), config, Workspace(tmp_path / "clean"), executor=LocalExecutor(1)).artifact
    assert ws.resolve("toy:latest").manifest["content_hash"] == clean.manifest["content_hash"]
    assert "no unpublished runs" in cli(ws.root, "status").output


def test_a_registered_stage_gets_its_command_with_no_cli_code(tmp_path: Path) -> None:
    """``toy`` is only a registry line (conftest) and a config dataclass: its command is generated."""
    help_ = cli(tmp_path, "toy", "--help")
    assert help_.exit_code == 0
    for flag in ("--n-units", "--values", "--seed", "--config", "--set", "--force", "--executor", "--workers",
                 "--scheduler", "--shard"):
        assert flag in help_.output
    assert "completion" not in help_.output  # the root app's settings, not a sub-app's defaults
    built = cli(tmp_path, "toy", "--n-units", "3", "--set", "values=7")
    assert built.exit_code == 0, built.output
    (artifact,) = Workspace(tmp_path).artifacts("toy")
    assert artifact.params["n_units"] == 3 and artifact.params["values"] == 7 and artifact.counts["values"] == 21
    assert "up to date" in cli(tmp_path, "toy", "--n-units", "3", "--set", "values=7").output


def test_stage_options_show_the_dataclass_defaults() -> None:
    import dataclasses

    from graspforge.cli.stages import stage_click_command
    from graspforge.stages.sample import SampleConfig
    from graspforge.stages.simulate import SimulateConfig

    for name, config in (("sample", SampleConfig()), ("simulate", SimulateConfig())):
        options = {p.name: p for p in stage_click_command(name).params}
        for f in dataclasses.fields(config):
            value = getattr(config, f.name)
            if dataclasses.is_dataclass(value):
                assert f.name not in options  # nested: --set only
                continue
            option = options[f.name]
            assert option.default is None and option.help == f.metadata["help"]
            shown = ", ".join(value) if isinstance(value, list) else ("" if value in (None, "") else str(value))
            assert (option.show_default or "") == shown, (name, f.name)
    sample = {p.name: p for p in stage_click_command("sample").params}
    assert sample["num_points"].opts == ["--num-points", "-p"] and sample["num_points"].show_default == "512"
    assert "shard" in sample and "shard" not in {p.name for p in stage_click_command("objects").params}

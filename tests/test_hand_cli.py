"""``graspforge hand`` commands."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
from conftest import subprocess_env
from typer.testing import CliRunner

import graspforge.cli  # noqa: F401  (registers the command modules)
from graspforge.cli.app import app
from graspforge.core.errors import EXIT_INVALID_INPUT

runner = CliRunner()


def test_info() -> None:
    result = runner.invoke(app, ["hand", "info"])
    assert result.exit_code == 0, result.output
    assert "thumb_ABD" in result.output and "15 actuated DoF" in result.output and "medium_wrap" in result.output


def test_mjcf_export_loads(tmp_path: Path) -> None:
    out = tmp_path / "hand.xml"
    result = runner.invoke(app, ["hand", "mjcf", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert mujoco.MjModel.from_xml_path(str(out)).nu == 15


def test_show_writes_png(tmp_path: Path) -> None:
    out = tmp_path / "wrap.png"
    result = runner.invoke(app, ["hand", "show", "--type", "medium_wrap", "--out", str(out), "--size", "120"])
    assert result.exit_code == 0, result.output
    data = out.read_bytes()
    assert data.startswith(b"\x89PNG") and len(data) > 2000


def test_unknown_type_exits_3(tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "graspforge", "hand", "show", "--type", "nope", "--out", str(tmp_path / "x.png")]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=subprocess_env(), timeout=120)
    assert proc.returncode == EXIT_INVALID_INPUT, proc.stderr
    assert "unknown grasp type" in proc.stdout + proc.stderr

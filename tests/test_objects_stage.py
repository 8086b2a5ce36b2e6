"""The ``objects`` stage through the CLI: the default library, bad input, show, audit."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from conftest import REPO, subprocess_env
from test_cli import cli

from graspforge.core.errors import EXIT_INVALID_INPUT, EXIT_NOT_FOUND
from graspforge.store.workspace import Workspace

TINY = """
version: 1
objects:
  - {id: cube, mesh: cube.stl, density: 400.0, friction: 0.7, category: box, split: train,
     affordance: {center: [0.0, 0.0, 0.03], extents: [0.02, 0.02, 0.02]}}
procedural:
  seed: 3
  density: 500.0
  friction: 0.8
  test_count: 1
  categories:
    mug: {count: 2, affordance: true}
    ball: {count: 1, affordance: false}
"""


@pytest.fixture
def tiny_manifest(tmp_path: Path) -> Path:
    import trimesh

    trimesh.creation.box(extents=(0.06, 0.06, 0.06)).export(tmp_path / "cube.stl")
    path = tmp_path / "objects.yaml"
    path.write_text(TINY)
    return path


def test_default_library_builds_and_audits(tmp_path: Path) -> None:
    ws = tmp_path / "ws"
    result = cli(ws, "objects", "--manifest", str(REPO / "objects_manifest.yaml"))
    assert result.exit_code == 0, result.output
    art = Workspace(ws).resolve("objects:latest")
    counts = art.counts
    assert (counts["objects"], counts["affordance"], counts["unknown"], counts["test"]) == (179, 103, 76, 18)
    assert counts["categories"] >= 15
    table = pq.read_table(art.path / "objects.parquet")
    assert table.num_rows == 179 and min(table.column("mass_kg").to_pylist()) > 0
    assert cli(ws, "artifacts", "audit", "objects:latest").exit_code == 0
    again = cli(ws, "objects", "--manifest", str(REPO / "objects_manifest.yaml"))
    assert "up to date" in again.output


def test_tiny_manifest_show_and_lineage(tmp_path: Path, tiny_manifest: Path) -> None:
    ws = tmp_path / "ws"
    assert cli(ws, "objects", "--manifest", str(tiny_manifest), "--surface-samples", "256").exit_code == 0
    art = Workspace(ws).resolve("objects:latest")
    assert art.counts["objects"] == 4 and art.counts["test"] == 1
    out = tmp_path / "cube.png"
    shown = cli(ws, "objects", "show", "cube", "--out", str(out))
    assert shown.exit_code == 0 and out.stat().st_size > 1000
    assert cli(ws, "objects", "show", "nope", "--out", str(out)).exit_code == EXIT_NOT_FOUND


def test_changed_mesh_changes_the_id(tmp_path: Path, tiny_manifest: Path) -> None:
    import trimesh

    ws = tmp_path / "ws"
    cli(ws, "objects", "--manifest", str(tiny_manifest))
    first = Workspace(ws).resolve("objects:latest").id
    trimesh.creation.box(extents=(0.07, 0.06, 0.06)).export(tiny_manifest.parent / "cube.stl")
    cli(ws, "objects", "--manifest", str(tiny_manifest))
    assert Workspace(ws).resolve("objects:latest").id != first


@pytest.mark.parametrize("edit, needle", [
    (lambda t: t.replace("cube.stl", "missing.stl"), "missing.stl"),
    (lambda t: t.replace("category: box", "category: box, colour: red"), "unknown key 'colour'"),
    (lambda t: t.replace("density: 400.0", "density: -1.0"), "density"),
    (lambda t: t.replace("center: [0.0, 0.0, 0.03]", "center: [1.0, 1.0, 1.0]"), "affordance"),
    (lambda t: t.replace("version: 1", "version: [1"), "YAML"),
    (lambda t: t.replace("mug: {count: 2", "ball: {count: 2"), "ball"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path: Path, tiny_manifest: Path, edit, needle) -> None:
    tiny_manifest.write_text(edit(tiny_manifest.read_text()))
    ws = tmp_path / "ws"
    result = cli(ws, "objects", "--manifest", str(tiny_manifest))
    assert result.exit_code == EXIT_INVALID_INPUT
    message = str(result.exception)
    assert needle in message and "\n" not in message
    assert not ws.exists() or not any(ws.rglob("*.parquet"))
    assert Workspace(ws).artifacts() == []


def test_bad_input_real_subprocess(tmp_path: Path, tiny_manifest: Path) -> None:
    tiny_manifest.write_text(tiny_manifest.read_text().replace("cube.stl", "missing.stl"))
    proc = subprocess.run([sys.executable, "-m", "graspforge", "-w", str(tmp_path / "ws"), "objects",
                           "--manifest", str(tiny_manifest)], capture_output=True, text=True, env=subprocess_env())
    assert proc.returncode == EXIT_INVALID_INPUT
    assert "missing.stl" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "ws").exists()

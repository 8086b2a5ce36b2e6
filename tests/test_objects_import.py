"""Imported third-party meshes (assets/imported/): repaired within the bound, refused with a reason, --skip-invalid."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import manifold3d
import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh
from conftest import REPO, subprocess_env

from graspforge.artifacts.objects import ObjectsReader
from graspforge.core.errors import EXIT_INVALID_INPUT, InvalidInputError
from graspforge.objectlib.build import validate_entry
from graspforge.objectlib.manifest import load_manifest
from graspforge.objectlib.repair import make_solid
from graspforge.objectlib.types import RepairTolerance
from graspforge.store.workspace import Workspace

TOL = RepairTolerance()
IMPORTED = REPO / "assets" / "imported_manifest.yaml"
ENTRIES = {e.id: e for e in load_manifest(IMPORTED).entries}
REPAIRED = {  # id -> (method, defects)
    "mug_rim_hole": ("filled", "16 open edges"),
    "can_no_cap": ("filled", "80 open edges"),
    "brick_crack": ("remeshed", "6 open edges"),
    "bottle_messy": ("cleaned", "10 open edges, 57 non-manifold edges, 17 duplicate faces, 12 zero-area faces, "
                                "inconsistent winding"),
    "jar_two_shells": ("united", "2 shells"),
    "blocks_shared_edge": ("remeshed", "1 non-manifold edge"),
    "tin_no_lid": ("filled", "64 open edges"),
    "mug_open_rim": ("remeshed", "96 open edges, 2 shells"),
    "brick_open_side": ("filled", "8 open edges"),
}


@pytest.mark.parametrize("object_id", sorted(REPAIRED))
def test_imported_mesh_is_repaired_within_the_bound(object_id: str) -> None:
    entry = ENTRIES[object_id]
    repair = validate_entry(entry, TOL)
    assert (repair.method, repair.defects) == REPAIRED[object_id]
    size = float(np.max(trimesh.load(entry.mesh_path, force="mesh").extents)) * entry.scale
    assert repair.max_deviation_m <= TOL.bound_m(size)
    assert "(0 open edges)" not in repair.defects


def test_repaired_solids_keep_their_volume() -> None:
    from graspforge.objectlib.build import load_mesh_file

    can, _ = load_mesh_file(ENTRIES["can_no_cap"], TOL, None)
    assert can.is_watertight and can.volume == pytest.approx(np.pi * 0.033**2 * 0.115, rel=0.02)  # the cap is closed
    jar, _ = load_mesh_file(ENTRIES["jar_two_shells"], TOL, None)
    body, lid = np.pi * 0.04**2 * 0.1, np.pi * 0.043**2 * 0.022
    assert jar.body_count == 1
    assert jar.volume == pytest.approx(body + lid - np.pi * 0.04**2 * 0.004, rel=0.01)  # overlap counted once


def _refusal(object_id: str) -> str:
    with pytest.raises(InvalidInputError) as info:
        validate_entry(ENTRIES[object_id], TOL)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{ENTRIES[object_id].mesh_path}: object '{object_id}': ")
    return message


def test_a_plane_is_refused_as_no_solid() -> None:
    message = _refusal("coaster_plane")
    assert message.endswith("all 4 vertices lie in one plane (thickness 0 mm): a surface, not a solid")


def test_a_garbage_file_is_refused_as_unreadable() -> None:
    message = _refusal("garbage")
    assert "cannot read mesh file: not a text OBJ file (byte 0x" in message and "charset" not in message


def test_deviation_above_the_bound_is_refused() -> None:
    match = r"moves the surface by up to \d+\.\d\d mm, more than the 0\.05 mm allowed"
    with pytest.raises(InvalidInputError, match=match):
        validate_entry(ENTRIES["brick_crack"], RepairTolerance(absolute_m=5e-5, fraction=0.0))


def test_repair_is_deterministic() -> None:
    loaded = trimesh.load(ENTRIES["blocks_shared_edge"].mesh_path, force="mesh", process=False)
    mesh = trimesh.Trimesh(loaded.vertices, loaded.faces, process=True)
    (a, ra), (b, rb) = make_solid(mesh.copy(), 0.002), make_solid(mesh.copy(), 0.002)
    assert ra == rb and ra.method == "remeshed"
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)


def test_watertight_mesh_is_kept_byte_identical() -> None:
    duck = trimesh.load(REPO / "assets" / "meshes" / "duck.ply", force="mesh", process=False)
    mesh = trimesh.Trimesh(duck.vertices, duck.faces, process=True)
    solid, repair = make_solid(mesh, 0.002)
    assert (repair.method, repair.defects, repair.max_deviation_m) == ("none", "", 0.0)
    assert solid.vertices.tobytes() == mesh.vertices.tobytes() and solid.faces.tobytes() == mesh.faces.tobytes()


SMALL = ["can_no_cap", "bottle_messy", "jar_two_shells", "coaster_plane", "garbage"]


@pytest.fixture
def small_manifest(tmp_path: Path) -> Path:
    """The imported manifest cut to three repairable objects (fast to decompose) and the two refused ones."""
    text = IMPORTED.read_text()
    head, *blocks = text.split("\n  - id: ")
    kept = [b for b in blocks if b.split()[0] in SMALL]
    (tmp_path / "imported").mkdir()
    for object_id in SMALL:
        shutil.copy(ENTRIES[object_id].mesh_path, tmp_path / "imported" / ENTRIES[object_id].mesh_path.name)
    path = tmp_path / "imported.yaml"
    path.write_text("\n  - id: ".join([head, *kept]))
    return path


def _objects(ws: Path, manifest: Path, *flags: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "graspforge", "-w", str(ws), "objects", "--manifest", str(manifest),
                           "--surface-samples", "64", "-j", "1", *flags], capture_output=True, text=True,
                          env=subprocess_env(), timeout=600)


def test_strict_build_stops_at_the_first_refused_object(tmp_path: Path, small_manifest: Path) -> None:
    proc = _objects(tmp_path / "ws", small_manifest)
    assert proc.returncode == EXIT_INVALID_INPUT, proc.stderr
    assert "coaster_plane.obj: object 'coaster_plane': all 4 vertices lie in one plane" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "ws").exists() or Workspace(tmp_path / "ws").artifacts() == []


def test_skip_invalid_builds_the_rest_and_lists_the_refused(tmp_path: Path, small_manifest: Path) -> None:
    ws = tmp_path / "ws"
    proc = _objects(ws, small_manifest, "--skip-invalid")
    assert proc.returncode == 0, proc.stderr
    assert "2 of 5 objects refused and left out" in proc.stderr and "WARNING" in proc.stderr
    reader = ObjectsReader(Workspace(ws).resolve("objects:latest"))
    assert reader.ids == ["bottle_messy", "can_no_cap", "jar_two_shells"]
    refused = reader.refused.to_pylist()
    assert [r["id"] for r in refused] == ["coaster_plane", "garbage"]
    assert "a surface, not a solid" in refused[0]["reason"] and "cannot read mesh file" in refused[1]["reason"]
    rows = {r["id"]: r for r in pq.read_table(reader.root / "objects.parquet").to_pylist()}
    assert rows["can_no_cap"]["repair_method"] == "filled"
    assert 0 <= rows["can_no_cap"]["repair_max_deviation_m"] <= TOL.bound_m(0.115)
    assert reader.object("jar_two_shells").repair.method == "united"
    assert reader.artifact.counts["refused"] == 2
    repaired = reader.artifact.manifest["summary"]["repaired"]
    assert repaired["can_no_cap"] == {"method": "filled",
                                      "max_deviation_mm": round(1000 * rows["can_no_cap"]["repair_max_deviation_m"], 3)}


def test_an_open_sheet_is_refused_as_enclosing_nothing() -> None:
    x, y = np.meshgrid(np.linspace(0, 0.1, 11), np.linspace(0, 0.1, 11))
    vertices = np.stack([x.ravel(), y.ravel(), 1e-4 * np.sin(60 * x.ravel()) * np.cos(40 * y.ravel())], axis=1)
    faces = [[a, a + 1, a + 12] for i in range(10) for a in [i * 11 + j for j in range(10)]]
    faces += [[a, a + 12, a + 11] for i in range(10) for a in [i * 11 + j for j in range(10)]]
    sheet = trimesh.Trimesh(vertices, faces, process=True)
    with pytest.raises(ValueError, match=r"encloses no volume \(40 open edges; .*\): an open sheet, not a solid"):
        make_solid(sheet, 0.002)


def test_skip_invalid_with_nothing_buildable_is_an_error(tmp_path: Path, small_manifest: Path) -> None:
    from graspforge.orchestration.runner import run_stage
    from graspforge.stages.objects import ObjectsConfig, ObjectsStage

    text = small_manifest.read_text()
    head, *blocks = text.split("\n  - id: ")
    refused_only = [b for b in blocks if b.split()[0] in ("coaster_plane", "garbage")]
    small_manifest.write_text("\n  - id: ".join([head, *refused_only]))
    with pytest.raises(InvalidInputError, match=r"none of the 2 objects can be built \(first: .*coaster_plane"):
        run_stage(ObjectsStage(), ObjectsConfig(manifest=small_manifest, skip_invalid=True), Workspace(tmp_path / "ws"))
    assert Workspace(tmp_path / "ws").artifacts() == []


def test_repaired_mesh_is_cached_by_content(tmp_path: Path, monkeypatch) -> None:
    from graspforge.objectlib import build

    first = build.load_mesh_file(ENTRIES["blocks_shared_edge"], TOL, tmp_path)
    assert len(list(tmp_path.glob("repair-*.npz"))) == 1
    monkeypatch.setattr(build, "make_solid", lambda *a: pytest.fail("repaired again despite the cache"))
    second = build.load_mesh_file(ENTRIES["blocks_shared_edge"], TOL, tmp_path)
    assert second[1] == first[1]
    assert second[0].vertices.tobytes() == first[0].vertices.tobytes()
    assert second[0].faces.tobytes() == first[0].faces.tobytes()
    with pytest.raises(pytest.fail.Exception):  # another tolerance is another key
        build.load_mesh_file(ENTRIES["blocks_shared_edge"], RepairTolerance(0.003, 0.02), tmp_path)


def test_a_scan_sized_mesh_is_decomposed_from_a_decimated_copy(monkeypatch) -> None:
    """CoACD gets at most COACD_MAX_FACES faces (a 327k-face sphere took over 13 minutes whole); the parts still
    cover the solid, and a mesh under the cap reaches CoACD as it is."""
    import coacd

    from graspforge.objectlib import build

    seen: list[int] = []
    run = coacd.run_coacd

    def spy(mesh, **params):
        seen.append(len(mesh.indices))
        return run(mesh, **params)

    monkeypatch.setattr(coacd, "run_coacd", spy)

    def volume(parts: list[np.ndarray]) -> float:
        return sum(trimesh.convex.convex_hull(p).volume for p in parts)

    fine = trimesh.creation.icosphere(subdivisions=5, radius=0.04)  # 20,480 faces
    coarse = trimesh.creation.icosphere(subdivisions=3, radius=0.04)  # 1,280: under the cap, decomposed whole
    from_fine, from_coarse = build.convex_decomposition(fine, None), build.convex_decomposition(coarse, None)
    assert len(fine.faces) > build.COACD_MAX_FACES >= seen[0] and seen[1] == len(coarse.faces)
    # the parts' 64-vertex hulls hold ~86 % of a ball either way: the decimated copy loses nothing of it
    assert volume(from_fine) == pytest.approx(volume(from_coarse), rel=0.02)


def test_size_refusal_suggests_millimetres_and_off_files_import(tmp_path: Path) -> None:
    from dataclasses import replace

    box = trimesh.creation.box((60.0, 40.0, 100.0))  # a box in millimetres, read as metres
    box.export(tmp_path / "box_mm.stl")
    trimesh.creation.box((0.06, 0.04, 0.1)).export(tmp_path / "box.off")
    entry = ENTRIES["can_no_cap"]
    with pytest.raises(InvalidInputError, match=r"100000\.0 mm is outside 5 mm - 1 m \(after scale 1\); "
                                                 r"a file in millimetres\? set scale: 0\.001$"):
        validate_entry(replace(entry, mesh_path=tmp_path / "box_mm.stl", scale=1.0), TOL)
    assert validate_entry(replace(entry, mesh_path=tmp_path / "box_mm.stl", scale=0.001), TOL).method == "none"
    assert validate_entry(replace(entry, mesh_path=tmp_path / "box.off", scale=1.0), TOL).method == "none"


def test_gltf_with_separate_buffers_imports_and_its_buffers_are_hashed(tmp_path: Path) -> None:
    files = trimesh.creation.box((0.06, 0.04, 0.1)).export(file_type="gltf")  # model.gltf + two .bin buffers
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    text = ("version: 1\nobjects:\n  - {id: box_gltf, mesh: model.gltf, category: box, split: train, "
            "friction: 0.5, density: 500}\n")
    manifest_path = tmp_path / "objects_manifest.yaml"
    manifest_path.write_text(text)
    manifest = load_manifest(manifest_path)
    entry = manifest.entries[0]
    buffers = sorted(tmp_path / n for n in files if n.endswith(".bin"))
    assert sorted(entry.mesh_buffers) == buffers and len(buffers) == 2
    assert set(manifest.input_files()) == {manifest_path, tmp_path / "model.gltf", *buffers}
    assert validate_entry(entry, TOL).method == "none"

    buffers[0].unlink()  # a buffer the .gltf names is missing: refused in one line when the manifest loads
    with pytest.raises(InvalidInputError, match=r"^.*objects\[0\] \(id 'box_gltf'\): mesh 'model.gltf' keeps its "
                                                r"geometry in 'gltf_buffer_\d.bin', which is not found$"):
        load_manifest(manifest_path)
    (tmp_path / "model.gltf").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))  # not JSON
    with pytest.raises(InvalidInputError, match=r"mesh 'model.gltf' is not a glTF JSON file \("):
        load_manifest(manifest_path)


def _mesh(solid: manifold3d.Manifold) -> trimesh.Trimesh:
    out = solid.to_mesh()
    return trimesh.Trimesh(np.asarray(out.vert_properties, dtype=np.float64)[:, :3], out.tri_verts, process=True)


def _without(mesh: trimesh.Trimesh, drop: np.ndarray) -> trimesh.Trimesh:
    return trimesh.Trimesh(mesh.vertices, mesh.faces[~drop], process=True)


def _lidless_can() -> tuple[trimesh.Trimesh, float]:
    """An 85 x 50 mm can without its lid (64 open edges) and the closed can's volume, m^3."""
    can = _mesh(manifold3d.Manifold.cylinder(0.05, 0.0425, 0.0425, 64))
    return _without(can, (can.face_normals[:, 2] > 1 - 1e-9) & (can.triangles_center[:, 2] > 0.049)), can.volume


def _open_mug() -> tuple[trimesh.Trimesh, float]:
    """A 120 mm mug with 2 mm walls and a handle whose rim is missing (the wall open between its inner and outer
    side: two loops, 96 open edges) and the volume of the mug with its rim, m^3."""
    cylinder = manifold3d.Manifold.cylinder
    ring = cylinder(0.012, 0.035, 0.035, 32, center=True) - cylinder(0.014, 0.027, 0.027, 32, center=True)
    handle = ring.rotate((90.0, 0.0, 0.0)).translate((0.045, 0.0, 0.06)) - cylinder(0.12, 0.039, 0.039, 48)
    mug = _mesh(cylinder(0.12, 0.04, 0.04, 48) - cylinder(0.12, 0.038, 0.038, 48).translate((0, 0, 0.002)) + handle)
    return _without(mug, (mug.face_normals[:, 2] > 1 - 1e-9) & (mug.triangles_center[:, 2] > 0.1199)), mug.volume


def _brick_missing_face() -> tuple[trimesh.Trimesh, float]:
    """A 64 x 32 mm toy brick with eight studs, its -y side (subdivided: 8 open edges) missing, and its volume."""
    studs = [manifold3d.Manifold.cylinder(0.0034, 0.0048, 0.0048, 16).translate((0.008 + 0.016 * i, 0.008 + 0.016 * j,
                                                                                 0.0192))
             for i in range(4) for j in range(2)]
    body = manifold3d.Manifold.cube((0.064, 0.032, 0.0192))
    brick = _mesh(manifold3d.Manifold.batch_boolean([body, *studs], manifold3d.OpType.Add)).subdivide()
    return _without(brick, brick.face_normals[:, 1] < -1 + 1e-9), brick.volume


@pytest.mark.parametrize("shape, method", [(_lidless_can, "filled"), (_open_mug, "remeshed"),
                                           (_brick_missing_face, "filled")])
def test_an_open_mesh_with_a_solid_reading_is_closed_within_the_bound(shape, method: str) -> None:
    mesh, volume = shape()
    bound = TOL.bound_m(float(np.max(mesh.extents)))
    solid, repair = make_solid(mesh, bound)
    assert repair.method == method and "open edges" in repair.defects
    assert repair.max_deviation_m <= (bound if method == "remeshed" else 1e-9)
    assert solid.is_watertight and solid.body_count == 1
    assert solid.volume == pytest.approx(volume, rel=0.1)  # the hole is closed: no thickened shell, no filled cavity


def test_a_sheet_without_a_solid_reading_is_refused_in_one_line(tmp_path: Path) -> None:
    from dataclasses import replace

    x, y = np.meshgrid(np.linspace(0, 0.1, 21), np.linspace(0, 0.1, 21))
    vertices = np.stack([x.ravel(), y.ravel(), 0.01 * np.sin(2 * np.pi * x.ravel() / 0.05)], axis=1)
    corners = [i * 21 + j for i in range(20) for j in range(20)]
    faces = [[a, a + 1, a + 22] for a in corners] + [[a, a + 22, a + 21] for a in corners]
    trimesh.Trimesh(vertices, faces).export(tmp_path / "corrugated.stl")  # closed by a fan: pockets wound both ways
    entry = replace(ENTRIES["can_no_cap"], mesh_path=tmp_path / "corrugated.stl", scale=1.0)
    with pytest.raises(InvalidInputError) as info:
        validate_entry(entry, TOL)
    assert str(info.value) == (f"{tmp_path / 'corrugated.stl'}: object 'can_no_cap': closing its open edges (80 open "
                               "edges) leaves regions wound inside out (generalized winding number below -1/2): "
                               "no clear solid")

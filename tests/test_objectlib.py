"""The default object library: counts, geometry, determinism, storage and rendering."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh
import zarr

from graspforge.artifacts import SchemaVersionError
from graspforge.artifacts.objects import ARRAYS, OBJECTS_TABLE, ObjectsReader
from graspforge.objectlib.build import build_object, validate_entry
from graspforge.objectlib.manifest import load_manifest
from graspforge.objectlib.store import finalize_zarr_root, object_row, write_object_group, write_objects_table
from graspforge.objectlib.types import RepairTolerance
from graspforge.store.workspace import Artifact

TOL = RepairTolerance()  # the objects stage default

REPO = Path(__file__).resolve().parents[1]
MANIFEST = REPO / "objects_manifest.yaml"


@pytest.fixture(scope="module")
def manifest():
    return load_manifest(MANIFEST)


@pytest.fixture(scope="module")
def library(manifest, tmp_path_factory):
    """Every default object built once (surface_samples=512) and written as an artifact."""
    root = tmp_path_factory.mktemp("objects")
    cache = tmp_path_factory.mktemp("coacd")
    records = []
    for entry in manifest.entries:
        validate_entry(entry, TOL)
        records.append(build_object(entry, surface_samples=512, seed=0, cache_dir=cache, tolerance=TOL))
    for r in records:
        write_object_group(root / "objects.zarr", r)
    finalize_zarr_root(root / "objects.zarr")
    write_objects_table(root / "objects.parquet", [object_row(r) for r in records])
    return root, records


def test_default_manifest_counts(manifest):
    entries = manifest.entries
    assert len(entries) == 179
    assert sum(e.has_affordance for e in entries) == 103
    assert sum(not e.has_affordance for e in entries) == 76
    assert sum(e.split == "test" for e in entries) == 18
    assert len({e.category for e in entries}) >= 15
    assert len({e.id for e in entries}) == 179
    assert {e.source.split(":")[0] for e in entries} == {"file", "procedural"}
    assert manifest.input_files()[0] == MANIFEST
    assert {p.suffix for p in manifest.input_files()[1:]} == {".obj", ".stl", ".ply"}


def test_every_default_object_is_a_sane_solid(library):
    _, records = library
    for r in records:
        mesh = trimesh.Trimesh(r.vertices, r.faces)  # process=True: merged vertices must stay watertight
        assert mesh.is_watertight, r.id
        assert r.mass > 0 and r.volume > 0, r.id
        assert 0.02 <= r.bbox_extents.max() <= 0.25, (r.id, r.bbox_extents)
        assert len(r.faces) <= 5000, r.id
        parts = r.parts
        assert 1 <= len(parts) <= 32 and max(len(p) for p in parts) <= 64, r.id
        assert np.allclose(r.com, 0.0, atol=1e-6), r.id
        assert np.allclose(np.linalg.norm(r.surface_normals, axis=1), 1.0, atol=1e-4), r.id
        assert np.all(np.linalg.eigvalsh(_tensor(r.inertia)) > 0), r.id
        if r.has_affordance:
            assert r.affordance.contains(r.surface_points, margin=0.001).any(), r.id


def _tensor(i: np.ndarray) -> np.ndarray:
    return np.array([[i[0], i[3], i[4]], [i[3], i[1], i[5]], [i[4], i[5], i[2]]])


def test_procedural_parts_are_an_exact_decomposition(library):
    """The union of a procedural object's convex parts has the mesh's volume."""
    import manifold3d

    _, records = library
    for r in [r for r in records if r.source.startswith("procedural:")][::17]:
        hulls = [trimesh.convex.convex_hull(p) for p in r.parts]
        ms = [manifold3d.Manifold(manifold3d.Mesh(np.asarray(h.vertices, np.float32), np.asarray(h.faces, np.uint32)))
              for h in hulls]
        union = manifold3d.Manifold.batch_boolean(ms, manifold3d.OpType.Add)
        assert union.volume() == pytest.approx(r.volume, rel=1e-4), r.id


def test_mass_properties_of_a_box(tmp_path):
    from graspforge.objectlib.manifest import load_manifest as load

    trimesh.creation.box((0.1, 0.04, 0.02)).export(tmp_path / "b.stl")
    (tmp_path / "m.yaml").write_text(
        "objects:\n  - {id: b, mesh: b.stl, category: box, split: train, friction: 0.5, mass: 0.2}\n"
    )
    r = build_object(load(tmp_path / "m.yaml").entries[0], surface_samples=64, seed=0, cache_dir=tmp_path / "c",
                     tolerance=TOL)
    assert r.mass == pytest.approx(0.2)
    assert r.density == pytest.approx(0.2 / 8e-5)
    assert r.inertia[:3] == pytest.approx(
        0.2 / 12 * np.array([0.04**2 + 0.02**2, 0.1**2 + 0.02**2, 0.1**2 + 0.04**2]), rel=1e-6)
    assert r.inertia[3:] == pytest.approx(0.0, abs=1e-12)


def _tree_digest(path: Path) -> dict[str, str]:
    return {str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(path.rglob("*")) if p.is_file()}


def test_determinism_same_seed_same_vertices_and_bytes(manifest, tmp_path):
    picks = [e for e in manifest.entries if e.id in ("mug_003", "drill_005", "toy_002", "clamp_004")]
    for entry in picks:
        a = build_object(entry, surface_samples=256, seed=3, cache_dir=None, tolerance=TOL)
        b = build_object(entry, surface_samples=256, seed=3, cache_dir=None, tolerance=TOL)
        for name in ARRAYS:
            assert np.array_equal(getattr(a, name), getattr(b, name)), (entry.id, name)
        write_object_group(tmp_path / "a", a)
        write_object_group(tmp_path / "b", b)
        assert _tree_digest(tmp_path / "a" / entry.id) == _tree_digest(tmp_path / "b" / entry.id)
    other = load_manifest(MANIFEST).entries
    assert [e.id for e in other] == [e.id for e in manifest.entries]
    assert [e.split for e in other] == [e.split for e in manifest.entries]


def test_different_seed_changes_shapes(tmp_path):
    text = MANIFEST.read_text().replace("  seed: 0\n", "  seed: 1\n")
    (tmp_path / "assets").symlink_to(REPO / "assets")
    (tmp_path / "objects_manifest.yaml").write_text(text)
    e1 = next(e for e in load_manifest(tmp_path / "objects_manifest.yaml").entries if e.id == "mug_000")
    e0 = next(e for e in load_manifest(MANIFEST).entries if e.id == "mug_000")
    a = build_object(e0, surface_samples=16, seed=0, cache_dir=None, tolerance=TOL)
    b = build_object(e1, surface_samples=16, seed=0, cache_dir=None, tolerance=TOL)
    assert a.vertices.shape != b.vertices.shape or not np.array_equal(a.vertices, b.vertices)


def test_library_reader_round_trip(library):
    root, records = library
    lib = ObjectsReader(Artifact(root, {"stage": "objects", "id": "test", "schema_version": 2,
                                         "tables": {"objects": 2, "objects_refused": 1}}))
    assert lib.ids == [r.id for r in records]
    assert len(lib.split("test")) == 18 and len(lib.split("train")) == 161
    assert lib.table.schema.remove_metadata().equals(OBJECTS_TABLE.remove_metadata())
    for r in records[::40] + [records[0]]:
        got = lib.object(r.id)
        for name in ARRAYS:
            assert np.array_equal(getattr(got, name), getattr(r, name)), (r.id, name)
        assert got.mass == r.mass and got.has_affordance == r.has_affordance
        if r.has_affordance:
            assert np.allclose(got.affordance.center, r.affordance.center)


def test_reader_refuses_other_schema_versions(library):
    root, _ = library
    manifest = {"stage": "objects", "id": "0123456789abcdef", "schema_version": 2,
                "tables": {"objects": 1, "objects_refused": 1}}
    with pytest.raises(SchemaVersionError, match=r"objects:0123456789ab.*table objects schema version 1.*reads 2"):
        ObjectsReader(Artifact(root, manifest))
    with pytest.raises(SchemaVersionError, match="schema version 1, this graspforge reads 2"):
        ObjectsReader(Artifact(root, {**manifest, "schema_version": 1}))


def test_artifact_readable_with_zarr_and_pyarrow_only(library):
    root, records = library
    table = pq.read_table(root / "objects.parquet").to_pylist()
    assert len(table) == 179 and sum(row["has_affordance"] for row in table) == 103
    group = zarr.open_group(str(root / "objects.zarr"), mode="r")
    row = table[5]
    v = group[row["id"]]["vertices"][...]
    f = group[row["id"]]["faces"][...]
    offsets = group[row["id"]]["part_offsets"][...]
    assert v.dtype == np.float32 and f.dtype == np.int32 and offsets.dtype == np.int64
    assert v.shape == (row["n_vertices"], 3) and f.shape == (row["n_faces"], 3)
    assert len(offsets) == row["n_parts"] + 1 and offsets[-1] == group[row["id"]]["part_vertices"].shape[0]
    digest = hashlib.sha256(v.astype("<f4").tobytes() + f.astype("<i4").tobytes()).hexdigest()
    assert digest == row["mesh_sha256"]


def test_render_object_png(library, tmp_path):
    from graspforge.objectlib.show import render_object_png

    _, records = library
    mug = next(r for r in records if r.id == "mug_000")
    out = render_object_png(mug, tmp_path / "mug.png", size=(160, 120))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

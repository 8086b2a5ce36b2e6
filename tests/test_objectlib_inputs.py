"""Manifest and mesh validation: every bad input gives one InvalidInputError line naming file and object."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from graspforge.core.errors import InvalidInputError
from graspforge.objectlib.build import build_object, validate_entry
from graspforge.objectlib.manifest import load_manifest
from graspforge.objectlib.types import RepairTolerance

TOL = RepairTolerance()  # the objects stage default

GOOD = {"id": "thing", "mesh": "m.stl", "category": "box", "split": "train", "friction": 0.5, "density": 500.0}


def _yaml(obj: dict) -> str:
    return "objects:\n  - {" + ", ".join(f"{k}: {v}" for k, v in obj.items()) + "}\n"


def _write(tmp_path: Path, text: str, mesh: trimesh.Trimesh | None = None, name: str = "m.stl") -> Path:
    (mesh if mesh is not None else trimesh.creation.box((0.05, 0.04, 0.03))).export(tmp_path / name)
    path = tmp_path / "objects_manifest.yaml"
    path.write_text(text)
    return path


def _error(fn, *args) -> str:
    with pytest.raises(InvalidInputError) as info:
        fn(*args)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"colour": "red"}, "unknown key 'colour'"),
        ({"density": -1.0}, "'density' must be positive"),
        ({"density": 0}, "'density' must be positive"),
        ({"friction": 0}, "'friction' must be positive"),
        ({"friction": "high"}, ".friction: expected a number, got 'high'"),
        ({"scale": -2}, "'scale' must be positive"),
        ({"split": "val"}, "'split' must be one of train, test"),
        ({"mass": 0.3}, "exactly one of 'density'"),
        ({"mesh": "missing.stl"}, "mesh file 'missing.stl' not found"),
        ({"mesh": "m.txt"}, "must be one of .obj"),
        ({"affordance": "{center: [0, 0], extents: [0.01, 0.01, 0.01]}"},
         ".affordance.center: expected 3 values, got 2"),
        ({"affordance": "{center: [0, 0, 0], extents: [0.01, 0.01, 0.01], size: 1}"}, "unknown key 'size'"),
    ],
)
def test_bad_object_entries(tmp_path, change, expected):
    path = _write(tmp_path, _yaml({**GOOD, **change}))
    msg = _error(load_manifest, path)
    assert msg.startswith(f"{path}: objects[0] (id 'thing')") and expected in msg


def test_missing_key_negative_mass_and_duplicates(tmp_path):
    obj = {k: v for k, v in GOOD.items() if k != "category"}
    assert "missing required key 'category'" in _error(load_manifest, _write(tmp_path, _yaml(obj)))
    obj = {k: v for k, v in GOOD.items() if k != "density"} | {"mass": -0.1}
    assert "'mass' must be positive" in _error(load_manifest, _write(tmp_path, _yaml(obj)))
    text = _yaml(GOOD) + "  - {" + ", ".join(f"{k}: {v}" for k, v in GOOD.items()) + "}\n"
    assert "objects[1]: duplicate id 'thing' (also objects[0])" in _error(load_manifest, _write(tmp_path, text))


def test_duplicate_id_between_file_and_procedural(tmp_path):
    text = _yaml({**GOOD, "id": "mug_000"}) + (
        "procedural: {seed: 0, density: 500, friction: 0.5, test_count: 0, categories: {mug: {count: 2}}}\n"
    )
    assert "duplicate id 'mug_000'" in _error(load_manifest, _write(tmp_path, text))


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("objects: [\n  - {id: a\n", "malformed YAML"),
        ("objects: []\ncolour: 1\n", "unknown key 'colour'"),
        ("- 1\n- 2\n", "expected a mapping"),
        ("objects: {}\n", "objects: expected a list"),
        ("version: 2\nobjects: []\n", "unsupported manifest version"),
        ("objects: []\n", "no objects"),
        (
            "procedural: {seed: 0, density: 500, friction: 0.5, test_count: 0, "
            "categories: {mug: {count: 2, size: 3}}}\n",
            "procedural.categories.mug: unknown key 'size'",
        ),
        (
            "procedural: {seed: 0, density: 500, friction: 0.5, test_count: 0, categories: {spoon: {count: 2}}}\n",
            "unknown generator 'spoon'",
        ),
        (
            "procedural: {seed: 0, density: 500, friction: 0.5, test_count: 0, "
            "categories: {cup: {count: 2, affordance: true}}}\n",
            "has no grasped part",
        ),
        ("procedural: {seed: 0, density: 0, friction: 0.5, test_count: 0, categories: {cup: {count: 2}}}\n",
         "'density' must be positive"),
        ("procedural: {seed: 0, density: 5, friction: 0.5, test_count: 9, categories: {cup: {count: 2}}}\n", "exceeds"),
        ("procedural: {seed: 0, density: 5, friction: 0.5, categories: {cup: {count: 2}}}\n",
         "missing required key 'test_count'"),
        ("procedural: {seed: 0.5, density: 5, friction: 0.5, test_count: 0, categories: {cup: {count: 2}}}\n",
         "procedural.seed: expected an integer, got 0.5"),
    ],
)
def test_bad_manifest_structure(tmp_path, text, expected):
    path = _write(tmp_path, text)
    msg = _error(load_manifest, path)
    assert msg.startswith(f"{path}: ") and expected in msg


def test_unreadable_manifest(tmp_path):
    assert "cannot read (No such file" in _error(load_manifest, tmp_path / "nope.yaml")


def _entry(tmp_path: Path, mesh_bytes: bytes | None = None, mesh: trimesh.Trimesh | None = None, name: str = "m.stl",
           **change):
    """The one entry of a manifest whose mesh file ``name`` holds ``mesh_bytes`` or ``mesh`` (default: a box)."""
    text = _yaml({**GOOD, "mesh": name, **change})
    if mesh_bytes is None:
        return load_manifest(_write(tmp_path, text, mesh, name)).entries[0]
    (tmp_path / name).write_bytes(mesh_bytes)
    (tmp_path / "objects_manifest.yaml").write_text(text)
    return load_manifest(tmp_path / "objects_manifest.yaml").entries[0]


def _mesh_error(entry, tolerance: RepairTolerance = TOL) -> str:
    msg = _error(validate_entry, entry, tolerance)
    assert msg.startswith(f"{entry.mesh_path}: object 'thing': ")
    return msg


@pytest.mark.parametrize("suffix", ["obj", "stl", "ply", "glb"])
def test_garbage_mesh_file_is_one_clear_line(tmp_path, suffix):
    garbage = np.random.default_rng(0).integers(0, 256, 2048, dtype=np.uint8).tobytes()
    msg = _mesh_error(_entry(tmp_path, mesh_bytes=garbage, name=f"bad.{suffix}"))
    assert "cannot read mesh file: " in msg
    assert "charset" not in msg and "module" not in msg.lower()


def test_unreadable_and_empty_mesh_files(tmp_path):
    msg = _mesh_error(_entry(tmp_path, mesh_bytes=b"\x00\xff" * 7, name="bad.glb"))
    assert "cannot read mesh file" in msg
    assert "empty mesh" in _mesh_error(_entry(tmp_path, mesh_bytes=b"# nothing here\n", name="empty.obj"))


def test_nan_vertices(tmp_path):
    obj = "v 0 0 0\nv nan 0 0\nv 0 0.05 0\nv 0 0 0.05\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n"
    assert "non-finite" in _mesh_error(_entry(tmp_path, mesh_bytes=obj.encode(), name="nan.obj"))


def test_flat_mesh_is_not_a_solid(tmp_path):
    flat = trimesh.Trimesh([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0.01, 0.01, 0]],
                           [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]], process=False)
    assert "all 4 vertices lie in one plane" in _mesh_error(_entry(tmp_path, mesh=flat, name="flat.ply"))


def test_too_small_and_too_big(tmp_path):
    assert "outside 5 mm - 1 m" in _mesh_error(_entry(tmp_path, scale=0.01))
    assert "outside 5 mm - 1 m" in _mesh_error(_entry(tmp_path, scale=100))


def test_open_tube_is_closed_by_its_fans_exactly(tmp_path):
    tube = trimesh.creation.cylinder(radius=0.02, height=0.08, sections=16)
    keep = np.abs(tube.face_normals[:, 2]) < 0.5  # drop both caps: two 16-gon holes
    open_tube = trimesh.Trimesh(tube.vertices, tube.faces[keep])
    strict = RepairTolerance(absolute_m=1e-5, fraction=0.0)
    repair = validate_entry(_entry(tmp_path, mesh=open_tube, name="tube.stl"), strict)
    assert (repair.method, repair.defects) == ("filled", "32 open edges")
    assert repair.max_deviation_m <= 1e-9  # the caps are the fans: the input's surface is kept


def test_small_hole_is_filled_exactly(tmp_path):
    cube = trimesh.creation.box((0.05, 0.05, 0.05))
    holed = trimesh.Trimesh(cube.vertices, cube.faces[1:])  # one missing triangle
    entry = _entry(tmp_path, mesh=holed, name="holed.obj")
    repair = validate_entry(entry, TOL)
    assert (repair.method, repair.defects) == ("cleaned", "3 open edges")
    assert repair.max_deviation_m < 1e-9
    record = build_object(entry, surface_samples=32, seed=0, cache_dir=tmp_path / "cache", tolerance=TOL)
    assert trimesh.Trimesh(record.vertices, record.faces).is_watertight
    assert record.volume == pytest.approx(0.05**3, rel=1e-6)
    assert record.repair == repair


def test_affordance_far_from_object(tmp_path):
    far = {"affordance": "{center: [0.5, 0.5, 0.5], extents: [0.01, 0.01, 0.01]}"}
    assert "does not touch the object" in _mesh_error(_entry(tmp_path, **far))
    near = {"affordance": "{center: [0.025, 0.0, 0.0], extents: [0.01, 0.01, 0.01], "
                          "rotation: [0.92388, 0.38268, 0, 0]}"}
    validate_entry(_entry(tmp_path, **near), TOL)


@pytest.mark.parametrize("suffix", ["obj", "stl", "ply", "glb"])
def test_mesh_formats_load(tmp_path, suffix):
    mesh = trimesh.creation.annulus(r_min=0.01, r_max=0.025, height=0.02, sections=24)
    entry = _entry(tmp_path, mesh=mesh, name=f"ring.{suffix}")
    validate_entry(entry, TOL)
    if suffix == "obj":
        cache = tmp_path / "cache"
        first = build_object(entry, surface_samples=64, seed=0, cache_dir=cache, tolerance=TOL)
        assert len(list(cache.glob("coacd-*.npz"))) == 1
        assert first.mass == pytest.approx(500.0 * mesh.volume, rel=1e-5)
        assert len(first.parts) >= 2  # a ring is not convex
        import coacd

        calls = []
        real = coacd.run_coacd
        coacd.run_coacd = lambda *a, **k: calls.append(1) or real(*a, **k)
        try:
            second = build_object(entry, surface_samples=64, seed=0, cache_dir=cache, tolerance=TOL)
        finally:
            coacd.run_coacd = real
        assert calls == [] and np.array_equal(first.part_vertices, second.part_vertices)

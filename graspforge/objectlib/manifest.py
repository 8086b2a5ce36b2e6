"""The objects manifest (``objects_manifest.yaml``): strict loading into :class:`ObjectEntry` lists.

Schema (documented in ``docs/objects_manifest.md``)::

    version: 1
    objects:            # mesh files, paths relative to the manifest
      - {id, mesh, category, split, friction, density | mass, scale?, affordance?}
    procedural:         # generated objects
      seed: int
      density: float    # kg/m^3, shared by all procedural objects
      friction: float
      test_count: int   # procedural objects drawn (stratified by category) into split 'test'
      categories: {<generator>: {count: int, affordance: bool}}

The file is read strictly through ``graspforge.core.config`` (``ManifestFile`` and its parts: unknown
or missing keys and wrong types), then checked for what types cannot say (positive values, ids,
mesh files, generators). Every problem raises ``InvalidInputError`` with one line naming the
file, the object or key and the problem.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import numpy as np

from graspforge.core.config import config_from_dict, load_yaml_as
from graspforge.core.errors import InvalidInputError
from graspforge.objectlib.procedural import GENERATORS, object_rng
from graspforge.objectlib.types import AffordanceBox, ObjectEntry

SPLITS = ("train", "test")
ID_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_\-]*$")
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")

Vec3 = tuple[float, float, float]


@dataclass
class AffordanceFile:
    """``objects[i].affordance``: a box in the mesh file's frame after scaling (metres)."""

    center: Vec3
    extents: Vec3
    rotation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)  # w, x, y, z


@dataclass
class MeshObjectFile:
    """``objects[i]``: one object from a mesh file (path relative to the manifest)."""

    id: str
    mesh: str
    category: str
    split: str
    friction: float
    density: float | None = None
    mass: float | None = None
    scale: float = 1.0
    affordance: AffordanceFile | None = None


@dataclass
class CategoryFile:
    """``procedural.categories.<generator>``."""

    count: int
    affordance: bool | None = None  # default: whether the generator has a grasped part


@dataclass
class ProceduralFile:
    """``procedural``: generated objects."""

    seed: int
    density: float
    friction: float
    test_count: int
    categories: dict[str, CategoryFile]


@dataclass
class ManifestFile:
    """An objects manifest as written (``objects`` entries are read one by one, to name them by id)."""

    version: int = 1
    objects: list[dict[str, Any]] = field(default_factory=list)
    procedural: ProceduralFile | None = None


@dataclass
class ObjectManifest:
    """A loaded manifest: its ``path`` and the expanded ``entries``."""

    path: Path
    entries: list[ObjectEntry]

    def input_files(self) -> list[Path]:
        """The manifest file, every referenced mesh file and a glTF's buffer files (for content hashing)."""
        files = [self.path]
        for e in self.entries:
            if e.mesh_path is not None:
                files += [e.mesh_path, *e.mesh_buffers]
        return files


class _Ctx:
    """Builds one-line error messages: ``<file>: <where>: <problem>``."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, problem: str) -> InvalidInputError:
        return InvalidInputError(f"{self.path}: {where}: {problem}" if where else f"{self.path}: {problem}")

    def positive(self, value: float, where: str, key: str, *, strict: bool = True) -> float:
        if not np.isfinite(value):
            raise self.fail(where, f"'{key}' must be finite, got {value}")
        if value < 0 or (strict and value == 0):
            raise self.fail(where, f"'{key}' must be {'positive' if strict else '>= 0'}, got {value}")
        return value

    def nonempty(self, value: str, where: str, key: str) -> str:
        if not value:
            raise self.fail(where, f"'{key}' must be a non-empty string")
        return value


def _affordance(ctx: _Ctx, box: AffordanceFile, where: str) -> AffordanceBox:
    where = f"{where}.affordance"
    center, extents = np.array(box.center), np.array(box.extents)
    if not (np.isfinite(center).all() and np.isfinite(extents).all()):
        raise ctx.fail(where, "'center' and 'extents' must be finite")
    if np.any(extents <= 0):
        raise ctx.fail(where, f"'extents' must be positive, got {extents.tolist()}")
    rotation = np.array(box.rotation)
    norm = np.linalg.norm(rotation)
    if not norm > 1e-9:
        raise ctx.fail(where, "'rotation' must be a non-zero quaternion [w, x, y, z]")
    return AffordanceBox(center=center, extents=extents, rotation=rotation / norm)


def _gltf_buffers(ctx: _Ctx, where: str, path: Path, rel: str) -> tuple[Path, ...]:
    """The files a ``.gltf`` keeps its geometry in (``buffers[].uri``, relative to it; ``data:`` URIs are
    inline), each checked to exist: they are hashed with the mesh, so a changed one rebuilds the object."""
    try:
        doc = json.loads(path.read_bytes())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ctx.fail(where, f"mesh '{rel}' is not a glTF JSON file ({str(exc).splitlines()[0]})") from None
    buffers = doc.get("buffers", []) if isinstance(doc, dict) else None
    if not isinstance(buffers, list):
        raise ctx.fail(where, f"mesh '{rel}' is not a glTF file (no 'buffers' list)")
    out = []
    for buffer in buffers:
        uri = buffer.get("uri") if isinstance(buffer, dict) else None
        if not isinstance(uri, str) or uri.startswith("data:"):
            continue
        file = path.parent / unquote(uri)
        if not file.is_file():
            raise ctx.fail(where, f"mesh '{rel}' keeps its geometry in '{uri}', which is not found")
        out.append(file)
    return tuple(out)


def _file_entry(ctx: _Ctx, index: int, value: dict[str, Any]) -> ObjectEntry:
    where = f"objects[{index}]"
    if isinstance(value.get("id"), str):
        where += f" (id '{value['id']}')"
    obj = config_from_dict(MeshObjectFile, value, f"{ctx.path}: {where}")
    oid = _check_id(ctx, obj.id, where)
    mesh_rel = ctx.nonempty(obj.mesh, where, "mesh")
    if Path(mesh_rel).suffix.lower() not in MESH_SUFFIXES:
        raise ctx.fail(where, f"mesh '{mesh_rel}' must be one of {', '.join(MESH_SUFFIXES)}")
    mesh_path = ctx.path.parent / mesh_rel
    if not mesh_path.is_file():
        raise ctx.fail(where, f"mesh file '{mesh_rel}' not found")
    buffers = _gltf_buffers(ctx, where, mesh_path, mesh_rel) if mesh_path.suffix.lower() == ".gltf" else ()
    split = _check_split(ctx, obj.split, where)
    if (obj.density is None) == (obj.mass is None):
        raise ctx.fail(where, "give exactly one of 'density' (kg/m^3) and 'mass' (kg)")
    box = _affordance(ctx, obj.affordance, where) if obj.affordance is not None else None
    return ObjectEntry(
        id=oid,
        category=ctx.nonempty(obj.category, where, "category"),
        split=split,
        friction=ctx.positive(obj.friction, where, "friction"),
        density=None if obj.density is None else ctx.positive(obj.density, where, "density"),
        mass=None if obj.mass is None else ctx.positive(obj.mass, where, "mass"),
        source=f"file:{mesh_rel}",
        has_affordance=box is not None,
        mesh_path=mesh_path,
        mesh_buffers=buffers,
        scale=ctx.positive(obj.scale, where, "scale"),
        affordance=box,
    )


def _check_id(ctx: _Ctx, oid: str, where: str) -> str:
    if not ID_PATTERN.match(ctx.nonempty(oid, where, "id")):
        raise ctx.fail(where, f"id '{oid}' must match {ID_PATTERN.pattern} (it names a Zarr group)")
    return oid


def _check_split(ctx: _Ctx, value: str, where: str) -> str:
    if value not in SPLITS:
        raise ctx.fail(where, f"'split' must be one of {', '.join(SPLITS)}, got {value!r}")
    return value


def _procedural_entries(ctx: _Ctx, proc: ProceduralFile) -> list[ObjectEntry]:
    where = "procedural"
    if proc.seed < 0 or proc.test_count < 0:
        raise ctx.fail(where, "'seed' and 'test_count' must be >= 0")
    density = ctx.positive(proc.density, where, "density")
    friction = ctx.positive(proc.friction, where, "friction")
    if not proc.categories:
        raise ctx.fail(where, "'categories' must be a non-empty mapping of generator name to {count, affordance}")
    counts: dict[str, tuple[int, bool]] = {}
    for name, spec in proc.categories.items():
        cwhere = f"procedural.categories.{name}"
        if name not in GENERATORS:
            raise ctx.fail(cwhere, f"unknown generator '{name}' (known: {', '.join(sorted(GENERATORS))})")
        if spec.count < 0:
            raise ctx.fail(cwhere, f"'count' must be >= 0, got {spec.count}")
        affordance = GENERATORS[name].grasped_part is not None if spec.affordance is None else spec.affordance
        if affordance and GENERATORS[name].grasped_part is None:
            raise ctx.fail(cwhere, f"generator '{name}' has no grasped part, so 'affordance' cannot be true")
        counts[name] = (spec.count, affordance)
    total = sum(c for c, _ in counts.values())
    if proc.test_count > total:
        raise ctx.fail(where, f"'test_count' {proc.test_count} exceeds the {total} procedural objects")
    test = _test_picks(proc.seed, {n: c for n, (c, _) in counts.items()}, proc.test_count)
    return [
        ObjectEntry(
            id=f"{name}_{i:03d}",
            category=name,
            split="test" if (name, i) in test else "train",
            friction=friction,
            density=density,
            mass=None,
            source=f"procedural:{name}",
            has_affordance=affordance,
            generator=name,
            seed=proc.seed,
        )
        for name, (count, affordance) in counts.items()
        for i in range(count)
    ]


def _test_picks(seed: int, counts: dict[str, int], test_count: int) -> set[tuple[str, int]]:
    """(category, index) pairs of the test split: categories take turns in a seeded order, instances drawn at random."""
    rng = object_rng(seed, "test-split")
    names = [n for n in counts if counts[n] > 0]
    order = [names[i] for i in rng.permutation(len(names))]
    quota = dict.fromkeys(order, 0)
    k = 0
    while sum(quota.values()) < test_count:
        name = order[k % len(order)]
        if quota[name] < counts[name]:
            quota[name] += 1
        k += 1
    return {(n, int(i)) for n in order for i in rng.choice(counts[n], size=quota[n], replace=False)}


def load_manifest(path: Path) -> ObjectManifest:
    """Load and strictly validate an objects manifest; entries are file objects then procedural, ids unique."""
    path = Path(path)
    ctx = _Ctx(path)
    top = load_yaml_as(ManifestFile, path)
    if top.version != 1:
        raise ctx.fail("version", f"unsupported manifest version {top.version!r} (supported: 1)")
    entries = [_file_entry(ctx, i, v) for i, v in enumerate(top.objects)]
    if top.procedural is not None:
        entries += _procedural_entries(ctx, top.procedural)
    if not entries:
        raise ctx.fail("", "no objects: give 'objects' and/or 'procedural'")
    seen: dict[str, str] = {}
    for i, e in enumerate(entries):
        label = f"objects[{i}]" if e.mesh_path is not None else f"procedural.categories.{e.category}"
        if e.id in seen:
            raise ctx.fail(label, f"duplicate id '{e.id}' (also {seen[e.id]})")
        seen[e.id] = label
    return ObjectManifest(path=path, entries=entries)

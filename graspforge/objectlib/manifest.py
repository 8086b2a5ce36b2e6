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

Every problem raises ``InvalidInputError`` with one line naming the file, the object or key
and the problem.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graspforge.errors import InvalidInputError
from graspforge.objectlib.procedural import GENERATORS, object_rng
from graspforge.objectlib.types import AffordanceBox, ObjectEntry
from graspforge.yamlio import parse_yaml

SPLITS = ("train", "test")
ID_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_\-]*$")
TOP_KEYS = {"version", "objects", "procedural"}
OBJECT_KEYS = {"id", "mesh", "category", "split", "friction", "density", "mass", "scale", "affordance"}
OBJECT_REQUIRED = ("id", "mesh", "category", "split", "friction")
AFFORDANCE_KEYS = {"center", "extents", "rotation"}
PROCEDURAL_KEYS = {"seed", "density", "friction", "test_count", "categories"}
CATEGORY_KEYS = {"count", "affordance"}
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb")


@dataclass
class ObjectManifest:
    """A loaded manifest: its ``path`` and the expanded ``entries``."""

    path: Path
    entries: list[ObjectEntry]

    def input_files(self) -> list[Path]:
        """The manifest file and every referenced mesh file (for content hashing)."""
        return [self.path] + [e.mesh_path for e in self.entries if e.mesh_path is not None]


class _Ctx:
    """Builds one-line error messages: ``<file>: <where>: <problem>``."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, problem: str) -> InvalidInputError:
        return InvalidInputError(f"{self.path}: {where}: {problem}" if where else f"{self.path}: {problem}")

    def mapping(self, value: Any, where: str, allowed: set[str], required: tuple[str, ...] = ()) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(where, f"expected a mapping, got {type(value).__name__}")
        for key in value:
            if key not in allowed:
                raise self.fail(where, f"unknown key '{key}'")
        for key in required:
            if key not in value:
                raise self.fail(where, f"missing required key '{key}'")
        return value

    def number(self, value: Any, where: str, key: str, *, positive: bool = True) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"'{key}' must be a number, got {type(value).__name__}")
        x = float(value)
        if not np.isfinite(x):
            raise self.fail(where, f"'{key}' must be finite, got {value}")
        if positive and x <= 0:
            raise self.fail(where, f"'{key}' must be positive, got {value}")
        return x

    def integer(self, value: Any, where: str, key: str, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(where, f"'{key}' must be an integer, got {type(value).__name__}")
        if value < minimum:
            raise self.fail(where, f"'{key}' must be >= {minimum}, got {value}")
        return value

    def string(self, value: Any, where: str, key: str) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(where, f"'{key}' must be a non-empty string")
        return value

    def vector(self, value: Any, where: str, key: str, n: int) -> np.ndarray:
        if not isinstance(value, list) or len(value) != n:
            raise self.fail(where, f"'{key}' must be a list of {n} numbers")
        return np.array([self.number(v, where, key, positive=False) for v in value], dtype=np.float64)


def _affordance(ctx: _Ctx, value: Any, where: str) -> AffordanceBox:
    where = f"{where}.affordance"
    box = ctx.mapping(value, where, AFFORDANCE_KEYS, ("center", "extents"))
    center = ctx.vector(box["center"], where, "center", 3)
    extents = ctx.vector(box["extents"], where, "extents", 3)
    if np.any(extents <= 0):
        raise ctx.fail(where, f"'extents' must be positive, got {extents.tolist()}")
    rotation = ctx.vector(box.get("rotation", [1.0, 0.0, 0.0, 0.0]), where, "rotation", 4)
    norm = np.linalg.norm(rotation)
    if norm < 1e-9:
        raise ctx.fail(where, "'rotation' must be a non-zero quaternion [w, x, y, z]")
    return AffordanceBox(center=center, extents=extents, rotation=rotation / norm)


def _file_entry(ctx: _Ctx, index: int, value: Any) -> ObjectEntry:
    where = f"objects[{index}]"
    if isinstance(value, dict) and isinstance(value.get("id"), str):
        where += f" (id '{value['id']}')"
    obj = ctx.mapping(value, where, OBJECT_KEYS, OBJECT_REQUIRED)
    oid = _check_id(ctx, obj["id"], where)
    mesh_rel = ctx.string(obj["mesh"], where, "mesh")
    if Path(mesh_rel).suffix.lower() not in MESH_SUFFIXES:
        raise ctx.fail(where, f"mesh '{mesh_rel}' must be one of {', '.join(MESH_SUFFIXES)}")
    mesh_path = ctx.path.parent / mesh_rel
    if not mesh_path.is_file():
        raise ctx.fail(where, f"mesh file '{mesh_rel}' not found")
    split = _check_split(ctx, obj["split"], where)
    density, mass = _density_or_mass(ctx, obj, where)
    box = _affordance(ctx, obj["affordance"], where) if "affordance" in obj else None
    return ObjectEntry(
        id=oid,
        category=ctx.string(obj["category"], where, "category"),
        split=split,
        friction=ctx.number(obj["friction"], where, "friction"),
        density=density,
        mass=mass,
        source=f"file:{mesh_rel}",
        has_affordance=box is not None,
        mesh_path=mesh_path,
        scale=ctx.number(obj.get("scale", 1.0), where, "scale"),
        affordance=box,
    )


def _check_id(ctx: _Ctx, value: Any, where: str) -> str:
    oid = ctx.string(value, where, "id")
    if not ID_PATTERN.match(oid):
        raise ctx.fail(where, f"id '{oid}' must match {ID_PATTERN.pattern} (it names a Zarr group)")
    return oid


def _check_split(ctx: _Ctx, value: Any, where: str) -> str:
    if value not in SPLITS:
        raise ctx.fail(where, f"'split' must be one of {', '.join(SPLITS)}, got {value!r}")
    return value


def _density_or_mass(ctx: _Ctx, obj: dict[str, Any], where: str) -> tuple[float | None, float | None]:
    if ("density" in obj) == ("mass" in obj):
        raise ctx.fail(where, "give exactly one of 'density' (kg/m^3) and 'mass' (kg)")
    if "density" in obj:
        return ctx.number(obj["density"], where, "density"), None
    return None, ctx.number(obj["mass"], where, "mass")


def _procedural_entries(ctx: _Ctx, value: Any) -> list[ObjectEntry]:
    where = "procedural"
    proc = ctx.mapping(value, where, PROCEDURAL_KEYS, tuple(sorted(PROCEDURAL_KEYS)))
    seed = ctx.integer(proc["seed"], where, "seed", 0)
    density = ctx.number(proc["density"], where, "density")
    friction = ctx.number(proc["friction"], where, "friction")
    test_count = ctx.integer(proc["test_count"], where, "test_count", 0)
    cats = proc["categories"]
    if not isinstance(cats, dict) or not cats:
        raise ctx.fail(where, "'categories' must be a non-empty mapping of generator name to {count, affordance}")
    counts: dict[str, tuple[int, bool]] = {}
    for name, spec in cats.items():
        cwhere = f"procedural.categories.{name}"
        if name not in GENERATORS:
            raise ctx.fail(cwhere, f"unknown generator '{name}' (known: {', '.join(sorted(GENERATORS))})")
        spec = ctx.mapping(spec, cwhere, CATEGORY_KEYS, ("count",))
        count = ctx.integer(spec["count"], cwhere, "count", 0)
        affordance = spec.get("affordance", GENERATORS[name].grasped_part is not None)
        if not isinstance(affordance, bool):
            raise ctx.fail(cwhere, f"'affordance' must be true or false, got {affordance!r}")
        if affordance and GENERATORS[name].grasped_part is None:
            raise ctx.fail(cwhere, f"generator '{name}' has no grasped part, so 'affordance' cannot be true")
        counts[name] = (count, affordance)
    total = sum(c for c, _ in counts.values())
    if test_count > total:
        raise ctx.fail(where, f"'test_count' {test_count} exceeds the {total} procedural objects")
    test = _test_picks(seed, {n: c for n, (c, _) in counts.items()}, test_count)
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
            seed=seed,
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
    try:
        text = path.read_text()
    except OSError as exc:
        raise ctx.fail("", f"cannot read manifest ({exc.strerror or exc})") from exc
    raw = parse_yaml(text, path)
    top = ctx.mapping(raw, "", TOP_KEYS)
    if top.get("version", 1) != 1:
        raise ctx.fail("version", f"unsupported manifest version {top['version']!r} (supported: 1)")
    files = top.get("objects", [])
    if not isinstance(files, list):
        raise ctx.fail("objects", f"expected a list, got {type(files).__name__}")
    entries = [_file_entry(ctx, i, v) for i, v in enumerate(files)]
    if "procedural" in top:
        entries += _procedural_entries(ctx, top["procedural"])
    if not entries:
        raise ctx.fail("", "no objects: give 'objects' and/or 'procedural'")
    seen: dict[str, str] = {}
    for i, e in enumerate(entries):
        label = f"objects[{i}]" if e.mesh_path is not None else f"procedural.categories.{e.category}"
        if e.id in seen:
            raise ctx.fail(label, f"duplicate id '{e.id}' (also {seen[e.id]})")
        seen[e.id] = label
    return ObjectManifest(path=path, entries=entries)

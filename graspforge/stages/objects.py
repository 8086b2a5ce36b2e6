"""Stage ``objects``: the validated object library from ``objects_manifest.yaml`` (paper §IV-A).

One unit per object: build its watertight mesh (imported meshes repaired within the
tolerance), convex parts, mass/inertia and surface samples, written as ``objects.zarr/<id>/``;
``finalize`` writes ``objects.parquet`` and ``refused.parquet``. Strict by default: one object
that cannot be built stops the run before anything is written; with ``skip_invalid`` such
objects are left out, logged and listed with their reasons in ``refused.parquet``.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graspforge.artifacts.base import table_version
from graspforge.artifacts.objects import (
    OBJECTS_TABLE,
    REFUSED_TABLE,
    REFUSED_TABLE_NAME,
    TABLE_NAME,
    ZARR_NAME,
    ObjectsReader,
)
from graspforge.core.console import log
from graspforge.core.errors import InvalidInputError
from graspforge.objectlib.build import build_object, describe_repair, validate_entry
from graspforge.objectlib.manifest import ObjectManifest, load_manifest
from graspforge.objectlib.store import (
    finalize_zarr_root,
    object_row,
    write_object_group,
    write_objects_table,
    write_refused_table,
)
from graspforge.objectlib.types import ObjectEntry, Repair, RepairTolerance
from graspforge.stages.base import FinalizeResult, Inputs, Stage
from graspforge.store.workspace import UnitRecord, Workspace


@dataclass
class ObjectsConfig:
    """Parameters of the objects stage."""

    manifest: Path = field(default=Path("objects_manifest.yaml"), metadata={
        "identity": False, "short": "-m",
        "help": "Object manifest YAML (its content, and every mesh it names, is hashed into the artifact id)."})
    surface_samples: int = field(default=2048, metadata={
        "help": "Surface samples with normals stored per object (grasp points are later drawn from them)."})
    seed: int = field(default=0, metadata={
        "help": "Seed of the surface sampling (procedural shapes take their seed from the manifest)."})
    cache_dir: Path | None = field(
        default=None,
        metadata={
            "identity": False,
            "help": "Cache of repaired imported meshes and their coacd decompositions "
                    "(default: <workspace>/.cache/coacd).",
        },
    )
    repair_tolerance_mm: float = field(default=2.0, metadata={
        "help": "How far repairing an imported mesh may move its surface, mm (or repair_tolerance_fraction of the "
                "object's size, if larger)."})
    repair_tolerance_fraction: float = field(default=0.02, metadata={
        "help": "How far repair may move a surface, as a fraction of the object's longest bounding-box side."})
    skip_invalid: bool = field(default=False, metadata={
        "help": "Build every object that can be built; list the refused ones with their reasons in the artifact's "
                "refused.parquet and exit 0 with a warning (default: stop at the first invalid object, exit 3)."})

    def __post_init__(self) -> None:
        if self.surface_samples < 64:
            raise ValueError(f"surface_samples must be >= 64, got {self.surface_samples}")
        if self.repair_tolerance_mm < 0 or not 0 <= self.repair_tolerance_fraction < 1:
            raise ValueError(f"repair_tolerance_mm must be >= 0 and repair_tolerance_fraction in [0, 1), got "
                             f"{self.repair_tolerance_mm} and {self.repair_tolerance_fraction}")

    @property
    def tolerance(self) -> RepairTolerance:
        """The mesh repair tolerance."""
        return RepairTolerance(self.repair_tolerance_mm / 1000.0, self.repair_tolerance_fraction)


class ObjectsStage(Stage):
    """Build the object library: mesh, convex parts, mass and surface samples per object (one unit each)."""

    name = "objects"
    work_item = "object"
    schema_version = ObjectsReader.schema_version
    code_version = 3
    config_type = ObjectsConfig

    def bind(self, config: ObjectsConfig, workspace: Workspace, input_ids: dict[str, str]) -> ObjectsConfig:
        if config.cache_dir is None:
            return dataclasses.replace(config, cache_dir=workspace.cache_dir / "coacd")
        return config

    def input_files(self, config: ObjectsConfig) -> list[Path]:
        return _manifest(config).input_files()

    def validate(self, config: ObjectsConfig, inputs: Inputs) -> None:
        entries = _manifest(config).entries
        repairs, refused = _check(config)
        if len(refused) == len(entries):
            raise InvalidInputError(f"{_manifest(config).path}: none of the {len(entries)} objects can be built "
                                    f"(first: {refused[0][1]})")
        for entry in entries:
            repaired = describe_repair(entry, repairs[entry.id]) if entry.id in repairs else ""
            if repaired:
                log.warning("%s", repaired)
        for entry, reason in refused:
            log.warning("objects: leaving out object '%s' (skip_invalid): %s", entry.id, reason)
        if refused:
            log.warning("objects: %d of %d objects refused and left out; their reasons are in the artifact's %s",
                        len(refused), len(entries), REFUSED_TABLE_NAME)

    def units(self, config: ObjectsConfig, inputs: Inputs) -> list[str]:
        refused = {entry.id for entry, _ in _refused(config)}
        return [entry.id for entry in _manifest(config).entries if entry.id not in refused]

    def run_unit(self, config: ObjectsConfig, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> dict[str, Any]:
        entry = next(e for e in _manifest(config).entries if e.id == unit)
        record = build_object(entry, surface_samples=config.surface_samples, seed=int(seed.generate_state(1)[0]),
                              cache_dir=config.cache_dir, tolerance=config.tolerance)
        write_object_group(out / ZARR_NAME, record)
        return object_row(record)

    def finalize(self, config: ObjectsConfig, inputs: Inputs, units: dict[str, UnitRecord],
                 out: Path) -> FinalizeResult:
        rows = [units[key].result for key in sorted(units)]
        refused = _refused(config)
        write_objects_table(out / TABLE_NAME, rows)
        write_refused_table(out / REFUSED_TABLE_NAME, refused)
        finalize_zarr_root(out / ZARR_NAME)
        categories = Counter(row["category"] for row in rows)
        counts = {
            "objects": len(rows),
            "affordance": sum(1 for r in rows if r["has_affordance"]),
            "unknown": sum(1 for r in rows if not r["has_affordance"]),
            "train": sum(1 for r in rows if r["split"] == "train"),
            "test": sum(1 for r in rows if r["split"] == "test"),
            "categories": len(categories),
            "repaired": sum(1 for r in rows if r["repair_method"] != "none"),
            "refused": len(refused),
        }
        repaired = {r["id"]: {"method": r["repair_method"],
                              "max_deviation_mm": round(1000 * r["repair_max_deviation_m"], 3)}
                    for r in rows if r["repair_method"] != "none"}
        summary = {"per_category": dict(sorted(categories.items())), "repaired": repaired,
                   "refused": {e.id: reason for e, reason in refused}}
        tables = {"objects": table_version(OBJECTS_TABLE), "objects_refused": table_version(REFUSED_TABLE)}
        return FinalizeResult(counts=counts, summary=summary, tables=tables)

    def render_summary(self, manifest: dict[str, Any]) -> Any:
        from rich.table import Table

        table = Table("category", "objects", title="objects per category", title_justify="left", box=None)
        for category, n in manifest["summary"].get("per_category", {}).items():
            table.add_row(category, str(n))
        return table


_MANIFEST_CACHE: dict[tuple[str, float], ObjectManifest] = {}
_CHECK_CACHE: dict[tuple[Any, ...], tuple[dict[str, Repair], list[tuple[ObjectEntry, str]]]] = {}


def _check(config: ObjectsConfig) -> tuple[dict[str, Repair], list[tuple[ObjectEntry, str]]]:
    """Every entry checked once per process and input version: repairs of the buildable ones by id, and the
    refused ones with their one-line reasons (manifest order).

    Strict (``skip_invalid`` false): the first entry that cannot be built raises its ``InvalidInputError``.
    """
    manifest = _manifest(config)
    files = tuple((str(p), p.stat().st_mtime_ns, p.stat().st_size) for p in manifest.input_files())
    key = (files, config.tolerance, config.skip_invalid)
    if key not in _CHECK_CACHE:
        repairs: dict[str, Repair] = {}
        refused: list[tuple[ObjectEntry, str]] = []
        for entry in manifest.entries:
            try:
                repairs[entry.id] = validate_entry(entry, config.tolerance, config.cache_dir)
            except InvalidInputError as exc:
                if not config.skip_invalid:
                    raise
                refused.append((entry, str(exc)))
        _CHECK_CACHE[key] = (repairs, refused)
    return _CHECK_CACHE[key]


def _refused(config: ObjectsConfig) -> list[tuple[ObjectEntry, str]]:
    """The entries that cannot be built, with their reasons (see ``_check``)."""
    return _check(config)[1]


def _manifest(config: ObjectsConfig) -> ObjectManifest:
    """The parsed manifest (parsed once per process and file version)."""
    path = Path(config.manifest).resolve()
    key = (str(path), path.stat().st_mtime if path.exists() else 0.0)
    if key not in _MANIFEST_CACHE:
        _MANIFEST_CACHE[key] = load_manifest(path)
    return _MANIFEST_CACHE[key]

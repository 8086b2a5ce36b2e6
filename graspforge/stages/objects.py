"""Stage ``objects``: the validated object library from ``objects_manifest.yaml`` (paper §IV-A).

One unit per object: build its watertight mesh, convex parts, mass/inertia and surface
samples, written as ``objects.zarr/<id>/``; ``finalize`` writes ``objects.parquet``.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graspforge.artifacts.base import table_version
from graspforge.artifacts.objects import OBJECTS_TABLE, TABLE_NAME, ZARR_NAME, ObjectsReader
from graspforge.objectlib.build import build_object, validate_entry
from graspforge.objectlib.manifest import ObjectManifest, load_manifest
from graspforge.objectlib.store import finalize_zarr_root, object_row, write_object_group, write_objects_table
from graspforge.stage import FinalizeResult, Inputs, Stage
from graspforge.store import UnitRecord, Workspace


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
            "help": "Cache of coacd decompositions of imported meshes (default: <workspace>/.cache/coacd).",
        },
    )

    def __post_init__(self) -> None:
        if self.surface_samples < 64:
            raise ValueError(f"surface_samples must be >= 64, got {self.surface_samples}")


class ObjectsStage(Stage):
    """Build the object library: mesh, convex parts, mass and surface samples per object (one unit each)."""

    name = "objects"
    schema_version = ObjectsReader.schema_version
    config_type = ObjectsConfig

    def bind(self, config: ObjectsConfig, workspace: Workspace, input_ids: dict[str, str]) -> ObjectsConfig:
        if config.cache_dir is None:
            return dataclasses.replace(config, cache_dir=workspace.cache_dir / "coacd")
        return config

    def input_files(self, config: ObjectsConfig) -> list[Path]:
        return _manifest(config).input_files()

    def validate(self, config: ObjectsConfig, inputs: Inputs) -> None:
        for entry in _manifest(config).entries:
            validate_entry(entry)

    def units(self, config: ObjectsConfig, inputs: Inputs) -> list[str]:
        return [entry.id for entry in _manifest(config).entries]

    def run_unit(self, config: ObjectsConfig, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> dict[str, Any]:
        entry = next(e for e in _manifest(config).entries if e.id == unit)
        record = build_object(entry, surface_samples=config.surface_samples, seed=int(seed.generate_state(1)[0]),
                              cache_dir=config.cache_dir)
        write_object_group(out / ZARR_NAME, record)
        return object_row(record)

    def finalize(self, config: ObjectsConfig, inputs: Inputs, units: dict[str, UnitRecord],
                 out: Path) -> FinalizeResult:
        rows = [units[key].result for key in sorted(units)]
        write_objects_table(out / TABLE_NAME, rows)
        finalize_zarr_root(out / ZARR_NAME)
        categories = Counter(row["category"] for row in rows)
        counts = {
            "objects": len(rows),
            "affordance": sum(1 for r in rows if r["has_affordance"]),
            "unknown": sum(1 for r in rows if not r["has_affordance"]),
            "train": sum(1 for r in rows if r["split"] == "train"),
            "test": sum(1 for r in rows if r["split"] == "test"),
            "categories": len(categories),
        }
        summary = {"per_category": dict(sorted(categories.items()))}
        return FinalizeResult(counts=counts, summary=summary, tables={"objects": table_version(OBJECTS_TABLE)})

    def render_summary(self, manifest: dict[str, Any]) -> Any:
        from rich.table import Table

        table = Table("category", "objects", title="objects per category", title_justify="left", box=None)
        for category, n in manifest["summary"].get("per_category", {}).items():
            table.add_row(category, str(n))
        return table


_MANIFEST_CACHE: dict[tuple[str, float], ObjectManifest] = {}


def _manifest(config: ObjectsConfig) -> ObjectManifest:
    """The parsed manifest (parsed once per process and file version)."""
    path = Path(config.manifest).resolve()
    key = (str(path), path.stat().st_mtime if path.exists() else 0.0)
    if key not in _MANIFEST_CACHE:
        _MANIFEST_CACHE[key] = load_manifest(path)
    return _MANIFEST_CACHE[key]

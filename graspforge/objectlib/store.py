"""The objects artifact on disk: ``objects.parquet`` (one row per object) and ``objects.zarr/``.

``objects.zarr`` is a Zarr v3 hierarchy with one group per object id holding
``vertices`` (V, 3) float32 m, ``faces`` (F, 3) int32, ``part_vertices`` (P_total, 3)
float32 m, ``part_offsets`` (P+1,) int64, ``surface_points`` (S, 3) float32 m and
``surface_normals`` (S, 3) float32, all in the object frame; each array is one chunk,
zstd level 3, so the same record always gives the same bytes. Readable with plain
``zarr`` and ``pyarrow`` (see docs/schemas.md).
"""

from __future__ import annotations

import json
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import zarr
from zarr.codecs import ZstdCodec

from graspforge.errors import ArtifactNotFoundError
from graspforge.objectlib.types import AffordanceBox, ObjectRecord
from graspforge.schemas import OBJECTS_TABLE, write_table

TABLE_NAME = "objects.parquet"
ZARR_NAME = "objects.zarr"
ARRAYS: dict[str, tuple[str, int]] = {  # name -> (dtype, columns; 0 for 1-D)
    "vertices": ("float32", 3),
    "faces": ("int32", 3),
    "part_vertices": ("float32", 3),
    "part_offsets": ("int64", 0),
    "surface_points": ("float32", 3),
    "surface_normals": ("float32", 3),
}
ROOT_ATTRIBUTES = {"graspforge.artifact": "objects", "units": "m", "frame": "object frame: origin at the centre of mass, source axes"}


def write_object_group(zarr_root_dir: Path, record: ObjectRecord) -> None:
    """Write (replacing) ``<zarr_root_dir>/<id>/`` only: the object's arrays; safe to run concurrently for different ids."""
    group = zarr.open_group(store=zarr.storage.LocalStore(Path(zarr_root_dir) / record.id), mode="w", zarr_format=3)
    group.attrs.update({"id": record.id, "category": record.category})
    for name, (dtype, cols) in ARRAYS.items():
        data = np.ascontiguousarray(getattr(record, name), dtype=dtype)
        chunks = (max(len(data), 1), cols) if cols else (max(len(data), 1),)
        group.create_array(name, shape=data.shape, dtype=dtype, chunks=chunks, compressors=ZstdCodec(level=3), fill_value=0)[...] = data


def finalize_zarr_root(zarr_root_dir: Path) -> None:
    """Write the root group's ``zarr.json`` (after every object group is written)."""
    zarr_root_dir = Path(zarr_root_dir)
    zarr_root_dir.mkdir(parents=True, exist_ok=True)
    meta = {"attributes": ROOT_ATTRIBUTES, "zarr_format": 3, "consolidated_metadata": None, "node_type": "group"}
    (zarr_root_dir / "zarr.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")


def _vec(a: np.ndarray | None) -> list[float] | None:
    return None if a is None else [float(x) for x in a]


def object_row(record: ObjectRecord) -> dict[str, Any]:
    """The record's ``objects.parquet`` row (keys = ``OBJECTS_TABLE`` columns)."""
    box = record.affordance
    return {
        "id": record.id,
        "category": record.category,
        "split": record.split,
        "has_affordance": box is not None,
        "source": record.source,
        "mesh_sha256": record.mesh_sha256,
        "mass_kg": record.mass,
        "density_kg_m3": record.density,
        "friction": record.friction,
        "volume_m3": record.volume,
        "bbox_extents_m": _vec(record.bbox_extents),
        "n_vertices": len(record.vertices),
        "n_faces": len(record.faces),
        "n_parts": len(record.part_offsets) - 1,
        "n_surface_samples": len(record.surface_points),
        "com_m": _vec(record.com),
        "source_offset_m": _vec(record.source_offset),
        "inertia_kg_m2": _vec(record.inertia),
        "affordance_center_m": _vec(None if box is None else box.center),
        "affordance_extents_m": _vec(None if box is None else box.extents),
        "affordance_rotation_wxyz": _vec(None if box is None else box.rotation),
    }


def write_objects_table(path: Path, rows: list[dict[str, Any]]) -> int:
    """Write ``rows`` (from :func:`object_row`, in library order) as ``objects.parquet``; return the row count."""
    return write_table(Path(path), {f.name: [r[f.name] for r in rows] for f in OBJECTS_TABLE}, OBJECTS_TABLE)


class ObjectLibrary:
    """Reader of an objects artifact directory (``objects.parquet`` + ``objects.zarr/``)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        table_path = self.root / TABLE_NAME
        if not table_path.is_file():
            raise ArtifactNotFoundError(f"{table_path}: no objects table (not an objects artifact?)")
        self.table: pa.Table = pq.read_table(table_path)
        self._rows = {r["id"]: r for r in self.table.to_pylist()}

    @property
    def ids(self) -> list[str]:
        """Object ids in library order."""
        return list(self._rows)

    def split(self, name: str) -> list[str]:
        """Ids of split ``name`` (train | test), library order."""
        return [i for i, r in self._rows.items() if r["split"] == name]

    @cached_property
    def _zarr(self) -> zarr.Group:
        return zarr.open_group(store=zarr.storage.LocalStore(self.root / ZARR_NAME, read_only=True), mode="r")

    def get(self, object_id: str) -> ObjectRecord:
        """The object ``object_id``, its arrays read from Zarr now."""
        if object_id not in self._rows:
            raise ArtifactNotFoundError(f"{self.root}: no object '{object_id}'")
        r = self._rows[object_id]
        group = self._zarr[object_id]
        arrays = {name: group[name][...] for name in ARRAYS}
        box = None
        if r["has_affordance"]:
            box = AffordanceBox(
                center=np.array(r["affordance_center_m"]),
                extents=np.array(r["affordance_extents_m"]),
                rotation=np.array(r["affordance_rotation_wxyz"]),
            )
        return ObjectRecord(
            id=object_id,
            category=r["category"],
            split=r["split"],
            source=r["source"],
            friction=r["friction"],
            density=r["density_kg_m3"],
            mass=r["mass_kg"],
            volume=r["volume_m3"],
            com=np.array(r["com_m"]),
            inertia=np.array(r["inertia_kg_m2"]),
            source_offset=np.array(r["source_offset_m"]),
            affordance=box,
            **arrays,
        )

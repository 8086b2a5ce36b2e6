"""Writing the objects artifact: ``objects.parquet`` (one row per object), ``refused.parquet`` and ``objects.zarr/``.

``objects.zarr`` is a Zarr v3 hierarchy with one group per object id holding
``vertices`` (V, 3) float32 m, ``faces`` (F, 3) int32, ``part_vertices`` (P_total, 3)
float32 m, ``part_offsets`` (P+1,) int64, ``surface_points`` (S, 3) float32 m and
``surface_normals`` (S, 3) float32, all in the object frame; each array is one chunk,
zstd level 3, so the same record always gives the same bytes. Readable with plain
``zarr`` and ``pyarrow`` (see docs/schemas.md). The layout and the reader are
``graspforge.artifacts.objects``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import zarr
from zarr.codecs import ZstdCodec

from graspforge.artifacts.base import write_table
from graspforge.artifacts.objects import ARRAYS, OBJECTS_TABLE, REFUSED_TABLE
from graspforge.objectlib.types import ObjectEntry, ObjectRecord

ROOT_ATTRIBUTES = {
    "graspforge.artifact": "objects",
    "units": "m",
    "frame": "object frame: origin at the centre of mass, source axes",
}


def write_object_group(zarr_root_dir: Path, record: ObjectRecord) -> None:
    """Write (replacing) ``<zarr_root_dir>/<id>/`` only: the object's arrays; safe to run
    concurrently for different ids."""
    group = zarr.open_group(store=zarr.storage.LocalStore(Path(zarr_root_dir) / record.id), mode="w", zarr_format=3)
    group.attrs.update({"id": record.id, "category": record.category})
    for name, (dtype, cols) in ARRAYS.items():
        data = np.ascontiguousarray(getattr(record, name), dtype=dtype)
        chunks = (max(len(data), 1), cols) if cols else (max(len(data), 1),)
        group.create_array(
            name, shape=data.shape, dtype=dtype, chunks=chunks, compressors=ZstdCodec(level=3), fill_value=0
        )[...] = data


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
        "repair_method": record.repair.method,
        "repair_defects": record.repair.defects,
        "repair_max_deviation_m": record.repair.max_deviation_m,
    }


def write_objects_table(path: Path, rows: list[dict[str, Any]]) -> int:
    """Write ``rows`` (from :func:`object_row`, in library order) as ``objects.parquet``; return the row count."""
    return write_table(Path(path), {f.name: [r[f.name] for r in rows] for f in OBJECTS_TABLE}, OBJECTS_TABLE)


def write_refused_table(path: Path, refused: list[tuple[ObjectEntry, str]]) -> int:
    """Write the objects left out and why (``(entry, reason)``, manifest order) as ``refused.parquet``."""
    columns = {"id": [e.id for e, _ in refused], "category": [e.category for e, _ in refused],
               "source": [e.source for e, _ in refused], "reason": [r for _, r in refused]}
    return write_table(Path(path), columns, REFUSED_TABLE)

"""Writing Zarr v3 groups with deterministic bytes (one chunk per array, zstd level 3)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np


def write_arrays(path: Path, arrays: dict[str, np.ndarray], attributes: dict[str, Any] | None = None) -> None:
    """Create (replacing) the group ``path`` holding one array per entry of ``arrays``, each one chunk."""
    import zarr
    from zarr.codecs import ZstdCodec

    group = zarr.open_group(store=zarr.storage.LocalStore(Path(path)), mode="w", zarr_format=3)
    if attributes:
        group.attrs.update(attributes)
    for name, values in arrays.items():
        data = np.ascontiguousarray(values)
        chunks = (max(data.shape[0], 1), *data.shape[1:]) if data.ndim else ()
        group.create_array(name, shape=data.shape, dtype=data.dtype, chunks=chunks, compressors=ZstdCodec(level=3),
                           fill_value=0)[...] = data


def write_root_group(path: Path, attributes: dict[str, Any]) -> None:
    """The ``zarr.json`` of a root group whose subgroups were written by units (deterministic bytes)."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    meta = {"attributes": attributes, "zarr_format": 3, "consolidated_metadata": None, "node_type": "group"}
    (path / "zarr.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")

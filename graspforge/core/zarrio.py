"""Zarr v3 groups written with deterministic bytes (one chunk per array, zstd level 3) and read back.

A group's arrays are encoded together in one pass of zarr's event loop, into memory, and then written
as files: zarr's per-array round trips to its I/O thread, not the encoding, are what small arrays cost.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import numpy as np


def write_arrays(path: Path, arrays: dict[str, np.ndarray], attributes: dict[str, Any] | None = None) -> None:
    """Create (replacing) the group ``path`` holding one array per entry of ``arrays``, each one chunk."""
    import shutil

    import zarr
    from zarr.core.sync import sync

    store = zarr.storage.MemoryStore()
    files = sync(_encode(store, arrays, attributes or {}))
    path = Path(path)
    if path.exists():
        shutil.rmtree(path)
    for key, data in files.items():
        file = path / key
        file.parent.mkdir(parents=True, exist_ok=True)
        file.write_bytes(data)


async def _encode(store: Any, arrays: dict[str, np.ndarray], attributes: dict[str, Any]) -> dict[str, bytes]:
    """The files of the group (relative path -> bytes), encoded into the in-memory ``store``."""
    import zarr
    from zarr.codecs import ZstdCodec
    from zarr.core.buffer import default_buffer_prototype

    group = await zarr.api.asynchronous.open_group(store=store, mode="w", zarr_format=3)
    if attributes:
        await group.update_attributes(attributes)

    async def one(name: str, values: np.ndarray) -> None:
        data = np.ascontiguousarray(values)
        chunks = (max(data.shape[0], 1), *data.shape[1:]) if data.ndim else ()
        array = await group.create_array(name, shape=data.shape, dtype=data.dtype, chunks=chunks,
                                         compressors=ZstdCodec(level=3), fill_value=0)
        await array.setitem(Ellipsis, data)

    await asyncio.gather(*(one(name, values) for name, values in arrays.items()))
    prototype = default_buffer_prototype()
    return {key: (await store.get(key, prototype=prototype)).to_bytes() async for key in store.list()}


def read_arrays(path: Path, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The arrays ``names`` of the group ``path``, read together."""
    import zarr
    from zarr.core.sync import sync

    async def read() -> dict[str, np.ndarray]:
        group = await zarr.api.asynchronous.open_group(store=zarr.storage.LocalStore(Path(path), read_only=True),
                                                       mode="r")
        arrays = await asyncio.gather(*(group.getitem(name) for name in names))
        values = await asyncio.gather(*(a.getitem(Ellipsis) for a in arrays))
        return dict(zip(names, values))

    return sync(read())


def write_root_group(path: Path, attributes: dict[str, Any]) -> None:
    """The ``zarr.json`` of a root group whose subgroups were written by units (deterministic bytes)."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    meta = {"attributes": attributes, "zarr_format": 3, "consolidated_metadata": None, "node_type": "group"}
    (path / "zarr.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")

"""What every artifact kind shares: versioned Parquet schemas and the reader base class.

Each kind (``objects``, ``candidates``, ``grasps`` ...) has one module in this package that
holds its table schemas / Zarr layout and a reader. A reader is made from a published
``graspforge.store.workspace.Artifact``; on open it checks that the artifact is of the right stage and
that its schema versions are the ones this code reads, so a stale artifact fails at once with
a ``SchemaVersionError`` (exit 3) instead of a ``KeyError`` deep inside a unit of work.
Consumers ask the reader for data and never build paths into an artifact.
"""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pyarrow as pa

from graspforge.core.errors import InvalidInputError
from graspforge.store.workspace import Artifact

_TABLES: dict[str, pa.Schema] = {}


class SchemaVersionError(InvalidInputError):
    """An artifact was written with another schema version than this code reads."""


def versioned(name: str, version: int, fields: list[pa.Field]) -> pa.Schema:
    """A schema whose metadata names the table and its schema version (registered for audits)."""
    schema = pa.schema(fields, metadata={b"graspforge.table": name.encode(),
                                         b"graspforge.schema_version": str(version).encode()})
    _TABLES[name] = schema
    return schema


def table_version(schema: pa.Schema) -> int:
    """The schema version a table schema carries."""
    return int(schema.metadata[b"graspforge.schema_version"])


def registry() -> dict[str, pa.Schema]:
    """Every table schema of every artifact kind in this package (and any other ``versioned`` one), by name."""
    for module in pkgutil.iter_modules([str(Path(__file__).parent)]):
        importlib.import_module(f"graspforge.artifacts.{module.name}")
    return dict(_TABLES)


def fixed_size_lists(values: Any, list_type: pa.DataType) -> pa.FixedSizeListArray:
    """(M, n) ``values`` (an array or a list of rows) as a column of ``list_type`` (a ``pa.list_(type, n)``)."""
    flat = np.ascontiguousarray(values, dtype=list_type.value_type.to_pandas_dtype()).reshape(-1)
    return pa.FixedSizeListArray.from_arrays(pa.array(flat, type=list_type.value_type), list_type.list_size)


def write_table(path: Path, columns: dict[str, Any], schema: pa.Schema) -> int:
    """Write ``columns`` as one Parquet file cast to ``schema`` (deterministic bytes); return the row count."""
    import pyarrow.parquet as pq

    table = pa.table({f.name: columns[f.name] for f in schema}, schema=schema)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, compression="zstd", write_statistics=True)
    return table.num_rows


def read_table(path: Path, schema: pa.Schema, columns: list[str] | None = None, *, ref: str = "") -> pa.Table:
    """Read a Parquet file written with ``schema`` (its schema version checked; one-line errors)."""
    import pyarrow.parquet as pq

    where = f"{ref}: {path.name}" if ref else str(path)
    try:
        file_schema = pq.read_schema(path)
    except (OSError, ValueError) as exc:
        raise InvalidInputError(f"{where}: not a readable Parquet file ({exc})") from None
    meta = file_schema.metadata or {}
    name = schema.metadata[b"graspforge.table"].decode()
    found = meta.get(b"graspforge.schema_version", b"?").decode()
    if meta.get(b"graspforge.table", b"").decode() != name or found != str(table_version(schema)):
        raise SchemaVersionError(f"{where}: table {name} schema version {found}, this graspforge reads "
                                 f"{table_version(schema)}; rebuild the artifact")
    missing = [c for c in columns or [] if c not in file_schema.names]
    if missing:
        raise InvalidInputError(f"{where}: no column {missing[0]!r} in table {name}")
    try:
        return pq.read_table(path, columns=columns)
    except (OSError, ValueError) as exc:
        raise InvalidInputError(f"{where}: cannot read table {name} ({exc})") from None


def column_array(table: pa.Table, name: str) -> np.ndarray:
    """Column ``name`` of ``table`` as an array; fixed-size list columns as (rows, width)."""
    column = table.column(name).combine_chunks()
    if hasattr(column.type, "list_size"):
        return column.flatten().to_numpy(zero_copy_only=False).reshape(len(column), column.type.list_size)
    return column.to_numpy(zero_copy_only=False)


class ArtifactReader:
    """Base of the typed readers: one published artifact of stage ``stage``, checked on open.

    Subclasses set ``stage``, ``schema_version`` (the stage's, recorded in the manifest) and
    ``tables`` (the Parquet schemas the artifact holds, whose versions the manifest records).
    """

    stage: ClassVar[str]
    schema_version: ClassVar[int]
    tables: ClassVar[tuple[pa.Schema, ...]] = ()

    def __init__(self, artifact: Artifact) -> None:
        self.artifact = artifact
        if artifact.stage != self.stage:
            raise InvalidInputError(f"{artifact.ref}: expected a {self.stage} artifact, got stage {artifact.stage!r}")
        found = artifact.manifest.get("schema_version")
        if found != self.schema_version:
            raise SchemaVersionError(f"{artifact.ref}: schema version {found}, this graspforge reads "
                                     f"{self.schema_version}; rebuild it")
        recorded = artifact.manifest.get("tables", {})
        for schema in self.tables:
            name = schema.metadata[b"graspforge.table"].decode()
            if recorded.get(name) != table_version(schema):
                raise SchemaVersionError(f"{artifact.ref}: table {name} schema version {recorded.get(name)}, "
                                         f"this graspforge reads {table_version(schema)}; rebuild it")

    @property
    def ref(self) -> str:
        return self.artifact.ref

    @property
    def root(self) -> Path:
        return self.artifact.path

    def files(self, prefix: str, suffix: str) -> list[str]:
        """Artifact-relative paths of the data files under ``prefix`` ending in ``suffix``, sorted
        (from the manifest's file list)."""
        return sorted(rel for rel in self.artifact.manifest.get("files", {})
                      if rel.startswith(prefix) and rel.endswith(suffix))

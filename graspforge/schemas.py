"""Every Parquet table's schema, defined once, each carrying its name and schema version.

Columns are documented in ``docs/schemas.md`` (dtype, unit, frame). A table written by a
stage is always cast to its schema here, so readers (pyarrow, DuckDB) see the same types.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pyarrow as pa


_TABLES: dict[str, pa.Schema] = {}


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
    """Every table schema defined with ``versioned``, by table name."""
    return dict(_TABLES)


def write_table(path: Path, columns: dict[str, Any], schema: pa.Schema) -> int:
    """Write ``columns`` as one Parquet file cast to ``schema`` (deterministic bytes); return the row count."""
    import pyarrow.parquet as pq

    table = pa.table({f.name: columns[f.name] for f in schema}, schema=schema)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, compression="zstd", write_statistics=True)
    return table.num_rows

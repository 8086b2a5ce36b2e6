"""Dataset audits over the artifact store: integrity, lineage and differences between versions."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from graspforge.store.workspace import (
    MANIFEST,
    MANIFEST_FORMAT,
    Artifact,
    Workspace,
    artifact_id,
    content_hash,
    sha256_file,
)


@dataclass
class AuditReport:
    """Problems found in one artifact (empty means it passed) and how much was checked."""

    artifact: Artifact
    problems: list[str] = field(default_factory=list)
    files_checked: int = 0
    bytes_checked: int = 0

    @property
    def ok(self) -> bool:
        return not self.problems


def audit(workspace: Workspace, artifact: Artifact) -> AuditReport:
    """Re-hash every file and check schema versions, the id and the lineage of one artifact."""
    report = AuditReport(artifact)
    m = artifact.manifest
    p = report.problems
    if m.get("format") != MANIFEST_FORMAT:
        p.append(f"{MANIFEST}: unknown format {m.get('format')!r}")
    if artifact.path.name != m.get("id") or artifact.path.parent.name != m.get("stage"):
        p.append(f"{MANIFEST}: id/stage {m.get('stage')}:{m.get('id')} do not match its folder {artifact.path}")
    expected_id = artifact_id(m["stage"], m["schema_version"], m.get("identity_params", {}), m.get("inputs", {}),
                              m.get("input_files", {}))
    if expected_id != m.get("id"):
        p.append(f"{MANIFEST}: id {m.get('id')} does not match its parameters and inputs (expected {expected_id})")
    files: dict[str, dict[str, Any]] = m.get("files", {})
    on_disk = {path.relative_to(artifact.path).as_posix() for path in artifact.path.rglob("*") if path.is_file()}
    on_disk.discard(MANIFEST)
    for rel in sorted(on_disk - set(files)):
        p.append(f"{rel}: file not listed in the manifest")
    for rel, info in sorted(files.items()):
        path = artifact.path / rel
        if not path.is_file():
            p.append(f"{rel}: missing")
            continue
        size = path.stat().st_size
        report.files_checked += 1
        report.bytes_checked += size
        if size != info["bytes"] or sha256_file(path) != info["sha256"]:
            p.append(f"{rel}: content hash mismatch (file changed since it was published)")
    if content_hash(files) != m.get("content_hash"):
        p.append(f"{MANIFEST}: content_hash does not match the listed files")
    p.extend(_check_tables(artifact))
    for name, input_id in sorted(m.get("inputs", {}).items()):
        if not _find_by_id(workspace, input_id):
            p.append(f"input {name} ({input_id}): not in workspace {workspace.root}")
    return report


def _check_tables(artifact: Artifact) -> list[str]:
    """Every Parquet file's table name and schema version match the manifest and the code."""
    import pyarrow.parquet as pq

    from graspforge.artifacts.base import registry

    problems = []
    known = registry()
    for path in sorted(artifact.path.rglob("*.parquet")):
        rel = path.relative_to(artifact.path).as_posix()
        try:
            schema = pq.read_schema(path)
        except Exception as exc:  # unreadable Parquet of any kind
            problems.append(f"{rel}: not a readable Parquet file ({exc})")
            continue
        meta = schema.metadata or {}
        table = meta.get(b"graspforge.table", b"").decode()
        version = meta.get(b"graspforge.schema_version", b"").decode()
        if table not in known:
            problems.append(f"{rel}: unknown table {table!r}")
            continue
        expected = known[table]
        if version != expected.metadata[b"graspforge.schema_version"].decode():
            problems.append(f"{rel}: table {table} schema version {version}, code expects "
                            f"{expected.metadata[b'graspforge.schema_version'].decode()}")
        elif not schema.remove_metadata().equals(expected.remove_metadata()):
            problems.append(f"{rel}: columns differ from the {table} schema")
    return problems


def _find_by_id(workspace: Workspace, artifact_id_: str) -> Artifact | None:
    for stage in workspace.stages():
        found = workspace.find(stage, artifact_id_)
        if found is not None:
            return found
    return None


@dataclass
class LineageNode:
    """An artifact and the artifacts it was built from (``artifact`` is None if missing)."""

    name: str
    artifact_id: str
    artifact: Artifact | None
    inputs: list[LineageNode]


def lineage(workspace: Workspace, artifact: Artifact, name: str = "") -> LineageNode:
    """The tree of inputs of an artifact, down to the stages that read only files."""
    children = []
    for input_name, input_id in sorted(artifact.inputs.items()):
        found = _find_by_id(workspace, input_id)
        children.append(lineage(workspace, found, input_name) if found else LineageNode(input_name, input_id, None, []))
    return LineageNode(name or artifact.stage, artifact.id, artifact, children)


def flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    """``{"a.b": 1}`` from ``{"a": {"b": 1}}``."""
    if isinstance(data, dict):
        out: dict[str, Any] = {}
        for k, v in data.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: data}


@dataclass
class Difference:
    section: str  # params, inputs, input_files, counts, schema
    key: str
    a: Any
    b: Any


def diff(a: Artifact, b: Artifact) -> list[Difference]:
    """What differs between two artifacts: schema, content (results, not measurements), parameters, inputs,
    input files and counts."""
    out = []
    if a.stage != b.stage:
        out.append(Difference("stage", "stage", a.stage, b.stage))
    if a.manifest["schema_version"] != b.manifest["schema_version"]:
        out.append(Difference("schema", "schema_version", a.manifest["schema_version"], b.manifest["schema_version"]))
    if a.manifest.get("content_hash") != b.manifest.get("content_hash"):
        out.append(Difference("content", "content_hash", a.manifest.get("content_hash"),
                              b.manifest.get("content_hash")))
    sections = {
        "params": (a.params, b.params),
        "inputs": (a.inputs, b.inputs),
        "input_files": (_by_name(a.manifest.get("input_files", {})), _by_name(b.manifest.get("input_files", {}))),
        "counts": (a.counts, b.counts),
    }
    for section, (da, db) in sections.items():
        fa, fb = flatten(da), flatten(db)
        for key in sorted(set(fa) | set(fb)):
            if fa.get(key) != fb.get(key):
                out.append(Difference(section, key, fa.get(key, "—"), fb.get(key, "—")))
    return out


def _by_name(files: dict[str, str]) -> dict[str, str]:
    return {Path(k).name: v[:12] for k, v in files.items()}

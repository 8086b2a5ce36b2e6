"""The artifact store: immutable, content-hashed, versioned stage outputs in a workspace.

Layout of a workspace::

    <workspace>/<stage>/<artifact-id>/            a published artifact (manifest.json + data)
    <workspace>/.staging/<stage>/<artifact-id>/   work in progress; never read as an artifact
        .units/<unit>.json                        a committed unit of work (its files and hashes)
        .units/<unit>.failed                      a unit that raised (its one-line error)
    <workspace>/.locks/                           publish locks (fcntl)
    <workspace>/.cache/                           caches shared across artifacts (e.g. coacd)

A unit of work writes its files into a private temporary directory, then ``commit_unit``
moves them into the staging directory and writes the unit's marker last. A unit is done
exactly when its marker exists, so a killed run redoes only units without a marker, and
since units are deterministic, a redone unit rewrites identical bytes. Publishing writes
``manifest.json`` and renames the whole staging directory into place in one ``rename``:
a reader sees either no artifact or a complete one. Two runs on one workspace are safe:
unit commits are idempotent and publishing holds an exclusive lock.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import socket
import subprocess
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from graspforge import __version__
from graspforge.core.errors import ArtifactNotFoundError, InvalidInputError

MANIFEST = "manifest.json"
MANIFEST_FORMAT = "graspforge.artifact/1"
UNITS_DIR = ".units"
#: An artifact's folder of what was measured about its run (timings, CPU seconds): listed and hashed in the
#: manifest like any file, audited, but left out of the content hash, so two runs of the same inputs that
#: took different times have equal content (docs/schemas.md "Measurements").
MEASUREMENTS_DIR = "measurements"
_HASH_CHUNK = 1 << 20


def sha256_file(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(_HASH_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def canonical_json(data: Any) -> str:
    """JSON with sorted keys and no whitespace: the form that is hashed."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)


def artifact_id(stage: str, schema_version: int, params: dict[str, Any], inputs: dict[str, str],
                input_files: dict[str, str]) -> str:
    """Deterministic id of a stage run: hash of (stage, schema version, params, input ids, input files).

    ``input_files`` maps each file's name relative to the first input file's folder (so the id
    does not depend on where a checkout lives, but does on which file holds which content) to
    its sha256.
    """
    payload = {
        "stage": stage,
        "schema_version": schema_version,
        "params": params,
        "inputs": inputs,
        "input_files": sorted(input_files.items()),
    }
    return hashlib.sha256(canonical_json(payload).encode()).hexdigest()[:16]


def content_hash(files: dict[str, dict[str, Any]]) -> str:
    """One hash over every result file's path and hash (the manifest and ``MEASUREMENTS_DIR`` excluded)."""
    results = {k: v["sha256"] for k, v in sorted(files.items()) if not is_measurement(k)}
    return hashlib.sha256(canonical_json(results).encode()).hexdigest()


def is_measurement(relative_path: str) -> bool:
    """Whether an artifact file (its path relative to the artifact folder) is a measurement, not a result."""
    return relative_path.startswith(MEASUREMENTS_DIR + "/")


def hash_tree(root: Path, known: dict[str, dict[str, Any]] | None = None) -> dict[str, dict[str, Any]]:
    """``{relative path: {sha256, bytes}}`` of every data file under ``root``.

    The manifest and top-level dot entries (unit markers, the run plan) are bookkeeping, not
    data, and are excluded. Files in ``known`` (hashed when their unit was committed) are not
    read again.
    """
    known = known or {}
    out: dict[str, dict[str, Any]] = {}
    for path in sorted(root.rglob("*")):
        if not path.is_file():
            continue
        rel = path.relative_to(root).as_posix()
        if rel == MANIFEST or rel.startswith("."):
            continue
        out[rel] = known.get(rel) or {"sha256": sha256_file(path), "bytes": path.stat().st_size}
    return out


def git_commit() -> str | None:
    """The graspforge source tree's git commit, when it is a git checkout."""
    src = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


@dataclass(frozen=True)
class Artifact:
    """A published artifact: its directory and its manifest."""

    path: Path
    manifest: dict[str, Any]

    @property
    def id(self) -> str:
        return self.manifest["id"]

    @property
    def stage(self) -> str:
        return self.manifest["stage"]

    @property
    def params(self) -> dict[str, Any]:
        return self.manifest["params"]

    @property
    def inputs(self) -> dict[str, str]:
        return self.manifest["inputs"]

    @property
    def counts(self) -> dict[str, Any]:
        return self.manifest.get("counts", {})

    @property
    def ref(self) -> str:
        return f"{self.stage}:{self.id}"

    @classmethod
    def load(cls, path: Path) -> Artifact:
        try:
            manifest = json.loads((path / MANIFEST).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ArtifactNotFoundError(f"{path}: not a readable artifact ({exc})") from None
        return cls(path=path, manifest=manifest)


@dataclass(frozen=True)
class UnitRecord:
    """What a committed unit left: its files (with hashes) and the counts/metadata it returned."""

    key: str
    files: dict[str, dict[str, Any]]
    result: dict[str, Any]
    elapsed_s: float = 0.0


PLAN_FILE = ".plan.json"


@contextlib.contextmanager
def file_lock(path: Path, shared: bool = False) -> Iterator[None]:
    """An inter-process ``fcntl`` lock on ``path`` (exclusive, or shared) held for the block."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_SH if shared else fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


class Staging:
    """The staging directory of one artifact under construction.

    ``<workspace>/.staging/<stage>/<id>/``; its units' temporaries live outside it, in
    ``<workspace>/.staging/.tmp/<stage>-<id>/``, and its lock is ``<workspace>/.locks/<stage>-<id>.lock``
    (held shared by unit commits, exclusively by publishing).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.units_dir = path / UNITS_DIR
        root, name = path.parents[2], f"{path.parent.name}-{path.name}"
        self.tmp_root = root / ".staging" / ".tmp" / name
        self.lock_path = root / ".locks" / f"{name}.lock"

    def unit_marker(self, key: str) -> Path:
        return self.units_dir / f"{key}.json"

    def is_done(self, key: str) -> bool:
        return self.unit_marker(key).exists()

    def done_units(self) -> set[str]:
        if not self.units_dir.exists():
            return set()
        return {p.name[: -len(".json")] for p in self.units_dir.glob("*.json")}

    def failed_units(self) -> dict[str, str]:
        if not self.units_dir.exists():
            return {}
        return {p.name[: -len(".failed")]: p.read_text().strip() for p in self.units_dir.glob("*.failed")}

    @contextlib.contextmanager
    def unit_dir(self, key: str) -> Iterator[Path]:
        """A private temporary directory for one attempt at a unit (removed afterwards).

        It lives outside the staging folder, so publishing (by this or another run) never
        touches an attempt in progress; the shared parent goes once its last attempt ends.
        """
        while True:
            # Another attempt's end may remove the emptied parent at any moment: between our mkdir
            # and tmp's (FileNotFoundError), or inside mkdir(exist_ok=True) itself, which raises
            # FileExistsError when the folder it found existing is gone by its is_dir() check.
            tmp = self.tmp_root / f"{key}.{uuid.uuid4().hex[:8]}"
            try:
                self.tmp_root.mkdir(parents=True, exist_ok=True)
                tmp.mkdir()
                break
            except (FileNotFoundError, FileExistsError):
                continue
        try:
            yield tmp
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
            with contextlib.suppress(OSError):
                self.tmp_root.rmdir()

    def commit_unit(self, key: str, tmp: Path, result: dict[str, Any], elapsed_s: float = 0.0) -> UnitRecord:
        """Move a finished unit's files into place, then write its marker (the commit point).

        If another run published the artifact meanwhile (the run plan is gone), the unit's
        files are dropped: the published artifact already holds the same bytes.
        """
        files = hash_tree(tmp)
        record = UnitRecord(key=key, files=files, result=result, elapsed_s=elapsed_s)
        with file_lock(self.lock_path, shared=True):
            if not (self.path / PLAN_FILE).exists():
                return record
            for rel in files:
                dest = self.path / rel
                dest.parent.mkdir(parents=True, exist_ok=True)
                os.replace(tmp / rel, dest)
            marker = {"files": files, "result": result, "elapsed_s": round(elapsed_s, 4)}
            atomic_write_text(self.unit_marker(key), canonical_json(marker))
            (self.units_dir / f"{key}.failed").unlink(missing_ok=True)
        return record

    def fail_unit(self, key: str, message: str) -> None:
        with file_lock(self.lock_path, shared=True):
            if (self.path / PLAN_FILE).exists():
                atomic_write_text(self.units_dir / f"{key}.failed", message.replace("\n", " ") + "\n")

    def unit_records(self, keys: list[str]) -> dict[str, UnitRecord]:
        out = {}
        for key in keys:
            data = json.loads(self.unit_marker(key).read_text())
            out[key] = UnitRecord(key=key, files=data["files"], result=data["result"],
                                  elapsed_s=data.get("elapsed_s", 0.0))
        return out


def atomic_write_text(path: Path, text: str) -> None:
    """Write a file so that readers see the old content or the new, never a part."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


class Workspace:
    """A directory of artifacts, one folder per stage."""

    def __init__(self, root: str | Path) -> None:
        root_str = str(root)
        if "://" in root_str:
            raise InvalidInputError(f"workspace {root_str}: only local paths are supported")
        self.root = Path(root).expanduser().resolve()

    # -- paths --------------------------------------------------------------------------------
    def artifact_path(self, stage: str, artifact_id: str) -> Path:
        return self.root / stage / artifact_id

    def staging(self, stage: str, artifact_id: str) -> Staging:
        return Staging(self.root / ".staging" / stage / artifact_id)

    @property
    def cache_dir(self) -> Path:
        return self.root / ".cache"


    # -- reading ------------------------------------------------------------------------------
    def stages(self) -> list[str]:
        if not self.root.exists():
            return []
        return sorted(p.name for p in self.root.iterdir() if p.is_dir() and not p.name.startswith("."))

    def artifacts(self, stage: str | None = None) -> list[Artifact]:
        """Published artifacts, oldest first."""
        out = []
        for st in [stage] if stage else self.stages():
            folder = self.root / st
            if not folder.is_dir():
                continue
            for path in folder.iterdir():
                if (path / MANIFEST).is_file():
                    out.append(Artifact.load(path))
        return sorted(out, key=lambda a: (a.manifest.get("created", ""), a.id))

    def find(self, stage: str, artifact_id: str) -> Artifact | None:
        path = self.artifact_path(stage, artifact_id)
        return Artifact.load(path) if (path / MANIFEST).is_file() else None

    def resolve(self, ref: str) -> Artifact:
        """An artifact named by its id, a unique id prefix, ``STAGE:latest`` or ``STAGE:ID-PREFIX``."""
        ref = ref.strip()
        stage, _, key = ref.rpartition(":") if ":" in ref else ("", "", ref)
        candidates = self.artifacts(stage or None)
        if stage and not candidates:
            raise ArtifactNotFoundError(f"{ref}: no {stage!r} artifact in workspace {self.root}")
        if key == "latest":
            if not stage:
                raise ArtifactNotFoundError(f"{ref}: 'latest' needs a stage, e.g. objects:latest")
            return candidates[-1]
        matches = [a for a in candidates if a.id.startswith(key)] if key else []
        if not matches:
            raise ArtifactNotFoundError(f"{ref}: no artifact matches in workspace {self.root}")
        if len(matches) > 1:
            ids = ", ".join(f"{a.stage}:{a.id}" for a in matches[:5])
            raise ArtifactNotFoundError(f"{ref}: ambiguous prefix, matches {ids}")
        return matches[0]

    # -- publishing ---------------------------------------------------------------------------
    def publish(self, staging: Staging, manifest: dict[str, Any], replace: bool = False) -> Artifact:
        """Write the manifest and move the staging directory into place atomically."""
        stage, aid = manifest["stage"], manifest["id"]
        final = self.artifact_path(stage, aid)
        for entry in staging.path.iterdir():  # bookkeeping: unit markers, the run plan
            if entry.name.startswith("."):
                shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
        (staging.path / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists():
            if not replace:
                shutil.rmtree(staging.path)
                return Artifact.load(final)
            trash = self.root / ".staging" / ".trash" / f"{stage}-{aid}-{uuid.uuid4().hex[:8]}"
            trash.parent.mkdir(parents=True, exist_ok=True)
            os.rename(final, trash)
            os.rename(staging.path, final)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.rename(staging.path, final)
        return Artifact.load(final)


def build_manifest(
    *,
    stage: str,
    schema_version: int,
    artifact_id_: str,
    params: dict[str, Any],
    identity_params: dict[str, Any],
    inputs: dict[str, str],
    input_files: dict[str, str],
    seed: int | None,
    files: dict[str, dict[str, Any]],
    counts: dict[str, Any],
    summary: dict[str, Any],
    tables: dict[str, int],
    units: int,
    unit_seconds: float,
    work_items: int,
    work_item: str,
    started: float,
) -> dict[str, Any]:
    """The manifest of an artifact about to be published."""
    return {
        "format": MANIFEST_FORMAT,
        "stage": stage,
        "schema_version": schema_version,
        "id": artifact_id_,
        "params": params,
        "identity_params": identity_params,
        "inputs": inputs,
        "input_files": input_files,
        "seed": seed,
        "graspforge_version": __version__,
        "git_commit": git_commit(),
        "created": datetime.now(timezone.utc).isoformat(timespec="microseconds"),
        "host": socket.gethostname(),
        "duration_s": round(time.time() - started, 3),
        "units": units,
        "unit_seconds": round(unit_seconds, 3),
        "work_items": work_items,
        "work_item": work_item,
        "counts": counts,
        "summary": summary,
        "tables": tables,
        "files": files,
        "content_hash": content_hash(files),
    }

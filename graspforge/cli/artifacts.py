"""``graspforge artifacts ...`` and ``graspforge status``: inspect, audit and commit artifacts."""

from __future__ import annotations

import json
from typing import Annotated, Any

import typer
from rich.table import Table
from rich.tree import Tree

from graspforge.cli.app import app
from graspforge.cli.common import workspace
from graspforge.core.console import console
from graspforge.core.errors import IntegrityError, StageFailedError
from graspforge.orchestration.audit import audit, diff, flatten, lineage
from graspforge.orchestration.runner import commit_artifact, replan, staging_status
from graspforge.stages import STAGES, get_stage
from graspforge.store.workspace import Artifact

artifacts_app = typer.Typer(help="List, show, audit, compare and commit artifacts.", no_args_is_help=True)
app.add_typer(artifacts_app, name="artifacts")

RefArg = Annotated[str, typer.Argument(help="Artifact id, unique id prefix, STAGE:latest or STAGE:ID-PREFIX.")]


def _size(artifact: Artifact) -> int:
    return sum(f["bytes"] for f in artifact.manifest.get("files", {}).values())


def _human_bytes(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if n < 1024 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"


def _short_counts(counts: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in counts.items() if not isinstance(v, (dict, list)))


@artifacts_app.command("list")
def list_cmd(stage: Annotated[str | None, typer.Argument(help="Only this stage.")] = None) -> None:
    """List published artifacts, oldest first."""
    table = Table("stage", "id", "created", "size", "counts", box=None)
    for a in workspace().artifacts(stage):
        table.add_row(a.stage, a.id, a.manifest.get("created", ""), _human_bytes(_size(a)), _short_counts(a.counts))
    console.print(table)


@artifacts_app.command("show")
def show_cmd(
    ref: RefArg, as_json: Annotated[bool, typer.Option("--json", help="Print the raw manifest.")] = False
) -> None:
    """Print an artifact's manifest in a readable form."""
    a = workspace().resolve(ref)
    m = a.manifest
    if as_json:
        typer.echo(json.dumps(m, indent=2, sort_keys=True))
        return
    head = Table(box=None, show_header=False)
    for key in ("stage", "id", "schema_version", "created", "host", "graspforge_version", "git_commit", "seed",
                "duration_s", "unit_seconds", "units", "content_hash"):
        head.add_row(f"[bold]{key}", str(m.get(key)))
    head.add_row("[bold]path", str(a.path))
    head.add_row("[bold]size", f"{_human_bytes(_size(a))} in {len(m.get('files', {}))} files")
    console.print(head)
    _print_mapping("inputs", m.get("inputs", {}))
    _print_mapping("input files", {k: v[:16] for k, v in m.get("input_files", {}).items()})
    _print_mapping("parameters", flatten(m.get("params", {})))
    _print_mapping("counts", flatten(m.get("counts", {})))
    if m.get("tables"):
        _print_mapping("tables (schema versions)", m["tables"])
    if m.get("summary") and a.stage in STAGES:
        renderable = get_stage(a.stage).render_summary(m)
        if renderable is not None:
            console.print(renderable)


def _print_mapping(title: str, data: dict[str, Any]) -> None:
    if not data:
        return
    table = Table(title=title, title_justify="left", box=None, show_header=False)
    for k, v in data.items():
        table.add_row(str(k), str(v))
    console.print(table)


@artifacts_app.command("lineage")
def lineage_cmd(ref: RefArg) -> None:
    """Print the tree of inputs an artifact was built from."""
    ws = workspace()
    root = lineage(ws, ws.resolve(ref))

    def label(node: Any) -> str:
        if node.artifact is None:
            return f"{node.name}: [red]{node.artifact_id} (missing)[/red]"
        files = ", ".join(k.rsplit("/", 1)[-1] for k in node.artifact.manifest.get("input_files", {}))
        extra = f"  files: {files}" if files else ""
        return (
            f"{node.name}: {node.artifact.stage}:{node.artifact_id}  ({node.artifact.manifest.get('created')}){extra}"
        )

    def add(tree: Tree, node: Any) -> None:
        for child in node.inputs:
            add(tree.add(label(child)), child)

    tree = Tree(label(root))
    add(tree, root)
    console.print(tree)


@artifacts_app.command("audit")
def audit_cmd(ref: RefArg) -> None:
    """Re-hash every file and check schema and lineage; exit 5 on any problem."""
    ws = workspace()
    report = audit(ws, ws.resolve(ref))
    for problem in report.problems:
        console.print(f"[red]FAIL[/red] {report.artifact.ref}: {problem}")
    if not report.ok:
        raise IntegrityError(f"{report.artifact.ref}: {len(report.problems)} problem(s) found")
    console.print(f"{report.artifact.ref} OK: {report.files_checked} files, "
                  f"{_human_bytes(report.bytes_checked)} re-hashed, schema and lineage checked")


@artifacts_app.command("diff")
def diff_cmd(a: RefArg, b: RefArg) -> None:
    """What differs between two artifacts (content, parameters, inputs, counts)."""
    ws = workspace()
    left, right = ws.resolve(a), ws.resolve(b)
    rows = diff(left, right)
    if not rows:
        console.print(f"{left.ref} and {right.ref}: identical (same content, parameters, inputs and counts)")
        return
    table = Table("section", "key", left.ref, right.ref, box=None)
    for d in rows:
        table.add_row(d.section, d.key, str(d.a), str(d.b))
    console.print(table)


@artifacts_app.command("commit")
def commit_cmd(ref: Annotated[str, typer.Argument(help="STAGE:ID of a run whose shards are all done.")]) -> None:
    """Publish a sharded run once all its units are committed."""
    stage, _, aid = ref.partition(":")
    ws = workspace()
    matches = [s for s in staging_status(ws) if s.stage == stage and s.artifact_id.startswith(aid)]
    if len(matches) != 1:
        found = ws.find(stage, aid) if aid else None
        if found:
            console.print(f"{found.ref} already published")
            return
        raise StageFailedError(f"{ref}: no single staged run matches (see graspforge status)")
    plan = replan(ws, stage, matches[0].artifact_id)
    artifact = commit_artifact(plan, ws)
    console.print(f"{artifact.ref} published: {_short_counts(artifact.counts)}")


@artifacts_app.command("status")
def status_cmd() -> None:
    """List unpublished runs: units done, failed and missing, and which shards to resubmit."""
    rows = staging_status(workspace())
    if not rows:
        console.print("no unpublished runs")
        return
    table = Table("run", "done", "failed", "missing", "resubmit shards", box=None)
    for s in rows:
        shards = ",".join(map(str, s.missing_shards)) if s.shard_count else "—"
        table.add_row(f"{s.stage}:{s.artifact_id}", f"{s.done}/{s.total}", str(len(s.failed)), str(len(s.missing)),
                      f"{shards} of {s.shard_count}" if s.shard_count else shards)
    console.print(table)
    for s in rows:
        for unit, err in list(s.failed.items())[:5]:
            console.print(f"  {s.stage}:{s.artifact_id} failed unit {unit}: {err}")


app.command("status", help="List unpublished runs and their missing or failed shards (artifacts status).")(status_cmd)

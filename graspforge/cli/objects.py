"""``graspforge objects``: build the object library; ``objects show``: picture one object."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from graspforge.cli.app import app
from graspforge.cli.common import (
    ConfigOpt,
    ExecutorOpt,
    ForceOpt,
    SchedulerOpt,
    SetOpt,
    WorkersOpt,
    build_config,
    run_and_report,
    workspace,
)
from graspforge.console import console

objects_app = typer.Typer(
    help="Build the validated object library from objects_manifest.yaml (or show one object).",
    invoke_without_command=True,
)
app.add_typer(objects_app, name="objects")


@objects_app.callback()
def objects_cmd(
    ctx: typer.Context,
    manifest: Annotated[Optional[Path], typer.Option("--manifest", "-m", help="Object manifest YAML.",
                                                     show_default="objects_manifest.yaml")] = None,
    surface_samples: Annotated[Optional[int], typer.Option(help="Surface samples with normals per object.")] = None,
    seed: Annotated[Optional[int], typer.Option(help="Seed of the surface sampling.")] = None,
    skip_invalid: Annotated[Optional[bool], typer.Option(
        "--skip-invalid", help="Build every object that can be built; list the refused ones with their reasons in "
        "the artifact's refused.parquet and exit 0 with a warning (default: stop at the first invalid object, exit 3).",
        show_default=False)] = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
    force: ForceOpt = False,
    executor: ExecutorOpt = "local",
    workers: WorkersOpt = 0,
    scheduler: SchedulerOpt = None,
) -> None:
    """Build the object library (one unit of work per object, in parallel)."""
    if ctx.invoked_subcommand is not None:
        return
    cfg = build_config("objects", config, set_, {
        "manifest": str(manifest) if manifest else None,
        "surface_samples": surface_samples,
        "seed": seed,
        "skip_invalid": skip_invalid,
    })
    run_and_report("objects", cfg, force=force, executor=executor, workers=workers, scheduler=scheduler)


@objects_app.command("show")
def show_cmd(
    object_id: Annotated[str, typer.Argument(help="Object id.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="PNG file to write.")],
    artifact: Annotated[str, typer.Option("--artifact", help="Objects artifact.")] = "objects:latest",
) -> None:
    """Render one object with its affordance box (MuJoCo offscreen, EGL) to a PNG."""
    from graspforge.objectlib.show import render_object_png
    from graspforge.artifacts.objects import ObjectsReader

    render_object_png(ObjectsReader(workspace().resolve(artifact)).object(object_id), out)
    console.print(f"wrote {out}")

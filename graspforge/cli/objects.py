"""``graspforge objects show``: picture one object (``graspforge objects`` itself is generated)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from graspforge.cli.common import workspace
from graspforge.cli.stages import stage_group
from graspforge.core.console import console

objects_app = stage_group("objects")


@objects_app.command("show")
def show_cmd(
    object_id: Annotated[str, typer.Argument(help="Object id.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="PNG file to write.")],
    artifact: Annotated[str, typer.Option("--artifact", help="Objects artifact.")] = "objects:latest",
) -> None:
    """Render one object with its affordance box (MuJoCo offscreen, EGL) to a PNG."""
    from graspforge.artifacts.objects import ObjectsReader
    from graspforge.objectlib.show import render_object_png

    render_object_png(ObjectsReader(workspace().resolve(artifact)).object(object_id), out)
    console.print(f"wrote {out}")

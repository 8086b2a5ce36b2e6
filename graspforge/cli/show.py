"""``graspforge show``: pictures of artifacts (``show scene``: one rendered view of a scene)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from graspforge.cli.app import app
from graspforge.cli.common import workspace
from graspforge.core.console import console
from graspforge.core.errors import InvalidInputError

show_app = typer.Typer(help="Draw pictures of artifacts: a scene view's image, depth and cloud.", no_args_is_help=True)
app.add_typer(show_app, name="show")


@show_app.command("scene")
def scene_cmd(
    scene_id: Annotated[str, typer.Argument(help="Scene id, e.g. train_00000.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="PNG file to write.")],
    view: Annotated[int, typer.Option("--view", "-k", help="View index.")] = 0,
    color: Annotated[str, typer.Option("--color", help=(
        "Colour the cloud by: object | normal | affordance | graspness:TYPE (labels: green positive, "
        "red negative, grey unknown)."))] = "object",
    artifact: Annotated[str, typer.Option("--artifact", help="Render artifact.")] = "render:latest",
    labels: Annotated[str, typer.Option("--labels", help="Label artifact (for affordance, graspness).")
                      ] = "label:latest",
) -> None:
    """Draw one view of a rendered scene: its RGB image, depth and point cloud coloured by object or label."""
    from graspforge.artifacts.views import ViewsReader
    from graspforge.scene.camera import Intrinsics
    from graspforge.scene.picture import cloud_image, write_view_picture

    ws = workspace()
    reader = ViewsReader(ws.resolve(artifact))
    row = reader.view(scene_id, view)
    intrinsics = Intrinsics(row["width"], row["height"], row["fx"], row["fy"], row["cx"], row["cy"])
    cloud = reader.cloud(scene_id, view)
    colors = _cloud_colors(color, cloud, labels, scene_id, view)
    cloud_rgb = cloud_image(cloud, intrinsics, row["target_m"], row["radius_m"], row["elevation_deg"],
                            row["azimuth_deg"], colors)
    caption = (f"{scene_id} view {view}: r {row['radius_m']:.2f} m, elevation {row['elevation_deg']:.0f} deg, "
               f"roll {row['roll_deg']:.0f} deg | depth | {row['n_points']:,} points by {color}")
    write_view_picture(out, reader.rgb(scene_id, view), reader.depth_m(scene_id, view), cloud_rgb, caption)
    console.print(f"wrote {out}")


def _cloud_colors(color: str, cloud, labels_ref: str, scene_id: str, view: int):
    """(N, 3) uint8 colours of the cloud's points for ``--color``."""
    from graspforge.scene.picture import COLOR_MODES, label_colors, normal_colors, tristate_colors

    if color == "object":
        return label_colors(cloud.labels)
    if color == "normal":
        return normal_colors(cloud.normals)
    kind, _, grasp_type = color.partition(":")
    if kind not in ("affordance", "graspness") or (kind == "graspness") != bool(grasp_type):
        raise InvalidInputError(f"--color {color!r}: expected one of {' | '.join(COLOR_MODES)}")
    from graspforge.artifacts.labels import LabelsReader

    reader = LabelsReader(workspace().resolve(labels_ref))
    point_labels = reader.view(scene_id, view)
    if kind == "affordance":
        return tristate_colors(point_labels.affordance)
    names = reader.grasp_types
    if grasp_type not in names:
        raise InvalidInputError(f"--color {color!r}: unknown grasp type (known: {', '.join(names)})")
    return tristate_colors(point_labels.graspness[:, names.index(grasp_type)])


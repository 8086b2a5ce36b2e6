"""``graspforge hand``: inspect, export and render the hand model."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.table import Table

from graspforge.cli.app import app
from graspforge.core.console import console
from graspforge.core.errors import InvalidInputError

hand_app = typer.Typer(help="Inspect the hand model: joints, grasp types, MJCF export, renders.", no_args_is_help=True)
app.add_typer(hand_app, name="hand")

HandOpt = Annotated[str, typer.Option("--hand", help="Hand spec name or YAML path.")]


def _writable(path: Path) -> Path:
    if not path.parent.exists() or path.is_dir():
        raise InvalidInputError(f"{path}: cannot write (parent directory missing or path is a directory)")
    return path


@hand_app.command("info")
def info(hand: HandOpt = "hit_dlr2") -> None:
    """Print the joints, limits, actuation, DoF and grasp types."""
    from graspforge.hand import load_hand

    spec = load_hand(hand)
    table = Table(title=f"{spec.name}: {spec.n_joints} joints, {spec.n_dof} actuated DoF")
    for col in ("joint", "lower (deg)", "upper (deg)", "actuator"):
        table.add_column(col)
    for j, act in zip(spec.joints, spec.actuated.values()):
        table.add_row(j.name, f"{np.rad2deg(j.lower):.1f}", f"{np.rad2deg(j.upper):.1f}", act)
    console.print(table)
    types = Table(title="grasp types (close pose, deg, thumb first)")
    types.add_column("type")
    types.add_column("close")
    types.add_column("contact links")
    for g in spec.grasp_types:
        types.add_row(g.name, " ".join(f"{v:.0f}" for v in np.rad2deg(g.close)), ", ".join(g.contact_links))
    console.print(types)


@hand_app.command("mjcf")
def mjcf(out: Annotated[Path, typer.Option("--out", help="Output MJCF file.")], hand: HandOpt = "hit_dlr2") -> None:
    """Export the hand as MJCF (open it with `python -m mujoco.viewer --mjcf FILE`)."""
    from graspforge.hand import load_hand
    from graspforge.sim.builder import ModelBuilder

    builder = ModelBuilder(hand)
    builder.add_hand(load_hand(hand))
    xml = builder.spec.to_xml()
    try:
        _writable(out).write_text(xml)
    except OSError as exc:
        raise InvalidInputError(f"{out}: cannot write: {exc.strerror or exc}") from exc
    console.print(f"wrote {out}")


@hand_app.command("show")
def show(
    type_: Annotated[str, typer.Option("--type", help="Grasp type.")],
    out: Annotated[Path, typer.Option("--out", help="Output PNG file.")],
    hand: HandOpt = "hit_dlr2",
    size: Annotated[int, typer.Option(help="Height of each view in pixels.")] = 360,
) -> None:
    """Render a grasp type's open and close pose side by side to a PNG."""
    from graspforge.sim import snapshot

    # isort: split
    import mujoco

    from graspforge.hand import HandIndex, load_hand
    from graspforge.sim.builder import ModelBuilder

    spec = load_hand(hand)
    grasp = spec.grasp_type(type_)
    _writable(out)
    builder = ModelBuilder(hand)
    builder.add_hand(spec)
    model = builder.compile()
    data = mujoco.MjData(model)
    index = HandIndex.from_model(spec, model)
    views = []
    for theta in (grasp.open, grasp.close):
        index.set_hand(model, data, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), spec.couple(theta))
        mujoco.mj_forward(model, data)
        views.append(snapshot.render_rgb(model, data, lookat=(0.03, 0.0, 0.11), distance=0.42, azimuth=150.0,
                                       elevation=-15.0, width=int(size * 4 / 3), height=size))
    snapshot.save_png(out, np.concatenate(views, axis=1))
    console.print(f"wrote {out}")

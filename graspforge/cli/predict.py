"""``graspforge predict MODEL [CLOUD]``: grasps for one point cloud with a trained model (docs/train.md)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.table import Table

from graspforge.cli.app import app
from graspforge.cli.common import workspace
from graspforge.core.console import console
from graspforge.core.errors import InvalidInputError


def read_cloud_file(path: Path) -> np.ndarray:
    """(N, 3) float32 points of a ``.npy`` array (N, 3) or a ``.ply`` point cloud / mesh's vertices."""
    try:
        if path.suffix == ".npy":
            points = np.load(path, allow_pickle=False)
        elif path.suffix == ".ply":
            points = _ply_vertices(path)
        else:
            raise InvalidInputError(f"{path}: expected a .npy or .ply point cloud")
    except (OSError, ValueError, AttributeError, IndexError, KeyError) as exc:
        raise InvalidInputError(f"{path}: cannot read a point cloud ({type(exc).__name__}: {exc})") from None
    if points.ndim != 2 or points.shape[1] != 3:
        raise InvalidInputError(f"{path}: expected (N, 3) points, got shape {points.shape}")
    return points.astype(np.float32)


def _ply_vertices(path: Path) -> np.ndarray:
    """(N, 3) vertices of a PLY file (InvalidInputError when it does not start with the ``ply`` magic line)."""
    import trimesh

    with path.open("rb") as f:
        if f.readline().strip() != b"ply":
            raise InvalidInputError(f"{path}: not a PLY file (its first line is not 'ply')")
    return np.asarray(trimesh.load(path, process=False).vertices)


@app.command("predict")
def predict_cmd(
    model: Annotated[str, typer.Argument(help="The train artifact (e.g. train:latest).")],
    cloud: Annotated[Path | None, typer.Argument(help="A .npy (N, 3) or .ply point cloud, metres.")] = None,
    view: Annotated[str | None, typer.Option("--view", help="A rendered view SCENE:K instead of a file.")] = None,
    render: Annotated[str, typer.Option("--render", help="The render artifact of --view.")] = "render:latest",
    frame: Annotated[str, typer.Option("--frame", help="Frame of the file's points: camera | world.")] = "world",
    cam_to_world: Annotated[Path | None, typer.Option(
        "--cam-to-world", help="A .npy (4, 4) camera-to-world transform of the file (default identity).")] = None,
    mu: Annotated[float, typer.Option("--mu", help="Score weight of affordance: s = μ·s_f + (1 − μ)·s_g.")] = 0.1,
    top_k: Annotated[int, typer.Option("--top-k", "-k", min=1, help="Grasps returned after pose-NMS.")] = 50,
    optimise: Annotated[bool, typer.Option("--optimise", help="Test-time contact + collision optimisation.")] = False,
    clear_approach: Annotated[bool, typer.Option(
        "--clear-approach/--no-clear-approach",
        help="Drop grasps whose open hand's straight 5 cm approach runs into the cloud or the table.")] = True,
    device: Annotated[str, typer.Option("--device", help="cpu | cuda.")] = "cpu",
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Write the grasps as JSON here.")] = None,
) -> None:
    """Predict grasps for a render view or a point-cloud file; print them best first."""
    from graspforge.artifacts.model import ModelReader

    if (cloud is None) == (view is None):
        raise InvalidInputError("predict: give either a CLOUD file or --view SCENE:K")
    if frame not in ("camera", "world"):
        raise InvalidInputError(f"predict: --frame must be camera or world, got {frame!r}")
    if not 0.0 <= mu <= 1.0:
        raise InvalidInputError(f"predict: --mu must be in [0, 1], got {mu:g}")
    ws = workspace()
    if view is not None:
        from graspforge.artifacts.views import ViewsReader

        scene_id, _, k = view.rpartition(":")
        if not scene_id or not k.isdigit():
            raise InvalidInputError(f"predict: --view must be SCENE:K, got {view!r}")
        reader = ViewsReader(ws.resolve(render))
        points, c2w = reader.cloud(scene_id, int(k)).points.astype(np.float32), reader.cam_to_world(scene_id, int(k))
    else:
        points = read_cloud_file(cloud)
        c2w = np.eye(4)
        if cam_to_world is not None:
            c2w = np.load(cam_to_world, allow_pickle=False).astype(float)
            if c2w.shape != (4, 4):
                raise InvalidInputError(f"{cam_to_world}: expected a (4, 4) transform, got {c2w.shape}")
        if frame == "camera":
            points = (points @ c2w[:3, :3].T + c2w[:3, 3]).astype(np.float32)
    grasps = ModelReader(ws.resolve(model)).predictor(device=device).predict(
        points, c2w, mu=mu, top_k=top_k, optimise=optimise, clear_approach=clear_approach)
    if out is not None:
        rows = [{"point_row": g.point_row, "type_index": g.type_index, "score": g.score,
                 **{k: getattr(g, k).tolist() for k in ("point", "wrist_pos", "wrist_quat", "theta")}}
                for g in grasps]
        try:
            out.write_text(json.dumps(rows, indent=1) + "\n")
        except OSError as exc:
            raise InvalidInputError(f"{out}: cannot write ({exc})") from None
    table = Table("#", "type", "score", "point (m)", "wrist (m)", title=f"{len(grasps)} grasps", box=None)
    for i, g in enumerate(grasps):
        table.add_row(str(i), str(g.type_index), f"{g.score:.3f}", " ".join(f"{v:+.3f}" for v in g.point),
                      " ".join(f"{v:+.3f}" for v in g.wrist_pos))
    console.print(table)

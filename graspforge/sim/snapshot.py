"""Snapshots for people: offscreen MuJoCo renders to RGB arrays and PNG files (headless: EGL, surfaceless).

(Dataset images are the ``render`` stage's; this module pictures one model for ``objects show`` and
``hand show``.)

The headless GL backend (``MUJOCO_GL=egl``, ``EGL_PLATFORM=surfaceless``) is set by ``graspforge``'s
package import, before MuJoCo picks its backend.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from graspforge.core.errors import InvalidInputError  # noqa: E402


def render_rgb(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    *,
    lookat: tuple[float, float, float],
    distance: float,
    azimuth: float = 90.0,
    elevation: float = -20.0,
    width: int = 640,
    height: int = 480,
) -> np.ndarray:
    """Render ``data``'s current state from a free camera → (height, width, 3) uint8 RGB.

    lookat: metres, world frame; distance: metres; azimuth/elevation: degrees (MuJoCo's).
    """
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = lookat
    camera.distance, camera.azimuth, camera.elevation = distance, azimuth, elevation
    with mujoco.Renderer(model, height, width) as renderer:
        renderer.update_scene(data, camera)
        return renderer.render().copy()


def save_png(path: str | Path, rgb: np.ndarray) -> Path:
    """Write an (H, W, 3) uint8 RGB array as a PNG file (Pillow)."""
    from PIL import Image

    path = Path(path)
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise InvalidInputError(f"{path}: expected an (H, W, 3) image, got shape {rgb.shape}")
    try:
        Image.fromarray(rgb).save(path, format="PNG")
    except OSError as exc:
        raise InvalidInputError(f"{path}: cannot write PNG: {exc.strerror or exc}") from exc
    return path


def save_captioned_png(path: str | Path, rgb: np.ndarray, caption: str) -> Path:
    """Write an (H, W, 3) uint8 RGB array as a PNG with ``caption`` on a white band over its top (Pillow);
    the folder is made when missing."""
    from PIL import Image, ImageDraw

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    picture = Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8))
    draw = ImageDraw.Draw(picture)
    draw.rectangle([0, 0, picture.width, 16], fill="white")
    draw.text((4, 2), caption, fill="black")
    return save_png(path, np.asarray(picture))

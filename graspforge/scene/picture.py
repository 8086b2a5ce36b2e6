"""One picture of a rendered view: the RGB image, the depth, and the point cloud coloured by object,
normal or label (``label`` artifact: graspness of one type, affordance).

The cloud is drawn from a second camera, 40° further round the shell and 25° lower than the view
(same intrinsics and look-at point), so its 3D shape shows; points are splatted far to near.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from graspforge.scene import BACKGROUND, TABLE
from graspforge.scene.camera import Intrinsics, look_at
from graspforge.scene.types import Cloud

COLOR_MODES = ("object", "normal", "affordance", "graspness:<type>")
TABLE_RGB = (150, 140, 130)
#: Label colours: positive green, negative red, unknown light grey.
LABEL_RGB = {1: (30, 170, 60), 0: (215, 45, 40), -1: (215, 215, 215)}
#: Distinct colours for object labels 2, 3, ... (cycled).
PALETTE = np.array([(230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48), (145, 30, 180),
                    (70, 240, 240), (240, 50, 230), (210, 245, 60), (250, 190, 212), (0, 128, 128), (170, 110, 40)],
                   dtype=np.uint8)


def label_colors(labels: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colour of each segmentation label: black background, grey table, a palette for objects."""
    out = PALETTE[(labels.astype(int) - 2) % len(PALETTE)]
    out[labels == TABLE] = TABLE_RGB
    out[labels == BACKGROUND] = 0
    return out


def normal_colors(normals: np.ndarray) -> np.ndarray:
    """(N, 3) uint8: unit normals mapped from [-1, 1] to [0, 255] per axis."""
    return np.clip(127.5 * (normals + 1.0), 0, 255).astype(np.uint8)


def tristate_colors(values: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colour of labels 1 / 0 / -1 (``LABEL_RGB``)."""
    out = np.empty((len(values), 3), dtype=np.uint8)
    for value, rgb in LABEL_RGB.items():
        out[values == value] = rgb
    return out


def depth_image(depth_m: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8: near = bright yellow, far = dark blue, no surface = black."""
    valid = depth_m > 0
    out = np.zeros(depth_m.shape + (3,), dtype=np.uint8)
    if not valid.any():
        return out
    lo, hi = np.percentile(depth_m[valid], [1, 99])
    t = np.clip((depth_m - lo) / max(hi - lo, 1e-6), 0.0, 1.0)[valid]
    out[valid] = np.stack([255 * (1 - t), 220 * (1 - t) + 30 * t, 40 + 120 * t], axis=1).astype(np.uint8)
    return out


def cloud_image(cloud: Cloud, intrinsics: Intrinsics, target: np.ndarray, radius_m: float, elevation_deg: float,
                azimuth_deg: float, colors: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 splat of ``cloud`` with its points' ``colors`` (N, 3) uint8, seen from a second
    camera on the shell (module docstring)."""
    el = math.radians(max(elevation_deg - 25.0, 10.0))
    az = math.radians(azimuth_deg + 40.0)
    eye = target + radius_m * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    world_to_cam = np.linalg.inv(look_at(eye, target, 0.0))
    p = cloud.points.astype(np.float64) @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
    front = p[:, 2] > 1e-6
    p, colors = p[front], colors[front]
    u = np.round(intrinsics.fx * p[:, 0] / p[:, 2] + intrinsics.cx).astype(int)
    v = np.round(intrinsics.fy * p[:, 1] / p[:, 2] + intrinsics.cy).astype(int)
    out = np.full((intrinsics.height, intrinsics.width, 3), 255, dtype=np.uint8)
    order = np.argsort(-p[:, 2], kind="stable")
    for du in (0, 1):
        for dv in (0, 1):
            uu, vv = u[order] + du, v[order] + dv
            ok = (uu >= 0) & (uu < intrinsics.width) & (vv >= 0) & (vv < intrinsics.height)
            out[vv[ok], uu[ok]] = colors[order][ok]
    return out


def write_view_picture(path: Path, rgb: np.ndarray, depth_m: np.ndarray, cloud_rgb: np.ndarray,
                       caption: str) -> Path:
    """RGB | depth | cloud side by side with a caption line, as a PNG at ``path``."""
    from PIL import Image, ImageDraw

    panels = np.concatenate([rgb, depth_image(depth_m), cloud_rgb], axis=1)
    image = Image.new("RGB", (panels.shape[1], panels.shape[0] + 18), "white")
    image.paste(Image.fromarray(panels), (0, 18))
    ImageDraw.Draw(image).text((4, 3), caption, fill=(0, 0, 0))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    image.save(path)
    return path

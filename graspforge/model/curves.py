"""The loss-curve PNG of a training run, drawn with Pillow: one panel of the loss terms per epoch (log scale)
and one of the validation ROC AUCs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#000000", "#7f7f7f",
            "#bcbd22", "#17becf"]


def _panel(draw: ImageDraw.ImageDraw, box: tuple[int, int, int, int], x: np.ndarray, series: dict[str, np.ndarray],
           title: str, log: bool) -> None:
    left, top, right, bottom = box
    draw.rectangle(box, outline="#000000")
    draw.text((left + 4, top - 14), title, fill="#000000")
    values = np.concatenate([v[np.isfinite(v)] for v in series.values()] or [np.zeros(0)])
    if log:
        values = np.abs(values[values != 0])
    if not len(values):  # nothing finite to draw (e.g. every AUC undefined): a unit range
        values = np.array([1.0, 10.0]) if log else np.array([0.0, 1.0])
    lo, hi = (np.log10(values.min()), np.log10(values.max())) if log else (values.min(), values.max())
    hi = hi if hi > lo else lo + 1.0
    draw.text((left - 46, top), f"{10**hi if log else hi:.3g}", fill="#000000")
    draw.text((left - 46, bottom - 10), f"{10**lo if log else lo:.3g}", fill="#000000")
    span_x = max(float(x.max() - x.min()), 1.0) if len(x) else 1.0
    for i, (name, v) in enumerate(series.items()):
        colour = _COLOURS[i % len(_COLOURS)]
        y = np.log10(np.clip(np.abs(v), 10**lo, None)) if log else v
        pts = [(left + (xi - x.min()) / span_x * (right - left), bottom - (yi - lo) / (hi - lo) * (bottom - top))
               for xi, yi in zip(x, y) if np.isfinite(yi)]
        if len(pts) > 1:
            draw.line(pts, fill=colour, width=2)
        elif pts:
            draw.ellipse([pts[0][0] - 2, pts[0][1] - 2, pts[0][0] + 2, pts[0][1] + 2], fill=colour)
        draw.text((right + 8, top + 14 * i), name + (" (|value|)" if log and np.any(v < 0) else ""), fill=colour)
    draw.text(((left + right) // 2 - 15, bottom + 4), "epoch", fill="#000000")


def loss_curve_png(path: Path, epochs: np.ndarray, losses: dict[str, np.ndarray], aucs: dict[str, np.ndarray]) -> None:
    """Write ``path``: loss terms (log scale; negative terms drawn by magnitude) and AUCs against epoch."""
    image = Image.new("RGB", (900, 640), "white")
    draw = ImageDraw.Draw(image)
    _panel(draw, (60, 30, 640, 300), epochs, losses, "training loss terms per epoch (log scale)", log=True)
    _panel(draw, (60, 350, 640, 600), epochs, aucs, "validation ROC AUC", log=False)
    image.save(path, format="PNG", optimize=False)

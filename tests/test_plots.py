"""The PNG plots (matplotlib, Agg): they decode, and the same data gives the same bytes (content hashes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
from PIL import Image

from graspforge.evaluation.report import score_vs_success, sr_per_type
from graspforge.model.curves import loss_curve_png

TYPES = ["parallel_extension", "pen_pinch"]


def _summary() -> dict:
    """Three variants; ``labels`` stands for any method the evaluation adds (none is named in the plots' code)."""
    return {label: {"per_type": {"parallel_extension": {"sr": sr, "sr_ci95": [max(sr - 0.1, 0), min(sr + 0.1, 1)]},
                                 "pen_pinch": {"sr": None if label == "random" else 0.0}}}
            for label, sr in (("oracle", 0.9), ("random", 0.1), ("labels", 0.5))}


def test_plots_decode_and_repeat_byte_for_byte(tmp_path: Path) -> None:
    epochs = np.arange(4.0)
    losses = {"seg_affordance": np.array([0.7, 0.6, 0.5, 0.45]), "contact": np.array([-0.1, -0.2, -0.2, -0.3]),
              "rec_theta": np.zeros(4), "total": np.array([0.6, 0.4, 0.3, 0.15])}
    aucs = {"affordance": np.array([np.nan, 0.6, 0.7, 0.8]), "graspness: pen_pinch": np.full(4, np.nan)}
    attempts = pa.table({"variant": ["oracle"] * 4 + ["labels"] * 6, "score": [1.0] * 4 + list(np.linspace(0, 1, 6)),
                         "success": [True, True, False, True, False, False, True, False, True, True]})
    for run in ("a", "b"):
        loss_curve_png(tmp_path / f"{run}_curve.png", epochs, losses, aucs)
        sr_per_type(tmp_path / f"{run}_sr.png", _summary(), TYPES)
        score_vs_success(tmp_path / f"{run}_score.png", attempts, list(_summary()))
    for name in ("curve", "sr", "score"):
        a, b = (tmp_path / f"a_{name}.png").read_bytes(), (tmp_path / f"b_{name}.png").read_bytes()
        assert a == b, name
        with Image.open(tmp_path / f"a_{name}.png") as image:
            assert image.format == "PNG" and image.width > 400 and image.height > 300

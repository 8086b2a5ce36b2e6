"""PNG snapshots: what is written decodes to the same pixels; a bad image or path is one named error."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from graspforge.core.errors import InvalidInputError
from graspforge.sim import snapshot


def test_png_round_trip(tmp_path) -> None:
    rgb = np.random.default_rng(0).integers(0, 256, size=(7, 5, 3), dtype=np.uint8)
    path = snapshot.save_png(tmp_path / "x.png", rgb)
    with Image.open(path) as image:
        assert image.format == "PNG" and image.mode == "RGB"
        assert np.array_equal(np.asarray(image), rgb)


def test_bad_image_or_path_is_named(tmp_path) -> None:
    with pytest.raises(InvalidInputError, match=r"x.png: expected an \(H, W, 3\) image"):
        snapshot.save_png(tmp_path / "x.png", np.zeros((4, 4), dtype=np.uint8))
    with pytest.raises(InvalidInputError, match="missing/x.png: cannot write PNG"):
        snapshot.save_png(tmp_path / "missing" / "x.png", np.zeros((4, 4, 3), dtype=np.uint8))

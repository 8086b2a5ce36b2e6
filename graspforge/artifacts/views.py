"""The ``render`` artifact: RGB-D views of settled scenes and their point clouds (docs/schemas.md).

Per view ``k`` of scene ``S``:

- ``images/S/view<k>_rgb.png`` — 8-bit RGB;
- ``images/S/view<k>_depth.png`` — 16-bit grey, depth along the optical axis in millimetres
  (0 = no surface);
- ``images/S/view<k>_labels.png`` — 8-bit grey segmentation labels (0 background, 1 table,
  2.. the scene's objects, ``scene_objects.instance``);
- ``clouds.zarr/S/view<k>/`` (Zarr v3) — ``points`` (N, 3) float32 m world frame, ``normals``
  (N, 3) float32 unit outward mesh normals world frame, ``labels`` (N,) uint8, ``pixels`` (N, 2)
  int32 (row, column) of the pixel each point comes from;
- a row of ``VIEWS_TABLE`` in ``views/<split>-<block>.parquet`` with the intrinsics, the
  camera-to-world transform and the files' paths.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import pyarrow as pa

from graspforge.artifacts.base import ArtifactReader, read_table, versioned
from graspforge.core.errors import ArtifactNotFoundError, InvalidInputError
from graspforge.core.zarrio import read_arrays
from graspforge.scene.types import Cloud

VIEWS_DIR = "views"
IMAGES_DIR = "images"
CLOUDS_ZARR = "clouds.zarr"
#: Per-view Zarr arrays: name -> (dtype, columns; 0 for 1-D).
CLOUD_ARRAYS: dict[str, tuple[str, int]] = {
    "points": ("float32", 3),
    "normals": ("float32", 3),
    "labels": ("uint8", 0),
    "pixels": ("int32", 2),
}
#: Depth PNG unit (m per count).
DEPTH_SCALE_M = 0.001
ROOT_ATTRIBUTES = {"graspforge.artifact": "render", "units": "m",
                   "frame": "world: z up, origin at the centre of the table top"}


def _vec64(n: int) -> pa.DataType:
    return pa.list_(pa.float64(), n)


#: One row per view (views/<split>-<block>.parquet).
VIEWS_TABLE = versioned("views", 1, [
    pa.field("scene_id", pa.string(), nullable=False),  # joins scenes.scene_id of the input scene-build artifact
    pa.field("split", pa.string(), nullable=False),
    pa.field("scene_index", pa.int32(), nullable=False),
    pa.field("view", pa.int16(), nullable=False),  # 0 .. views - 1
    pa.field("width", pa.int32(), nullable=False),  # pixels
    pa.field("height", pa.int32(), nullable=False),
    pa.field("fx", pa.float64(), nullable=False),  # focal lengths, pixels
    pa.field("fy", pa.float64(), nullable=False),
    pa.field("cx", pa.float64(), nullable=False),  # principal point, pixels (pixel centres at integers)
    pa.field("cy", pa.float64(), nullable=False),
    pa.field("znear_m", pa.float64(), nullable=False),  # clip planes of the depth buffer
    pa.field("zfar_m", pa.float64(), nullable=False),
    pa.field("cam_to_world", _vec64(16), nullable=False),  # 4x4 row-major; camera axes x right, y down, z forward
    pa.field("eye_m", _vec64(3), nullable=False),  # camera centre, world frame
    pa.field("target_m", _vec64(3), nullable=False),  # look-at point, world frame
    pa.field("radius_m", pa.float64(), nullable=False),  # |eye - target|
    pa.field("elevation_deg", pa.float64(), nullable=False),  # above the table plane
    pa.field("azimuth_deg", pa.float64(), nullable=False),  # about the vertical through the target
    pa.field("roll_deg", pa.float64(), nullable=False),  # about the optical axis
    pa.field("depth_noise_scale", pa.float64(), nullable=False),  # 0 = noiseless depth
    pa.field("n_depth_pixels", pa.int32(), nullable=False),  # pixels with a surface
    pa.field("n_workspace_points", pa.int32(), nullable=False),  # of those, inside the workspace cube
    pa.field("n_points", pa.int32(), nullable=False),  # stored points: min(points, n_workspace_points)
    pa.field("max_surface_distance_m", pa.float32(), nullable=False),  # noiseless points to their mesh, max
    pa.field("rgb_png", pa.string(), nullable=False),  # artifact-relative paths
    pa.field("depth_png", pa.string(), nullable=False),
    pa.field("labels_png", pa.string(), nullable=False),
    pa.field("cloud", pa.string(), nullable=False),  # Zarr group, e.g. clouds.zarr/train_00000/view0
])


class ViewsReader(ArtifactReader):
    """A render artifact: the views table, and each view's images and point cloud."""

    stage = "render"
    schema_version = 1
    tables = (VIEWS_TABLE,)

    @property
    def scenes_id(self) -> str:
        """Id of the scene-build artifact the views were rendered from."""
        return self.artifact.inputs["scenes"]

    @cached_property
    def table(self) -> pa.Table:
        """Every view's row (``VIEWS_TABLE``): train then test scenes by index, views in order."""
        parts = [read_table(self.root / rel, VIEWS_TABLE, ref=self.ref)
                 for rel in self.files(f"{VIEWS_DIR}/", ".parquet")]
        table = pa.concat_tables(parts) if parts else VIEWS_TABLE.empty_table()
        return table.sort_by([("split", "descending"), ("scene_index", "ascending"), ("view", "ascending")])

    @cached_property
    def _rows(self) -> dict[tuple[str, int], dict]:
        return {(r["scene_id"], r["view"]): r for r in self.table.to_pylist()}

    def view(self, scene_id: str, view: int) -> dict:
        """The ``VIEWS_TABLE`` row of view ``view`` of ``scene_id`` (ArtifactNotFoundError if none)."""
        try:
            return self._rows[(scene_id, view)]
        except KeyError:
            raise ArtifactNotFoundError(f"{self.ref}: no view {view} of scene {scene_id!r}") from None

    def intrinsics_matrix(self, scene_id: str, view: int) -> np.ndarray:
        """(3, 3) camera matrix K of the view."""
        r = self.view(scene_id, view)
        return np.array([[r["fx"], 0.0, r["cx"]], [0.0, r["fy"], r["cy"]], [0.0, 0.0, 1.0]])

    def cam_to_world(self, scene_id: str, view: int) -> np.ndarray:
        """(4, 4) camera-to-world transform (camera axes x right, y down, z forward)."""
        return np.array(self.view(scene_id, view)["cam_to_world"]).reshape(4, 4)

    def _image(self, scene_id: str, view: int, column: str) -> np.ndarray:
        from PIL import Image

        path = self.root / self.view(scene_id, view)[column]
        try:
            with Image.open(path) as image:
                return np.asarray(image)
        except OSError as exc:
            raise InvalidInputError(f"{self.ref}: cannot read {path.name} ({exc})") from None

    def rgb(self, scene_id: str, view: int) -> np.ndarray:
        """(H, W, 3) uint8 RGB."""
        return self._image(scene_id, view, "rgb_png")

    def depth_m(self, scene_id: str, view: int) -> np.ndarray:
        """(H, W) float32 depth along the optical axis, m (0 = no surface; millimetre steps)."""
        return self._image(scene_id, view, "depth_png").astype(np.float32) * np.float32(DEPTH_SCALE_M)

    def labels(self, scene_id: str, view: int) -> np.ndarray:
        """(H, W) uint8 segmentation labels."""
        return self._image(scene_id, view, "labels_png")

    def cloud(self, scene_id: str, view: int) -> Cloud:
        """The view's point cloud, read from Zarr now."""
        return Cloud(**self.cloud_arrays(scene_id, view, tuple(CLOUD_ARRAYS)))

    def cloud_arrays(self, scene_id: str, view: int, names: tuple[str, ...]) -> dict[str, np.ndarray]:
        """Arrays ``names`` of the view's point cloud (fields of ``Cloud``), read from Zarr now."""
        return read_arrays(self.root / self.view(scene_id, view)["cloud"], names)

"""The ``labels`` artifact of stage ``label``: per-point labels of every rendered view (docs/collide.md).

Per view ``k`` of scene ``S``, aligned row for row with the render artifact's cloud of that view:

- ``labels.zarr/S/view<k>/`` (Zarr v3): ``graspness`` (N, T) int8 and ``affordance`` (N,) int8
  (1 positive, 0 negative, -1 unknown), and the regression targets of the K positive (point, type)
  pairs: ``target_point`` (K,) int32, ``target_type`` (K,) int8, ``grasp_row`` (K,) int64 (row in the
  collide artifact's ``SceneGraspsReader.grasps(S)``), ``depth_m`` (K,) float32, ``quat`` (K, 4)
  float32 (wxyz, world frame), ``theta`` (K, J) float32 (``graspforge.scene.labeling.normalise_theta``);
- a row of ``LABEL_VIEWS_TABLE`` in ``label_views/<block>.parquet`` with the view's counts.
"""

from __future__ import annotations

from functools import cached_property

import pyarrow as pa

from graspforge.artifacts.base import ArtifactReader, read_table, versioned
from graspforge.core.errors import ArtifactNotFoundError
from graspforge.scene.labeling import PointLabels

LABEL_VIEWS_DIR = "label_views"
LABELS_ZARR = "labels.zarr"
#: Per-view Zarr arrays: name -> dtype.
LABEL_ARRAYS: dict[str, str] = {
    "graspness": "int8", "affordance": "int8", "target_point": "int32", "target_type": "int8",
    "grasp_row": "int64", "depth_m": "float32", "quat": "float32", "theta": "float32",
}


def _counts(n: int) -> pa.DataType:
    return pa.list_(pa.int32(), n)


#: One row per labelled view (label_views/<block>.parquet); per-type lists are in hand spec type order.
LABEL_VIEWS_TABLE = versioned("label_views", 1, [
    pa.field("scene_id", pa.string(), nullable=False),
    pa.field("view", pa.int16(), nullable=False),
    pa.field("n_points", pa.int32(), nullable=False),
    pa.field("graspness_positive", _counts(5), nullable=False),  # points per grasp type
    pa.field("graspness_negative", _counts(5), nullable=False),
    pa.field("graspness_unknown", _counts(5), nullable=False),
    pa.field("affordance_positive", pa.int32(), nullable=False),
    pa.field("affordance_negative", pa.int32(), nullable=False),
    pa.field("affordance_unknown", pa.int32(), nullable=False),
    pa.field("targets", pa.int32(), nullable=False),  # positive (point, type) pairs with regression targets
    pa.field("labels", pa.string(), nullable=False),  # Zarr group, e.g. labels.zarr/train_00000/view0
])


def view_group(scene_id: str, view: int) -> str:
    """Artifact-relative path of a view's Zarr group (for the stage that writes it)."""
    return f"{LABELS_ZARR}/{scene_id}/view{view}"


class LabelsReader(ArtifactReader):
    """A label artifact: per view, its point labels and counts."""

    stage = "label"
    schema_version = 1
    tables = (LABEL_VIEWS_TABLE,)

    @property
    def render_id(self) -> str:
        """Id of the render artifact whose clouds were labelled."""
        return self.artifact.inputs["render"]

    @property
    def collide_id(self) -> str:
        """Id of the collide artifact the labels come from."""
        return self.artifact.inputs["collide"]

    @property
    def grasp_types(self) -> list[str]:
        """Grasp type names, in the order of the graspness columns."""
        return list(self.artifact.manifest.get("summary", {}).get("grasp_types", []))

    @cached_property
    def table(self) -> pa.Table:
        """Every view's counts (``LABEL_VIEWS_TABLE``), in the render artifact's view order."""
        parts = [read_table(self.root / rel, LABEL_VIEWS_TABLE, ref=self.ref)
                 for rel in self.files(f"{LABEL_VIEWS_DIR}/", ".parquet")]
        return pa.concat_tables(parts) if parts else LABEL_VIEWS_TABLE.empty_table()

    def views(self) -> list[tuple[str, int]]:
        """(scene id, view) of every labelled view."""
        return list(zip(self.table.column("scene_id").to_pylist(), self.table.column("view").to_pylist()))

    def view(self, scene_id: str, view: int) -> PointLabels:
        """The labels of view ``view`` of ``scene_id``, read from Zarr now."""
        import zarr

        path = self.root / view_group(scene_id, view)
        if not (path / "zarr.json").is_file():
            raise ArtifactNotFoundError(f"{self.ref}: no labels of view {view} of scene {scene_id!r}")
        group = zarr.open_group(store=zarr.storage.LocalStore(path, read_only=True), mode="r")
        return PointLabels(**{name: group[name][...] for name in LABEL_ARRAYS})

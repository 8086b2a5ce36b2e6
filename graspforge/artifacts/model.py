"""The ``train`` artifact: a trained grasp network (docs/train.md, docs/schemas.md).

Layout: ``model/weights.safetensors`` (the network's state dict; loading never unpickles),
``model/config.json`` (``NetConfig``, hand spec name, normalisation constants, training settings),
``metrics/steps.parquet`` and ``metrics/epochs.parquet`` (``STEPS_TABLE``, ``EPOCHS_TABLE``) and
``metrics/loss_curve.png``.
"""

from __future__ import annotations

import json
from functools import cached_property
from typing import Any

import pyarrow as pa

from graspforge.artifacts.base import ArtifactReader, read_table, versioned
from graspforge.errors import InvalidInputError

WEIGHTS_FILE = "model/weights.safetensors"
CONFIG_FILE = "model/config.json"
STEPS_FILE = "metrics/steps.parquet"
EPOCHS_FILE = "metrics/epochs.parquet"
CURVE_FILE = "metrics/loss_curve.png"
LOSS_TERMS = ("seg_affordance", "seg_graspness", "rec_depth", "rec_quat", "rec_theta", "contact", "collision",
              "total")

#: One row per optimiser step.
STEPS_TABLE = versioned("train_steps", 1, [
    pa.field("epoch", pa.int32(), nullable=False),
    pa.field("step", pa.int64(), nullable=False),  # global step, from 0
    pa.field("lr", pa.float64(), nullable=False),
    *[pa.field(t, pa.float64(), nullable=False) for t in LOSS_TERMS],  # the batch's loss terms (L_grasp = total)
])

#: One row per epoch: mean training terms and the validation split's ROC AUCs (NaN: a class missing).
EPOCHS_TABLE = versioned("train_epochs", 1, [
    pa.field("epoch", pa.int32(), nullable=False),
    pa.field("lr", pa.float64(), nullable=False),
    *[pa.field(t, pa.float64(), nullable=False) for t in LOSS_TERMS],
    pa.field("val_auc_affordance", pa.float64(), nullable=False),
    *[pa.field(f"val_auc_graspness_{c}", pa.float64(), nullable=False) for c in range(5)],  # per grasp type
    pa.field("seconds", pa.float64(), nullable=False),  # wall time of the epoch
])


class ModelReader(ArtifactReader):
    """A ``train`` artifact: the network's config and weights, and the training metrics."""

    stage = "train"
    schema_version = 1
    tables = (STEPS_TABLE, EPOCHS_TABLE)

    @cached_property
    def config(self) -> dict[str, Any]:
        """``model/config.json``: ``net`` (``NetConfig`` fields), ``hand``, ``normalisation``, ``training``."""
        try:
            return json.loads((self.root / CONFIG_FILE).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise InvalidInputError(f"{self.ref}: cannot read {CONFIG_FILE} ({exc})") from None

    @property
    def weights_path(self):
        """Path of ``model/weights.safetensors``."""
        return self.root / WEIGHTS_FILE

    def steps(self) -> pa.Table:
        return read_table(self.root / STEPS_FILE, STEPS_TABLE, ref=self.ref)

    def epochs(self) -> pa.Table:
        return read_table(self.root / EPOCHS_FILE, EPOCHS_TABLE, ref=self.ref)

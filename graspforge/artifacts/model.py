"""The ``train`` artifact: a trained grasp network (docs/train.md, docs/schemas.md).

Layout: ``model/weights.safetensors`` (the network's state dict; loading never unpickles),
``model/config.json`` (``NetConfig``, hand spec name, normalisation constants, training settings),
``metrics/steps.parquet`` and ``metrics/epochs.parquet`` (``STEPS_TABLE``, ``EPOCHS_TABLE``) and
``metrics/loss_curve.png``: results, the same for the same inputs and seed. What was measured about the
run, left out of the content hash: ``measurements/epochs.parquet`` (``EPOCH_SECONDS_TABLE``).
"""

from __future__ import annotations

import json
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pyarrow as pa

from graspforge.artifacts.base import ArtifactReader, read_table, versioned, write_table
from graspforge.core.errors import IntegrityError
from graspforge.model.terms import TERMS, VALIDATION_METRICS
from graspforge.store.workspace import MEASUREMENTS_DIR, canonical_json

if TYPE_CHECKING:
    from graspforge.model.predict import Predictor

WEIGHTS_FILE = "model/weights.safetensors"
CONFIG_FILE = "model/config.json"
STEPS_FILE = "metrics/steps.parquet"
EPOCHS_FILE = "metrics/epochs.parquet"
CURVE_FILE = "metrics/loss_curve.png"
EPOCH_SECONDS_FILE = f"{MEASUREMENTS_DIR}/epochs.parquet"
#: Every loss term of either pose head (a head's unused terms are 0), then L_grasp.
LOSS_TERMS = (*TERMS, "total")

#: One row per optimiser step.
STEPS_TABLE = versioned("train_steps", 2, [
    pa.field("epoch", pa.int32(), nullable=False),
    pa.field("step", pa.int64(), nullable=False),  # global step, from 0
    pa.field("lr", pa.float64(), nullable=False),
    *[pa.field(t, pa.float64(), nullable=False) for t in LOSS_TERMS],  # the batch's loss terms (L_grasp = total)
])

#: One row per epoch: mean training terms and the validation split's ROC AUCs (NaN: a class missing).
EPOCHS_TABLE = versioned("train_epochs", 3, [
    pa.field("epoch", pa.int32(), nullable=False),
    pa.field("lr", pa.float64(), nullable=False),
    *[pa.field(t, pa.float64(), nullable=False) for t in LOSS_TERMS],
    *[pa.field(m, pa.float64(), nullable=False) for m in VALIDATION_METRICS],
])

#: A measurement: one row per epoch, its wall time.
EPOCH_SECONDS_TABLE = versioned("train_epoch_seconds", 1, [
    pa.field("epoch", pa.int32(), nullable=False),
    pa.field("seconds", pa.float64(), nullable=False),
])


class ModelReader(ArtifactReader):
    """A ``train`` artifact: the network's config and weights, and the training metrics."""

    stage = "train"
    schema_version = 1
    tables = (STEPS_TABLE, EPOCHS_TABLE, EPOCH_SECONDS_TABLE)

    @cached_property
    def config(self) -> dict[str, Any]:
        """``model/config.json``: ``net`` (``NetConfig`` fields), ``hand``, ``normalisation``, ``training``."""
        try:
            return json.loads((self.root / CONFIG_FILE).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise IntegrityError(f"{self.root / CONFIG_FILE}: the config of {self.ref} is damaged ({exc}); "
                                 f"check the artifact with graspforge artifacts audit {self.ref}") from None

    @property
    def weights_path(self):
        """Path of ``model/weights.safetensors``."""
        return self.root / WEIGHTS_FILE

    def predictor(self, device: str = "cpu", optimise_threads: int = 1) -> Predictor:
        """The trained network on ``device``, ready to predict (``graspforge.model.predict.Predictor``)."""
        from graspforge.model.predict import Predictor

        return Predictor.load(self.config, self.weights_path, self.ref, device, optimise_threads)

    def steps(self) -> pa.Table:
        return read_table(self.root / STEPS_FILE, STEPS_TABLE, ref=self.ref)

    def epochs(self) -> pa.Table:
        return read_table(self.root / EPOCHS_FILE, EPOCHS_TABLE, ref=self.ref)

    def epoch_seconds(self) -> pa.Table:
        """The measured wall seconds of each epoch (``EPOCH_SECONDS_TABLE``)."""
        return read_table(self.root / EPOCH_SECONDS_FILE, EPOCH_SECONDS_TABLE, ref=self.ref)


def write_model(out: Path, weights: dict[str, Any], meta: dict[str, Any], steps: list[dict[str, Any]],
                epochs: list[dict[str, Any]], seconds: list[float]) -> None:
    """The artifact's files but the loss curve: ``weights`` (name -> CPU tensor), ``meta`` (``config.json``),
    the steps' and epochs' rows (results) and each epoch's measured ``seconds``."""
    from safetensors.torch import save_file

    (out / WEIGHTS_FILE).parent.mkdir(parents=True, exist_ok=True)
    save_file(weights, out / WEIGHTS_FILE)
    (out / CONFIG_FILE).write_text(canonical_json(meta) + "\n")
    for path, rows, schema in ((STEPS_FILE, steps, STEPS_TABLE), (EPOCHS_FILE, epochs, EPOCHS_TABLE)):
        write_table(out / path, {f.name: [r[f.name] for r in rows] for f in schema}, schema)
    write_table(out / EPOCH_SECONDS_FILE, {"epoch": [e["epoch"] for e in epochs], "seconds": seconds},
                EPOCH_SECONDS_TABLE)

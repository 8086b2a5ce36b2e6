"""Stage ``train``: the grasp network trained on labelled views (paper §V, §VI-A; docs/train.md).

Input: a ``label`` artifact; its ``render`` (point clouds), ``scene-build`` (objects, splits) and ``objects``
artifacts (surfaces and affordance boxes for the contact and collision losses) through the manifests. Only
train-split scenes' views are read, split by scene into training and validation; a train scene holding a
test-split object is refused. One unit (``model``) trains, checkpointing every epoch under the workspace
cache, so a killed run resumes to the same weights (``model.training.fit``)."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import torch

from graspforge.artifacts.base import table_version
from graspforge.artifacts.labels import LabelsReader
from graspforge.artifacts.model import (
    CURVE_FILE,
    EPOCH_SECONDS_FILE,
    EPOCH_SECONDS_TABLE,
    EPOCHS_FILE,
    EPOCHS_TABLE,
    LOSS_TERMS,
    STEPS_TABLE,
    write_model,
)
from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.artifacts.training_views import LabelledViews, sample_depths, train_validation_views
from graspforge.artifacts.views import ViewsReader
from graspforge.core.config import identity_dict
from graspforge.core.errors import InvalidInputError
from graspforge.hand import load_hand
from graspforge.model.curves import loss_curve_png
from graspforge.model.data import ViewDataset
from graspforge.model.losses import GraspGeometry, LossWeights
from graspforge.model.net import HEADS, GraspNet, NetConfig
from graspforge.model.training import LossSettings, Schedule, fit, torch_device
from graspforge.stages.base import FinalizeResult, Inputs, Stage, Upstream, inherit_inputs
from graspforge.store import tracking
from graspforge.store.workspace import UnitRecord, Workspace, canonical_json


@dataclass
class TrainConfig:
    """Parameters of the train stage (defaults: the paper's, §VI-A)."""

    labels: str = field(default="label:latest", metadata={"identity": False, "help": "The label artifact."})
    render: str = field(default="", metadata={
        "identity": False, "help": "The render artifact; empty: the one the labels were made from."})
    scenes: str = field(default="", metadata={
        "identity": False, "help": "The scene-build artifact; empty: the one the views were rendered from."})
    objects: str = field(default="", metadata={
        "identity": False, "help": "The objects artifact; empty: the one the scenes were built from."})
    hand: str = field(default="hit_dlr2", metadata={"help": "The hand (spec name or YAML path)."})
    epochs: int = field(default=100, metadata={"help": "Training epochs."})
    batch_size: int = field(default=8, metadata={"help": "Views per batch."})
    lr: float = field(default=0.01, metadata={"help": "Adam's initial learning rate."})
    lr_halve_every: int = field(default=10, metadata={"help": "Halve the learning rate every this many epochs."})
    num_points: int = field(default=40000, metadata={"help": "Points drawn from each view per sample.", "short": "-n"})
    object_points: int = field(default=8096, metadata={
        "help": "N_o: object surface points per scene for the contact and collision losses."})
    affordance_points: int = field(default=2048, metadata={
        "help": "N_f: points inside affordance boxes per scene, added to the contact loss's scene points."})
    grasps_per_view: int = field(default=16, metadata={
        "help": "Positive (point, type) pairs per view that go through the hand layer (0: no contact/collision)."})
    head: str = field(default="cells", metadata={
        "help": "The pose head: cells (the seeded decoder: objectness, normal approach, (depth, rotation) cells) "
                "or regression (the paper's depth and quaternion per point)."})
    depth_bins_m: list[float] = field(default_factory=list, metadata={
        "help": "The cells head's depths, m; empty: the sample grid of the labels' grasps."})
    rotation_bins: int = field(default=12, metadata={"help": "The cells head's in-plane rotation bins."})
    normals_input: bool = field(default=True, metadata={
        "help": "Give the network each point's normal estimated from the cloud besides its xyz."})
    width: float = field(default=1.0, metadata={"help": "Width multiplier of every MLP of the network."})
    norm: bool = field(default=False, metadata={"help": "A LayerNorm after every hidden Linear of the backbone."})
    object_context: bool = field(default=False, metadata={"help": "The heads also read each object piece's features."})
    centres: list[int] = field(default_factory=lambda: [1024, 256, 64, 16], metadata={
        "help": "Centres of each set-abstraction level (1 to 4 levels)."})
    val_fraction: float = field(default=0.1, metadata={
        "help": "Fraction of the train-split scenes held out for validation (at least one when there are two)."})
    augment: bool = field(default=True, metadata={"help": "Rotate views about the table normal and jitter points."})
    jitter_m: float = field(default=0.001, metadata={"help": "Standard deviation of the point jitter, m."})
    seed: int = field(default=0, metadata={"help": "Seed of initialisation, sampling and augmentation."})
    device: str = field(default="auto", metadata={
        "identity": False, "help": "auto | cpu | cuda (auto: cuda when available); CUDA runs in bfloat16 autocast."})
    loader_workers: int = field(default=0, metadata={
        "identity": False, "help": "DataLoader worker processes (0: load in the training process)."})
    mlflow: str = field(default="", metadata={
        "identity": False, "help": "MLflow tracking URI (e.g. http://host:5000): log parameters, per-epoch metrics, "
                                   "the artifact id and the git commit (needs the mlflow extra)."})
    checkpoint_dir: Path | None = field(default=None, metadata={
        "identity": False, "help": "Where epoch checkpoints live until the run ends (default: workspace cache)."})

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1 or self.num_points < 16 or self.lr_halve_every < 1:
            raise ValueError("epochs, batch_size, lr_halve_every must be >= 1 and num_points >= 16")
        if not 1 <= len(self.centres) <= 4 or any(c < 1 for c in self.centres):
            raise ValueError(f"centres must be 1 to 4 positive counts, got {self.centres}")
        if self.device not in ("auto", "cpu", "cuda"):
            raise ValueError(f"device must be auto, cpu or cuda, got {self.device!r}")
        if not 0.0 <= self.val_fraction < 1.0 or self.width <= 0 or self.object_points < 1:
            raise ValueError("val_fraction must be in [0, 1), width > 0 and object_points >= 1")
        if self.head not in HEADS or self.rotation_bins < 1:
            raise ValueError(f"head must be one of {', '.join(HEADS)} and rotation_bins >= 1")

    def net_config(self, n_types: int, n_joints: int) -> NetConfig:
        d, n = NetConfig(), len(self.centres)
        return NetConfig(width=self.width, centres=tuple(self.centres), radii=d.radii[:n],
                         neighbours=d.neighbours[:n], sa_channels=d.sa_channels[:n], fp_channels=d.fp_channels[-n:],
                         n_types=n_types, n_joints=n_joints, head=self.head,
                         depth_bins_m=tuple(self.depth_bins_m) if self.head == "cells" else (),
                         rotation_bins=self.rotation_bins, normals_input=self.normals_input,
                         norm=self.norm, object_context=self.object_context)


class TrainStage(Stage):
    name = "train"
    work_item = "view pass"
    schema_version = 1
    code_version = 3
    config_type = TrainConfig

    def bind(self, config: TrainConfig, workspace: Workspace, input_ids: dict[str, str]) -> TrainConfig:
        config = inherit_inputs(config, workspace, input_ids, (("render", "labels", "render"),
                                                               ("scenes", "render", "scene-build"),
                                                               ("objects", "scenes", "objects")))
        if config.checkpoint_dir is None:
            config = dataclasses.replace(config, checkpoint_dir=workspace.cache_dir / "train")
        if config.head == "cells" and not config.depth_bins_m:
            config = dataclasses.replace(config, depth_bins_m=sample_depths(workspace, input_ids.get(
                "labels", config.labels)))
        return config

    def input_refs(self, config: TrainConfig) -> dict[str, str]:
        return {"labels": config.labels, "render": config.render, "scenes": config.scenes, "objects": config.objects}

    def input_files(self, config: TrainConfig) -> list[Path]:
        return [Path(load_hand(config.hand).source)]

    def validate(self, config: TrainConfig, inputs: Inputs) -> None:
        tracking.require(config.mlflow)
        labels, views = LabelsReader(inputs["labels"]), ViewsReader(inputs["render"])
        scenes, objects = ScenesReader(inputs["scenes"]), ObjectsReader(inputs["objects"])
        if labels.render_id != views.artifact.id:
            raise InvalidInputError(f"{labels.ref}: labelled render:{labels.render_id[:12]}, not {views.ref}")
        if views.scenes_id != scenes.artifact.id:
            raise InvalidInputError(f"{views.ref}: rendered scene-build:{views.scenes_id[:12]}, not {scenes.ref}")
        if scenes.objects_id != objects.artifact.id:
            raise InvalidInputError(f"{scenes.ref}: built from objects:{scenes.objects_id[:12]}, not {objects.ref}")
        train, val = train_validation_views(labels, scenes, config.val_fraction, config.seed)
        if not train:
            raise InvalidInputError(f"{labels.ref}: no labelled views of train-split scenes to train on")
        test_objects = {p.object_id for s in scenes.scene_ids("test") for p in scenes.scene(s).objects}
        for scene_id in sorted({s for s, _ in train + val}):
            leaked = sorted(test_objects & {p.object_id for p in scenes.scene(scene_id).objects})
            if leaked:
                raise InvalidInputError(f"{scenes.ref}: train scene {scene_id} holds test-split object {leaked[0]}")

    def work_items(self, config: TrainConfig, inputs: Inputs, units: list[str]) -> int:
        """View passes (a training view once forward and backward through the network): epochs x training views."""
        train, _ = train_validation_views(LabelsReader(inputs["labels"]), ScenesReader(inputs["scenes"]),
                                          config.val_fraction, config.seed)
        return len(units) * config.epochs * len(train)

    def estimate_work(self, config: TrainConfig, upstream: Upstream) -> tuple[int, int] | None:
        """One model; epochs x the labels' views of the train split (all of them when the scenes are not told)
        less the validation fraction."""
        if "labels" not in upstream:
            return None
        views, scenes = upstream["labels"].items, upstream["labels"].scenes
        share = scenes.per_split.get("train", 0) / scenes.total if scenes and scenes.total else 1.0
        return 1, config.epochs * round(views * share * (1 - config.val_fraction))

    def units(self, config: TrainConfig, inputs: Inputs) -> list[str]:
        return ["model"]

    def run_unit(self, config: TrainConfig, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> dict[str, Any]:
        hand = load_hand(config.hand)
        device = torch_device(config.device)
        train_keys, val_keys = train_validation_views(LabelsReader(inputs["labels"]), ScenesReader(inputs["scenes"]),
                                                      config.val_fraction, config.seed)
        source = LabelledViews(inputs, seed=config.seed, object_points=config.object_points,
                               affordance_points=config.affordance_points)
        train_data = ViewDataset(train_keys, source.load, config.num_points, seed=config.seed, augment=config.augment,
                                 jitter_m=config.jitter_m)
        val_data = ViewDataset(val_keys, source.load, config.num_points, seed=config.seed + 1, augment=False)
        torch.manual_seed(config.seed)
        net_config = config.net_config(len(hand.grasp_types), hand.n_joints)
        net = GraspNet(net_config).to(device)
        schedule = Schedule(epochs=config.epochs, lr=config.lr, lr_halve_every=config.lr_halve_every,
                            batch_size=config.batch_size, seed=config.seed, loader_workers=config.loader_workers)
        ckpt = checkpoint_folder(config, inputs)
        history = fit(net, GraspGeometry(hand).to(device), train_data, val_data,
                      LossSettings(weights=LossWeights(), grasps_per_view=config.grasps_per_view), schedule, ckpt,
                      device)
        meta = {"net": net_config.to_json(), "hand": config.hand,
                "normalisation": {"points": "minus the cloud's mean", "depth_scale_m": net_config.depth_scale_m,
                                  "theta": "graspforge.scene.labeling.normalise_theta"},
                "training": identity_dict(config)}
        write_model(out, {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}, meta,
                    history.steps, history.epochs, history.seconds)
        col = {k: np.array([e[k] for e in history.epochs]) for k in history.epochs[0]}
        aucs = {f"graspness: {t.name}": col[f"val_auc_graspness_{c}"] for c, t in enumerate(hand.grasp_types)}
        loss_curve_png(out / CURVE_FILE, col["epoch"], {t: col[t] for t in LOSS_TERMS if np.any(col[t] != 0)},
                       {"affordance": col["val_auc_affordance"],
                        **({"objectness": col["val_auc_objectness"]} if config.head == "cells" else {}), **aucs},
                       {"top-10 precision": col["val_top10_precision"]})
        shutil.rmtree(ckpt, ignore_errors=True)
        last = history.epochs[-1]
        return {"epochs": config.epochs, "steps": len(history.steps), "train_views": len(train_keys),
                "val_views": len(val_keys), "device": device.type, "timing": history.timing,
                "final": {k: last[k] if math.isfinite(last[k]) else None  # JSON: an undefined AUC is null
                          for k in ("total", "seg_affordance", "seg_graspness", "val_auc_affordance",
                                    "val_approach_error_deg", "val_rotation_error_deg", "val_top10_precision")}}

    def finalize(self, config: TrainConfig, inputs: Inputs, units: dict[str, UnitRecord], out: Path) -> FinalizeResult:
        result = units["model"].result
        if config.mlflow:
            epochs = pq.read_table(out / EPOCHS_FILE).join(pq.read_table(out / EPOCH_SECONDS_FILE), "epoch")
            tracking.log_run(config.mlflow, self.name, out.name, identity_dict(config),
                             {f"timing.{k}": v for k, v in result["timing"].items()},
                             epochs.sort_by("epoch").drop_columns(["epoch"]).to_pylist())
        return FinalizeResult(counts={k: result[k] for k in ("epochs", "steps", "train_views", "val_views")},
                              summary={"device": result["device"], "final": result["final"],
                                       "timing": result["timing"]},
                              tables={"train_steps": table_version(STEPS_TABLE),
                                      "train_epochs": table_version(EPOCHS_TABLE),
                                      "train_epoch_seconds": table_version(EPOCH_SECONDS_TABLE)})


def checkpoint_folder(config: TrainConfig, inputs: Inputs) -> Path:
    """The run's checkpoint folder: named by the hash of its identity parameters, input ids and code version."""
    key = canonical_json({"params": identity_dict(config), "inputs": {k: a.id for k, a in sorted(inputs.items())},
                          "code_version": TrainStage.code_version})
    return Path(config.checkpoint_dir) / hashlib.sha256(key.encode()).hexdigest()[:24]

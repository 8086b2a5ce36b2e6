"""A model's graspness AUC split into its across-object and within-object parts (not a test; docs/train.md
"Validation").

On the model's own validation views (``train_validation_views`` as training draws them), every object point scored
as training's validation scores it (ROC AUC per grasp type, unlabelled object points as negatives), then:

- ``all``: that AUC (the validation metric);
- ``object mean``: each point scored by the mean of the model's scores over its object in that view, so
  only the ranking *between* objects counts;
- ``label rate``: each point scored by its object's positive share in that view (the labels' own), what a
  model that knew every object's rate and nothing within it would reach;
- ``within``: the AUC inside each object (objects with both classes), averaged weighted by positives.

A model whose ``object mean`` is well below ``label rate`` ranks the objects worse than their rates allow.

::

    python bench/auc_split.py --workspace /tmp/e2 --labels label:600573c5 --model train:19285b07
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from graspforge.artifacts.labels import LabelsReader
from graspforge.artifacts.model import ModelReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.artifacts.training_views import LabelledViews, train_validation_views
from graspforge.model.losses import dense_graspness
from graspforge.model.net import centre_points
from graspforge.model.validation import roc_auc
from graspforge.scene.labeling import TABLE
from graspforge.stages.train import TrainConfig, TrainStage
from graspforge.store.workspace import Workspace


def view_scores(net: torch.nn.Module, source: LabelledViews, key: tuple[str, int]
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(scores (M, T), dense labels (M, T), object instance (M,)) of one view's M object points."""
    view = source.load(key)
    with torch.no_grad():
        out = net(centre_points(torch.from_numpy(view.points[None]))[0], torch.from_numpy(view.normals[None]))
    segmentation = torch.from_numpy(view.segmentation.astype(np.int64))
    on_object = view.segmentation > TABLE
    labels = dense_graspness(torch.from_numpy(view.graspness), segmentation).numpy()[on_object].astype(float)
    return (out["graspness"].softmax(-1)[0, ..., 1].numpy()[on_object], labels,
            view.segmentation[on_object].astype(np.int64))


def split(scores: np.ndarray, labels: np.ndarray, objects: np.ndarray) -> dict[str, float]:
    """The four figures of the module docstring for one type: ``scores``, ``labels`` (M,), ``objects`` (M,)."""
    mean, rate, within, weights = np.zeros_like(scores), np.zeros_like(scores), [], []
    for o in np.unique(objects):
        mine = objects == o
        mean[mine], rate[mine] = scores[mine].mean(), labels[mine].mean()
        if 0 < labels[mine].sum() < mine.sum():
            within.append(roc_auc(scores[mine], labels[mine]))
            weights.append(labels[mine].sum())
    return {"all": roc_auc(scores, labels), "object mean": roc_auc(mean, labels),
            "label rate": roc_auc(rate, labels),
            "within": float(np.average(within, weights=weights)) if within else float("nan")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workspace", required=True)
    ap.add_argument("--labels", required=True, help="label:ID the model was trained on")
    ap.add_argument("--model", required=True, help="train:ID")
    args = ap.parse_args()
    ws = Workspace(args.workspace)
    model = ModelReader(ws.resolve(args.model))
    training = model.config["training"]
    stage = TrainStage()  # the labels' render, scene-build and objects, found as the train stage finds them
    config = stage.bind(TrainConfig(labels=args.labels), ws, {})
    inputs = {k: ws.resolve(v) for k, v in stage.input_refs(config).items()}
    labels = LabelsReader(inputs["labels"])
    _, val = train_validation_views(labels, ScenesReader(inputs["scenes"]), training["val_fraction"], training["seed"])
    source = LabelledViews(inputs, seed=training["seed"], object_points=1, affordance_points=1)
    net = model.predictor().net
    per_view = [view_scores(net, source, key) for key in val]
    scores, dense = np.concatenate([s for s, _, _ in per_view]), np.concatenate([d for _, d, _ in per_view])
    objects = np.concatenate([o + 1000 * i for i, (_, _, o) in enumerate(per_view)])  # one id per view's object
    print(f"{args.model} on {len(val)} validation views of {args.labels}, {len(scores):,} object points")
    names = labels.grasp_types
    for t, name in enumerate(names):
        figures = split(scores[:, t], dense[:, t], objects)
        print(f"{name:18s} " + "  ".join(f"{k} {v:.3f}" for k, v in figures.items()))


if __name__ == "__main__":
    main()

"""The graspness AUC the labels allow a smooth predictor (not a test; docs/train.md "Validation").

Two predictors score each object point of a view, itself left out, and are judged as training's validation
AUC judges the network (ROC AUC per grasp type, unlabelled object points as negatives):

- ``smooth``: the positive share of its k nearest object points. It knows every other point's label,
  unlabelled ones included, so it knows where the sampled grasp points lie;
- ``graspable``: the positive share of its k nearest *labelled* points of the same object. It knows how
  graspable the surface around a point is, but not where the sampler put its grasp points: what a network
  can learn from the shape alone. Below 1 only through the unlabelled object points, which the sampler's
  density sets.

::

    python bench/auc_ceiling.py --workspace /tmp/e2 --render render:110c80db --labels label:f8497261 \\
        [--views 40] [--k 4,8,16]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.spatial import cKDTree

from graspforge.artifacts.labels import LabelsReader
from graspforge.artifacts.views import ViewsReader
from graspforge.model.validation import roc_auc
from graspforge.scene.labeling import TABLE, lift_by_instance
from graspforge.store.workspace import Workspace


def neighbour_share(points: np.ndarray, source: np.ndarray, positive: np.ndarray, k: int) -> np.ndarray:
    """(N, ...) the positive share of each of ``points`` (N, 4)'s k nearest ``source`` (M, 4) rows other than
    itself (a source row at distance 0 is the point itself); ``positive`` (M, ...) bool."""
    if len(source) <= k:
        return np.zeros((len(points), *positive.shape[1:]))
    dist, nn = cKDTree(source).query(points, k=k + 1)
    self_hit = dist[:, 0] == 0.0
    keep = np.where(self_hit[:, None], nn[:, 1:], nn[:, :k])
    return positive[keep].mean(axis=1)


def scores(name: str, points: np.ndarray, graspness: np.ndarray, k: int) -> np.ndarray:
    """(N, T) predictor ``name``'s score of each object point (``points`` (N, 4), ``graspness`` (N, T))."""
    positive = graspness == 1
    if name == "smooth":  # one search serves every type
        return neighbour_share(points, points, positive, k)
    return np.stack([neighbour_share(points, points[graspness[:, t] >= 0], positive[graspness[:, t] >= 0, t], k)
                     for t in range(graspness.shape[1])], axis=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workspace", required=True)
    ap.add_argument("--render", required=True, help="render:ID")
    ap.add_argument("--labels", required=True, help="label:ID of those views")
    ap.add_argument("--views", type=int, default=40, help="the first N training scenes' view 0")
    ap.add_argument("--k", default="4,8,16", help="comma-separated neighbour counts")
    args = ap.parse_args()
    ws = Workspace(args.workspace)
    views, labels = ViewsReader(ws.resolve(args.render)), LabelsReader(ws.resolve(args.labels))
    clouds, labelled = [], []
    for i in range(args.views):
        scene_id = f"train_{i:05d}"
        cloud = views.cloud(scene_id, 0)
        on_object = cloud.labels > TABLE
        lifted = lift_by_instance(cloud.points[on_object], cloud.labels[on_object])
        graspness = labels.view(scene_id, 0).graspness[on_object]
        clouds.append((lifted, graspness))
        labelled.append(float((graspness >= 0).any(axis=1).mean()) if len(graspness) else 0.0)
    truth = np.concatenate([graspness for _, graspness in clouds]) == 1
    shares = " ".join(f"{100 * s:.1f} %" for s in truth.mean(axis=0))
    print(f"object points labelled for some type: {100 * np.mean(labelled):.1f} % ({args.views} views); "
          f"positive share per type {shares}")
    for k in (int(v) for v in args.k.split(",")):
        for name in ("smooth", "graspable"):
            score = np.concatenate([scores(name, points, graspness, k) for points, graspness in clouds])
            aucs = [roc_auc(score[:, t], truth[:, t]) for t in range(truth.shape[1])]
            print(f"k = {k:2d} {name:9s}: AUC per type {' '.join(f'{a:.3f}' for a in aucs)}")


if __name__ == "__main__":
    main()

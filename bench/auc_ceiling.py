"""The graspness AUC the labels allow a smooth predictor (not a test; docs/train.md "Validation").

Each object point of a view is scored by the positive share of its k nearest object points, itself left
out: a predictor as smooth as the labels' own patches that knows every other point's label. Its ROC AUC
per grasp type, with unlabelled object points as negatives (the training's validation AUC), is a ceiling
for a network that sees no labels::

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
from graspforge.store.workspace import Workspace

#: Segmentation labels from this value up are objects (1 is the table, 0 the background).
FIRST_OBJECT = 2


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
    clouds = []
    for i in range(args.views):
        scene_id = f"train_{i:05d}"
        cloud = views.cloud(scene_id, 0)
        on_object = cloud.labels >= FIRST_OBJECT
        clouds.append((cloud.points[on_object], labels.view(scene_id, 0).graspness[on_object] == 1))
    n_types = clouds[0][1].shape[1]
    for k in (int(v) for v in args.k.split(",")):
        scores, truth = [[] for _ in range(n_types)], [[] for _ in range(n_types)]
        for points, positive in clouds:
            if len(points) <= k:
                continue
            _, nn = cKDTree(points).query(points, k=k + 1)  # the first neighbour is the point itself
            for t in range(n_types):
                scores[t].append(positive[nn[:, 1:], t].mean(axis=1))
                truth[t].append(positive[:, t])
        aucs = [roc_auc(np.concatenate(s), np.concatenate(y)) for s, y in zip(scores, truth)]
        shares = [float(np.concatenate(y).mean()) for y in truth]
        print(f"k = {k:2d}: AUC per type {' '.join(f'{a:.3f}' for a in aucs)}; "
              f"positive share {' '.join(f'{100 * s:.1f} %' for s in shares)}")


if __name__ == "__main__":
    main()

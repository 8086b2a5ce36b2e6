"""Validation metrics of a training run, per epoch (docs/train.md "Validation"), over the validation views:

- ROC AUC of affordance (labelled object points), objectness (every point: on an object or not) and each
  type's graspness over the object points, an unlabelled object point counting as a negative;
- the median approach and rotation error (degrees) of the pose decoded at the labelled (point, type) pairs
  against the label's, the decoder's own way (the cells head: estimated normal and most likely cell);
- the precision of the top ``TOP_K`` grasps ``Predictor.decode`` keeps per view: a hit when a label grasp of
  its type has its wrist within ``HIT_DISTANCE_M`` and its rotation within ``HIT_ANGLE_RAD``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import torch
from scipy.stats import rankdata

from graspforge.model.cells import approach_angle, decode_cells, rotation_angle
from graspforge.model.losses import GraspGeometry, dense_graspness
from graspforge.model.net import GraspNet, centre_points
from graspforge.model.predict import Predictor

TOP_K = 10
HIT_DISTANCE_M = 0.01
HIT_ANGLE_RAD = math.radians(15.0)


def roc_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Area under the ROC curve of ``scores`` for binary ``labels`` (Mann–Whitney U, ties averaged);
    NaN when one class is missing."""
    pos = labels == 1
    n_pos, n_neg = int(pos.sum()), int((~pos).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(scores)
    return float((ranks[pos].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


@torch.no_grad()
def validate(net: GraspNet, geometry: GraspGeometry, batches: Iterable[dict[str, torch.Tensor]]) -> dict[str, float]:
    """The metrics of the module docstring, keyed as ``graspforge.model.terms.VALIDATION_METRICS``."""
    predictor = Predictor(net, geometry, device=str(next(net.parameters()).device))
    n_types = net.config.n_types
    pooled: dict[str, list[np.ndarray]] = {k: [] for k in ("aff_s", "aff_l", "obj_s", "obj_l", "gr_s", "gr_l",
                                                           "approach", "rotation", "hits")}
    for batch in batches:
        out = net(centre_points(batch["points"])[0], batch["normals"])
        dense = dense_graspness(batch["graspness"], batch["segmentation"])
        for b in range(len(batch["points"])):
            view = {k: v[b] for k, v in out.items()}
            seg = batch["segmentation"][b]
            on_object = seg >= 2
            pooled["aff_s"].append(view["affordance"].softmax(-1)[:, 1][on_object].cpu().numpy())
            pooled["aff_l"].append(batch["affordance"][b][on_object].cpu().numpy())
            if "objectness" in view:
                pooled["obj_s"].append(view["objectness"].softmax(-1)[:, 1].cpu().numpy())
                pooled["obj_l"].append(on_object.long().cpu().numpy())
            pooled["gr_s"].append(view["graspness"].softmax(-1)[..., 1][on_object].cpu().numpy())
            pooled["gr_l"].append(dense[b][on_object].cpu().numpy())
            _pose_errors(predictor, batch, b, view, pooled)
    net.train()
    return _summarise(pooled, n_types)


def _pose_errors(predictor: Predictor, batch: dict[str, torch.Tensor], b: int, view: dict[str, torch.Tensor],
                 pooled: dict[str, list[np.ndarray]]) -> None:
    """Adds view ``b``'s approach and rotation errors at its targets and its top-K hits to ``pooled``."""
    mine = batch["target_batch"] == b
    rows, types = batch["target_point"][mine], batch["target_type"][mine]
    quat_t, depth_t = batch["quat"][mine], batch["depth_m"][mine]
    x, viewpoint = batch["points"][b], batch["viewpoint"][b].cpu().numpy().astype(float)
    config = predictor.net.config
    if len(rows):
        if config.head == "cells":
            bins = torch.tensor(config.depth_bins_m, dtype=x.dtype, device=x.device)
            _, _, quat = decode_cells(view["cells"][rows, types], view["residual"][rows, types],
                                      -batch["normals"][b][rows], batch["tangents"][b][rows], bins,
                                      config.rotation_bins)
        else:
            quat = view["quat"][rows, types]
        pooled["approach"].append(np.degrees(approach_angle(quat.double(), quat_t.double()).cpu().numpy()))
        pooled["rotation"].append(np.degrees(rotation_angle(quat.double(), quat_t.double()).cpu().numpy()))
    cam = np.eye(4)
    cam[:3, 3] = viewpoint
    field = predictor.field_from_output(x, view, viewpoint, batch["normals"][b])
    grasps = predictor.decode(x.cpu().numpy(), field, cam, top_k=TOP_K)
    if not grasps:
        return
    label_wrist = predictor.geometry.wrist_pos(x[rows], depth_t, quat_t, types).cpu()
    hits = []
    for g in grasps:
        same = types.cpu() == g.type_index
        near = (label_wrist[same] - torch.from_numpy(g.wrist_pos).float()).norm(dim=-1) <= HIT_DISTANCE_M
        turned = rotation_angle(quat_t.cpu()[same].double(), torch.from_numpy(g.wrist_quat)[None].expand(
            int(same.sum()), 4)) <= HIT_ANGLE_RAD
        hits.append(bool((near & turned).any()))
    pooled["hits"].append(np.asarray(hits))


def _summarise(pooled: dict[str, list[np.ndarray]], n_types: int) -> dict[str, float]:
    def cat(key: str) -> np.ndarray:
        return np.concatenate(pooled[key]) if pooled[key] else np.zeros(0)

    def median(key: str) -> float:
        values = cat(key)
        return float(np.median(values)) if len(values) else math.nan

    a_s, a_l = cat("aff_s"), cat("aff_l")
    result = {"val_auc_affordance": roc_auc(a_s[a_l >= 0], a_l[a_l >= 0]),
              "val_auc_objectness": roc_auc(cat("obj_s"), cat("obj_l")) if pooled["obj_s"] else math.nan}
    g_s = np.concatenate(pooled["gr_s"]) if pooled["gr_s"] else np.zeros((0, n_types))
    g_l = np.concatenate(pooled["gr_l"]) if pooled["gr_l"] else np.zeros((0, n_types))
    for c in range(n_types):
        known = g_l[:, c] >= 0
        result[f"val_auc_graspness_{c}"] = roc_auc(g_s[known, c], g_l[known, c])
    hits = cat("hits")
    result.update(val_approach_error_deg=median("approach"), val_rotation_error_deg=median("rotation"),
                  val_top10_precision=float(hits.mean()) if len(hits) else math.nan)
    return result

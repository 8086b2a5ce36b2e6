"""The grasp network (paper §V-A..C): PointNet++ MSG backbone and per-point MLP heads.

Input: one view's points (B, N, 3) metres, world frame, centred on the cloud's mean (``centre_points``), and
with ``normals_input`` their estimated outward normals (B, N, 3) (``graspforge.model.normals.estimate_normals``).
Output per point: affordance logits (2), graspness logits per grasp type (T, 2), J joint angles per type
normalised (``graspforge.scene.labeling.normalise_theta``: 0 open, 1 close), and the pose, by ``head``:

- ``regression`` (the paper's): per type the grasp depth (in units of ``depth_scale_m``) and the wrist
  quaternion (w, x, y, z, world frame, normalised);
- ``cells`` (the seeded decoder, docs/train.md "Pose cells"): objectness logits (2), and per type logits
  over the C = D × R (depth, in-plane rotation) cells of ``graspforge.model.cells`` and R residual angles
  (one per rotation bin, in bin widths); the approach comes from the surface normal at decoding.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
from torch import nn

from graspforge.model.context import object_pieces, piece_context
from graspforge.model.pointnet2 import PointNet2MSG, mlp

#: The pose heads (module docstring).
HEADS = ("regression", "cells")


@dataclass
class NetConfig:
    """Width and sampling of the network; ``width`` scales every MLP (1.0: the sizes below); ``norm``: a
    LayerNorm after every hidden Linear of the backbone (PointNet++'s BatchNorm, per point);
    ``object_context``: the heads also read the mean and max feature of the point's object piece
    (``graspforge.model.context``)."""

    width: float = 1.0
    centres: tuple[int, ...] = (1024, 256, 64, 16)
    radii: tuple[tuple[float, ...], ...] = ((0.01, 0.02, 0.04), (0.02, 0.04, 0.08), (0.04, 0.08, 0.16),
                                            (0.08, 0.16, 0.32))
    neighbours: tuple[tuple[int, ...], ...] = ((16, 32, 64), (16, 32, 64), (16, 32, 64), (16, 32, 64))
    sa_channels: tuple[tuple[int, ...], ...] = ((32, 32, 64), (64, 64, 128), (128, 128, 256), (256, 256, 512))
    fp_channels: tuple[tuple[int, ...], ...] = ((256, 256), (256, 256), (256, 128), (128, 128))
    head_channels: int = 128
    n_types: int = 5
    n_joints: int = 20
    depth_scale_m: float = 0.01
    head: str = "regression"
    depth_bins_m: tuple[float, ...] = ()
    rotation_bins: int = 12
    normals_input: bool = False
    norm: bool = False
    object_context: bool = False

    def __post_init__(self) -> None:
        if self.head not in HEADS:
            raise ValueError(f"head must be one of {', '.join(HEADS)}, got {self.head!r}")
        if self.head == "cells" and (not self.depth_bins_m or self.rotation_bins < 1):
            raise ValueError("the cells head needs depth_bins_m and rotation_bins >= 1")

    @property
    def n_cells(self) -> int:
        """C: the (depth, rotation) cells of the cells head."""
        return len(self.depth_bins_m) * self.rotation_bins

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> NetConfig:
        def tuples(v):
            return tuple(tuples(x) for x in v) if isinstance(v, list) else v
        return cls(**{k: tuples(v) for k, v in data.items()})


def _scaled(channels: tuple[int, ...], width: float) -> list[int]:
    return [max(4, round(c * width)) for c in channels]


def centre_points(points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, N, 3) → (points minus their mean (B, N, 3), the mean (B, 1, 3)): the network's input normalisation."""
    mean = points.mean(1, keepdim=True)
    return points - mean, mean


class GraspNet(nn.Module):
    """``forward(points (B, N, 3) centred, normals (B, N, 3) or None)`` → dict of per-point outputs:
    ``affordance`` (B, N, 2) and ``graspness`` (B, N, T, 2) logits, ``theta`` (B, N, T, J) normalised; with the
    regression head ``depth`` (B, N, T) in ``depth_scale_m`` and ``quat`` (B, N, T, 4) unit; with the cells head
    ``objectness`` (B, N, 2) logits, ``cells`` (B, N, T, C) logits and ``residual`` (B, N, T, R) in bin widths."""

    def __init__(self, config: NetConfig) -> None:
        super().__init__()
        self.config = c = config
        levels = [{"centres": n, "radii": r, "neighbours": k,
                   "mlps": [_scaled(c.sa_channels[i], c.width * (1 + j) / 2) for j in range(len(r))]}
                  for i, (n, r, k) in enumerate(zip(c.centres, c.radii, c.neighbours))]
        self.backbone = PointNet2MSG(levels, [_scaled(fp, c.width) for fp in c.fp_channels], 3 * c.normals_input,
                                     norm=c.norm)
        f, h, t, j = self.backbone.out_channels, max(4, round(c.head_channels * c.width)), c.n_types, c.n_joints
        f *= 3 if c.object_context else 1
        cells = c.head == "cells"
        self.segment = mlp([f, h, 2 + 2 * t + 2 * cells], last_plain=True, norm=False)
        self.regress = mlp([f, h, h, t * self._pose_channels()], last_plain=True, norm=False)
        if not cells:
            with torch.no_grad():  # start quaternions near identity, so the normalisation is well conditioned
                self.regress[-1].bias.view(t, 1 + 4 + j)[:, 1].fill_(1.0)

    def _pose_channels(self) -> int:
        c = self.config
        return c.n_joints + (1 + 4 if c.head == "regression" else c.n_cells + c.rotation_bins)

    def forward(self, points: torch.Tensor, normals: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        b, n, _ = points.shape
        c, t, j = self.config, self.config.n_types, self.config.n_joints
        if c.normals_input and normals is None:
            raise ValueError("this network reads the points' normals: pass normals (B, N, 3)")
        feats = self.backbone(points, normals if c.normals_input else None)
        if c.object_context:
            feats = torch.cat([feats, piece_context(feats, object_pieces(points))], -1)
        seg = self.segment(feats)
        reg = self.regress(feats).view(b, n, t, self._pose_channels())
        out = {"affordance": seg[..., :2], "graspness": seg[..., 2:2 + 2 * t].reshape(b, n, t, 2),
               "theta": reg[..., -j:]}
        if c.head == "regression":
            quat = reg[..., 1:5]
            out.update(depth=reg[..., 0], quat=quat / quat.norm(dim=-1, keepdim=True).clamp_min(1e-6))
        else:
            out.update(objectness=seg[..., -2:], cells=reg[..., :c.n_cells],
                       residual=reg[..., c.n_cells:c.n_cells + c.rotation_bins])
        return out

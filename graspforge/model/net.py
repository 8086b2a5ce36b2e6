"""The grasp network (paper §V-A..C): PointNet++ MSG backbone and per-point MLP heads.

Input: one view's points (B, N, 3) metres, world frame, centred on the cloud's mean (``centre_points``).
Output per point: affordance logits (2), graspness logits per grasp type (T, 2), and per type the grasp
depth (in units of ``depth_scale_m``), the wrist quaternion (w, x, y, z, world frame, normalised) and
J joint angles normalised per type (``graspforge.scene.labeling.normalise_theta``: 0 open, 1 close).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
from torch import nn

from graspforge.model.pointnet2 import PointNet2MSG, mlp


@dataclass
class NetConfig:
    """Width and sampling of the network; ``width`` scales every MLP (1.0: the sizes below)."""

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
    """``forward(points (B, N, 3) centred)`` → dict of per-point outputs:
    ``affordance`` (B, N, 2) and ``graspness`` (B, N, T, 2) logits, ``depth`` (B, N, T) in ``depth_scale_m``,
    ``quat`` (B, N, T, 4) unit, ``theta`` (B, N, T, J) normalised."""

    def __init__(self, config: NetConfig) -> None:
        super().__init__()
        self.config = c = config
        levels = [{"centres": n, "radii": r, "neighbours": k,
                   "mlps": [_scaled(c.sa_channels[i], c.width * (1 + j) / 2) for j in range(len(r))]}
                  for i, (n, r, k) in enumerate(zip(c.centres, c.radii, c.neighbours))]
        self.backbone = PointNet2MSG(levels, [_scaled(fp, c.width) for fp in c.fp_channels])
        f, h, t, j = self.backbone.out_channels, max(4, round(c.head_channels * c.width)), c.n_types, c.n_joints
        self.segment = mlp([f, h, 2 + 2 * t], last_plain=True, norm=False)
        self.regress = mlp([f, h, h, t * (1 + 4 + j)], last_plain=True, norm=False)
        with torch.no_grad():  # start quaternions near identity, so the normalisation is well conditioned
            self.regress[-1].bias.view(t, 1 + 4 + j)[:, 1].fill_(1.0)

    def forward(self, points: torch.Tensor) -> dict[str, torch.Tensor]:
        b, n, _ = points.shape
        t, j = self.config.n_types, self.config.n_joints
        feats = self.backbone(points)
        seg = self.segment(feats)
        reg = self.regress(feats).view(b, n, t, 1 + 4 + j)
        quat = reg[..., 1:5]
        return {"affordance": seg[..., :2], "graspness": seg[..., 2:].reshape(b, n, t, 2), "depth": reg[..., 0],
                "quat": quat / quat.norm(dim=-1, keepdim=True).clamp_min(1e-6), "theta": reg[..., 5:]}

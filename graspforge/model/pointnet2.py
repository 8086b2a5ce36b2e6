"""PointNet++ with multi-scale grouping (Qi et al. 2017) in plain torch: the same code on CPU and CUDA.

Farthest-point sampling is the usual greedy loop; the ball query finds each centre's ``k`` nearest points
within the radius with a masked ``topk`` over chunks of centres, so memory is ``chunk × N`` per sample
instead of the ``S × N`` sort of the well-known pure-torch version, and one search serves all of a level's
radii. Points are (B, N, 3)
metres; features (B, N, C) channels-last.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import torch
from torch import nn


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """torch's intra-op CPU threads set to min(``n``, the current setting) inside the block, restored after."""
    before = torch.get_num_threads()
    torch.set_num_threads(max(1, min(n, before)))
    try:
        yield
    finally:
        torch.set_num_threads(before)


@torch.no_grad()
def farthest_point_sample(xyz: torch.Tensor, n_samples: int) -> torch.Tensor:
    """(B, N, 3) points → (B, S) int64 indices by greedy farthest-point sampling, starting at point 0.

    The coordinates are held as three contiguous (B, N) columns and every step updates the squared distances
    in place, (x − cₓ)² + (y − c_y)² + (z − c_z)² in that order (≈ 0.13 ms per step at N = 40,000 on one core,
    3× the strided (B, N, 3) form). On CPU the loop runs on one torch thread: a second one does not speed
    its small kernels up, and while the other core is busy it made them 100× slower (measured).
    """
    b, n, _ = xyz.shape
    cols = xyz.transpose(1, 2).contiguous()  # (B, 3, N)
    idx = torch.zeros(b, n_samples, dtype=torch.long, device=xyz.device)
    dist = torch.full((b, n), float("inf"), dtype=xyz.dtype, device=xyz.device)
    step, diff = torch.empty_like(dist), torch.empty_like(dist)
    last = torch.zeros(b, dtype=torch.long, device=xyz.device)
    rows = torch.arange(b, device=xyz.device)
    with torch_threads(1 if xyz.device.type == "cpu" else torch.get_num_threads()):
        for i in range(n_samples):
            idx[:, i] = last
            centre = xyz[rows, last]  # (B, 3)
            torch.sub(cols[:, 0], centre[:, 0:1], out=step).square_()
            for axis in (1, 2):
                torch.sub(cols[:, axis], centre[:, axis:axis + 1], out=diff)
                step.addcmul_(diff, diff)
            torch.minimum(dist, step, out=dist)
            last = dist.argmax(-1)
    return idx


def knn(query: torch.Tensor, points: torch.Tensor, k: int, chunk: int = 2048) -> tuple[torch.Tensor, torch.Tensor]:
    """The ``k`` nearest of ``points`` (B, N, 3) to each of ``query`` (B, S, 3): distances (B, S, k) and
    int64 indices (B, S, k), nearest first; ``topk`` over chunks of queries (memory ``chunk × N`` per sample)."""
    k = min(k, points.shape[1])
    dists, idxs = [], []
    for start in range(0, query.shape[1], chunk):
        d = torch.cdist(query[:, start:start + chunk], points)
        d, i = d.min(-1, keepdim=True) if k == 1 else d.topk(k, dim=-1, largest=False)
        dists.append(d)
        idxs.append(i)
    return torch.cat(dists, 1), torch.cat(idxs, 1)


def nearest(query: torch.Tensor, points: torch.Tensor, chunk: int = 2048) -> tuple[torch.Tensor, torch.Tensor]:
    """The nearest of ``points`` (B, N, 3) to each of ``query`` (B, S, 3): distances (B, S), differentiable in
    both, and int64 indices (B, S). The search runs without autograd (``knn``); the distance is then recomputed
    on the gathered nearest points, so backward costs O(S) instead of the O(S × N) of the full distance matrix
    (same value and gradient: a minimum's gradient flows only to its argmin)."""
    with torch.no_grad():
        idx = knn(query.detach(), points.detach(), 1, chunk)[1][..., 0]
    nearest_points = torch.gather(points, 1, idx[..., None].expand(-1, -1, 3))
    return torch.linalg.vector_norm(query - nearest_points, dim=-1), idx


def ball_query(xyz: torch.Tensor, centres: torch.Tensor, radii: Sequence[float], ks: Sequence[int]
               ) -> list[torch.Tensor]:
    """Per (radius, k) pair: (B, S, k) int64 indices into ``xyz`` (B, N, 3), each centre's (B, S, 3) ``k``
    nearest points within ``radius`` (a masked top-k); missing neighbours repeat the nearest one (the centre
    itself when it is one of the points). One ``knn`` for the largest k serves every pair: its first k
    columns are the k nearest (sorted), so the result is each pair's own top-k up to the order of points at
    exactly equal distance."""
    dist, idx = knn(centres, xyz, max(ks), chunk=256)
    out = []
    for radius, k in zip(radii, ks):
        d, i = dist[..., :k], idx[..., :k]
        out.append(torch.where(d > radius, i[..., :1], i))
    return out


def gather(values: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """values (B, N, C), idx (B, ...) → (B, ..., C)."""
    b = values.shape[0]
    flat = idx.reshape(b, -1)
    picked = torch.gather(values, 1, flat[..., None].expand(-1, -1, values.shape[-1]))
    return picked.reshape(*idx.shape, values.shape[-1])


def mlp(channels: Sequence[int], last_plain: bool = False, norm: bool = False) -> nn.Sequential:
    """Pointwise (channels-last) Linear → LayerNorm (``norm``) → ReLU layers; ``last_plain``: the last one a
    bare Linear."""
    layers: list[nn.Module] = []
    for i, (a, c) in enumerate(zip(channels[:-1], channels[1:])):
        layers.append(nn.Linear(a, c))
        if not (last_plain and i == len(channels) - 2):
            layers += [nn.LayerNorm(c), nn.ReLU()] if norm else [nn.ReLU()]
    return nn.Sequential(*layers)


class SetAbstractionMSG(nn.Module):
    """FPS to ``n_centres``, then per radius: ball query, group (relative xyz ++ features), MLP, max-pool."""

    def __init__(self, n_centres: int, radii: Sequence[float], n_neighbours: Sequence[int], in_channels: int,
                 mlps: Sequence[Sequence[int]], norm: bool = False) -> None:
        super().__init__()
        self.n_centres, self.radii, self.n_neighbours = n_centres, list(radii), list(n_neighbours)
        self.mlps = nn.ModuleList(mlp([in_channels + 3, *m], norm=norm) for m in mlps)
        self.out_channels = sum(m[-1] for m in mlps)

    def forward(self, xyz: torch.Tensor, features: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """xyz (B, N, 3), features (B, N, C) or None → centres (B, S, 3), features (B, S, C')."""
        centres = gather(xyz, farthest_point_sample(xyz, min(self.n_centres, xyz.shape[1])))
        outs = []
        groups = ball_query(xyz, centres, self.radii, self.n_neighbours)
        for radius, idx, layer in zip(self.radii, groups, self.mlps):
            grouped = (gather(xyz, idx) - centres[:, :, None]) / radius
            if features is not None:
                grouped = torch.cat([grouped, gather(features, idx)], -1)
            outs.append(layer(grouped).amax(2))
        return centres, torch.cat(outs, -1)


class FeaturePropagation(nn.Module):
    """Inverse-distance interpolation of coarse features onto finer points (3 nearest), skip concat, MLP."""

    def __init__(self, in_channels: int, channels: Sequence[int], norm: bool = False) -> None:
        super().__init__()
        self.mlp = mlp([in_channels, *channels], norm=norm)

    def forward(self, fine_xyz: torch.Tensor, coarse_xyz: torch.Tensor, fine_features: torch.Tensor | None,
                coarse_features: torch.Tensor) -> torch.Tensor:
        dist, idx = knn(fine_xyz, coarse_xyz, 3)
        w = 1.0 / (dist + 1e-8)
        w = w / w.sum(-1, keepdim=True)
        interpolated = (gather(coarse_features, idx) * w[..., None]).sum(2)
        if fine_features is not None:
            interpolated = torch.cat([interpolated, fine_features], -1)
        return self.mlp(interpolated)


class PointNet2MSG(nn.Module):
    """Set-abstraction levels (MSG) then feature propagation back to every input point: (B, N, 3) and
    optional per-point input features (B, N, ``in_features``) → (B, N, C)."""

    def __init__(self, levels: Sequence[dict], fp_channels: Sequence[Sequence[int]], in_features: int = 0,
                 norm: bool = False) -> None:
        super().__init__()
        self.sa = nn.ModuleList()
        self.in_features = in_features
        channels = [in_features]
        for level in levels:
            sa = SetAbstractionMSG(level["centres"], level["radii"], level["neighbours"], channels[-1], level["mlps"],
                                   norm)
            self.sa.append(sa)
            channels.append(sa.out_channels)
        self.fp = nn.ModuleList()
        coarse = channels[-1]
        for i, fp in enumerate(fp_channels):
            fine = len(levels) - 1 - i
            skip = 3 + in_features if fine == 0 else channels[fine]  # the finest: the points' own xyz (+ features)
            self.fp.append(FeaturePropagation(coarse + skip, fp, norm))
            coarse = fp[-1]
        if len(fp_channels) != len(levels):
            raise ValueError("one feature-propagation level per set-abstraction level")
        self.out_channels = coarse

    def forward(self, xyz: torch.Tensor, features: torch.Tensor | None = None) -> torch.Tensor:
        xyzs, feats = [xyz], [features]
        for sa in self.sa:
            c, f = sa(xyzs[-1], feats[-1])
            xyzs.append(c)
            feats.append(f)
        f = feats[-1]
        for i, fp in enumerate(self.fp):
            fine = len(self.sa) - 1 - i
            if fine == 0:
                skip = xyz / 0.1 if features is None else torch.cat([xyz / 0.1, features], -1)
            else:
                skip = feats[fine]
            f = fp(xyzs[fine], xyzs[fine + 1], skip, f)
        return f

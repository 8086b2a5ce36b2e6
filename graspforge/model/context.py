"""Object context for the per-point heads: what the object a point lies on is like as a whole.

A grasp type's graspness is partly a property of the whole object (its size, how it lies, how crowded it
stands), which a point's own feature carries only through the backbone's coarse levels. ``object_pieces``
splits a view into the table (points within ``TABLE_BAND_M`` of ``table_height``, the table height
``Predictor`` reads too) and the connected pieces of the rest (points linked when closer than ``LINK_M``: an
object, or objects that touch); ``piece_context`` gives every point the mean and the max of the features
over its piece. Both are read from the points alone, so training and prediction see the same pieces; no
segmentation label is used.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

#: The table top is this quantile of a view's point heights: the table is most of a cropped view.
TABLE_QUANTILE = 0.01
#: Points at most this high above the table top are the table.
TABLE_BAND_M = 0.005
#: Points closer than this are one piece: 1 cm leaves 8 % of the object points of cpu-mini views in pieces of
#: under 20 points, 1.5 cm 1 % (and 95 % of them in the piece of their own object), 3 cm merges neighbours.
LINK_M = 0.015


def table_height(z: np.ndarray) -> float:
    """The table top's height of one view from its points' heights ``z`` (N,) (``TABLE_QUANTILE``)."""
    return float(np.quantile(z, TABLE_QUANTILE))


@torch.no_grad()
def object_pieces(points: torch.Tensor, link_m: float = LINK_M) -> torch.Tensor:
    """(B, N, 3) points (z up) → (B, N) int64 piece per point: 0 for the table, 1… for the connected pieces of
    the points above it (numbered within each view)."""
    out = torch.zeros(points.shape[:2], dtype=torch.long)
    for b, xyz in enumerate(points.cpu().double().numpy()):
        above = np.flatnonzero(xyz[:, 2] > table_height(xyz[:, 2]) + TABLE_BAND_M)
        if not len(above):
            continue
        pairs = cKDTree(xyz[above]).query_pairs(link_m, output_type="ndarray")
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(above), len(above)))
        out[b, above] = torch.from_numpy(connected_components(graph, directed=False)[1].astype(np.int64) + 1)
    return out.to(points.device)


def piece_context(features: torch.Tensor, pieces: torch.Tensor) -> torch.Tensor:
    """(B, N, C) features and (B, N) pieces → (B, N, 2C): each point's piece's mean and max feature."""
    b, n, c = features.shape
    ids = (pieces + torch.arange(b, device=pieces.device)[:, None] * (int(pieces.max()) + 1)).reshape(-1)
    flat = features.reshape(-1, c)
    k = int(ids.max()) + 1
    index = ids[:, None].expand(-1, c)
    total = flat.new_zeros(k, c).index_add_(0, ids, flat)
    count = torch.bincount(ids, minlength=k).clamp_min(1).to(flat.dtype)[:, None]
    peak = flat.new_zeros(k, c).scatter_reduce(0, index, flat, reduce="amax", include_self=False)
    return torch.cat([(total / count)[ids], peak[ids]], -1).reshape(b, n, 2 * c)


"""The paper's training losses (§V-B..D), each a function over plain tensors; docs/train.md says how each
formula is read. Units: metres, radians; quaternions (w, x, y, z), palm → world."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from graspforge.hand.layer import HandLayer, quat_to_matrix_torch
from graspforge.hand.spec import HandSpec
from graspforge.model.pointnet2 import nearest
from graspforge.scene.labeling import theta_span

#: Finds the nearest scene point of every vertex: detached vertices (M, V, 3) -> int64 rows (M, V) of the
#: grasp's scene points.
NearestSearch = Callable[[torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class LossWeights:
    """Class weights and λ's of the paper (§V-B..D, §VI-A), and the cells head's: ``objectness``, ``cell``
    (cross-entropy over the pose cells), ``residual`` (smooth-L1 of the in-bin angle) and ``cell_theta``
    (θ's squared error averaged over joints, so no term dominates by the joint count)."""

    affordance_positive: float = 5.0
    graspness_positive: float = 10.0
    table_fraction: float = 0.05
    depth: float = 10.0
    quat: float = 1.0
    theta: float = 10.0
    contact: float = 5.0
    collision: float = 1.0
    contact_threshold_m: float = 0.005
    objectness: float = 1.0
    cell: float = 1.0
    residual: float = 1.0
    cell_theta: float = 1.0


def weighted_ce(logits: torch.Tensor, labels: torch.Tensor, positive_weight: float) -> torch.Tensor:
    """Two-class cross-entropy, ``logits`` (M, 2), ``labels`` (M,) 1 / 0 / -1 (ignored), weights
    (negative 1, positive ``positive_weight``); mean Σ wᵢ·ℓᵢ / Σ wᵢ over the known labels (0 when none)."""
    labels = labels.long()
    if not bool((labels >= 0).any()):
        return logits.sum() * 0.0
    weight = torch.tensor([1.0, positive_weight], dtype=logits.dtype, device=logits.device)
    return F.cross_entropy(logits.float(), labels, weight=weight.float(), ignore_index=-1)


def table_negatives(segmentation: torch.Tensor, fraction: float, generator: torch.Generator) -> torch.Tensor:
    """(B, N) bool: a random ``fraction`` of the table points (segmentation label 1) of each view."""
    draw = torch.rand(segmentation.shape, generator=generator).to(segmentation.device)
    return (segmentation == 1) & (draw < fraction)


def segmentation_loss(affordance_logits: torch.Tensor, graspness_logits: torch.Tensor, affordance: torch.Tensor,
                      graspness: torch.Tensor, table_sample: torch.Tensor, segmentation: torch.Tensor,
                      weights: LossWeights) -> tuple[torch.Tensor, torch.Tensor]:
    """L_seg's two terms (affordance, graspness). Logits (B, N, 2) and (B, N, T, 2); labels (B, N) and
    (B, N, T) int8; table points count only where ``table_sample`` (B, N) picked them, as negatives."""
    table = segmentation == 1
    aff = torch.where(table, torch.where(table_sample, 0, -1), affordance.long())
    grs = torch.where(table[..., None], torch.where(table_sample[..., None], 0, -1), graspness.long())
    return (weighted_ce(affordance_logits.reshape(-1, 2), aff.reshape(-1), weights.affordance_positive),
            weighted_ce(graspness_logits.reshape(-1, 2), grs.reshape(-1), weights.graspness_positive))


def reconstruction_loss(depth: torch.Tensor, quat: torch.Tensor, theta: torch.Tensor, depth_target: torch.Tensor,
                        quat_target: torch.Tensor, theta_target: torch.Tensor, weights: LossWeights
                        ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """L_rec's terms over K positive (point, type) pairs, each the mean over pairs: λ1·smooth-L1 (β = 1) of the
    depth (both in the network's depth unit), λ2·(−(2⟨q, q̂⟩² − 1)), λ3·‖θ − θ̂‖² (normalised θ, summed
    over joints). Inputs (K,), (K, 4) unit, (K, J)."""
    if depth.numel() == 0:
        zero = depth.sum() * 0.0
        return zero, zero, zero
    dot = (quat.float() * quat_target).sum(-1)
    return (weights.depth * F.smooth_l1_loss(depth.float(), depth_target, beta=1.0),
            weights.quat * (-(2 * dot**2 - 1)).mean(),
            weights.theta * ((theta.float() - theta_target) ** 2).sum(-1).mean())


def dense_graspness(graspness: torch.Tensor, segmentation: torch.Tensor) -> torch.Tensor:
    """(B, N, T) graspness labels with every unlabelled object point a negative: a view's object points
    were labelled only near the sampled grasp points, so "no label" on an object is read as "no grasp
    known here"; ranked by the resulting score, points keep their order of graspable fraction."""
    on_object = (segmentation >= 2)[..., None]
    return torch.where(on_object & (graspness < 0), torch.zeros_like(graspness), graspness)


def objectness_loss(logits: torch.Tensor, segmentation: torch.Tensor) -> torch.Tensor:
    """Cross-entropy of the objectness logits (B, N, 2) against object (segmentation ≥ 2) or not, every point."""
    return F.cross_entropy(logits.reshape(-1, 2).float(), (segmentation >= 2).long().reshape(-1))


def cell_loss(cell_logits: torch.Tensor, residual: torch.Tensor, cell_target: torch.Tensor,
              residual_target: torch.Tensor, n_rotations: int, weights: LossWeights
              ) -> tuple[torch.Tensor, torch.Tensor]:
    """The cells head's pose terms over K positive (point, type) pairs: λ·cross-entropy of the cell logits
    (K, C) against the target cells (K,), and λ·smooth-L1 (β = 0.1) of the residual (K, R) of the target's
    rotation bin against ``residual_target`` (K,) (both in bin widths). Zero when K = 0."""
    if not len(cell_target):
        zero = cell_logits.sum() * 0.0
        return zero, zero
    rot_bin = cell_target % n_rotations
    picked = residual.gather(1, rot_bin[:, None])[:, 0]
    return (weights.cell * F.cross_entropy(cell_logits.float(), cell_target),
            weights.residual * F.smooth_l1_loss(picked.float(), residual_target.float(), beta=0.1))


def contact_normaliser(distance_m: torch.Tensor) -> torch.Tensor:
    """The paper's f(D) = 1 − 2·sigmoid(2D − 0.5), D in millimetres (1 at D = −∞ … 0.245 at D = 0 … −1)."""
    return 1 - 2 * torch.sigmoid(2 * distance_m * 1000.0 - 0.5)


def contact_loss(contact_vertices: torch.Tensor, scene_points: torch.Tensor, threshold_m: float) -> torch.Tensor:
    """(M,) per grasp: Σᵢ f(T) − f(Dᵢ) over the scene points i whose distance Dᵢ to the grasp's contact part,
    ``contact_vertices`` (M, K, 3), is at most T = ``threshold_m``; ``scene_points`` (M, P, 3). Each term is
    0 at D = T and −1.245 at D = 0 (f in mm, T = 5 mm): it pulls the contact part onto the points it nearly
    touches, and a point entering the band only lowers the loss."""
    dist, _ = nearest(scene_points, contact_vertices)
    near = dist <= threshold_m
    term = contact_normaliser(torch.tensor(threshold_m, dtype=dist.dtype)) - contact_normaliser(dist)
    return torch.where(near, term, torch.zeros_like(dist)).sum(-1)


def signed_distance(vertices: torch.Tensor, scene_points: torch.Tensor, scene_normals: torch.Tensor,
                    table_z: float | None = 0.0, band_m: float | None = None,
                    search: NearestSearch | None = None) -> torch.Tensor:
    """(M, V) signed distance of ``vertices`` (M, V, 3) to the scene: to the nearest of ``scene_points``
    (M, P, 3) along its outward normal (M, P, 3), and to the table plane z = ``table_z`` (None: no table);
    the smaller of the two. ``band_m``: a vertex farther than this from its nearest point counts as outside
    (for partial surfaces, e.g. one observed view, whose normals say nothing about points far away).
    ``search``: finds the nearest scene point of each vertex (default: ``nearest``'s exhaustive search)."""
    idx = nearest(vertices, scene_points)[1] if search is None else search(vertices.detach())
    offset = vertices - torch.gather(scene_points, 1, idx[..., None].expand(-1, -1, 3))
    sd = (offset * torch.gather(scene_normals, 1, idx[..., None].expand(-1, -1, 3))).sum(-1)
    if band_m is not None:
        dist = torch.linalg.vector_norm(offset, dim=-1)
        sd = torch.where(dist > band_m, dist, sd)
    return sd if table_z is None else torch.minimum(sd, vertices[..., 2] - table_z)


def collision_loss(vertices: torch.Tensor, scene_points: torch.Tensor, scene_normals: torch.Tensor,
                   table_z: float | None = 0.0, band_m: float | None = None,
                   search: NearestSearch | None = None) -> torch.Tensor:
    """(M,) per grasp: Σⱼ −min(D_s(Vⱼ), 0) over its hand vertices (M, V, 3), metres (``signed_distance``)."""
    return (-signed_distance(vertices, scene_points, scene_normals, table_z, band_m, search).clamp_max(0.0)).sum(-1)


class GraspGeometry(torch.nn.Module):
    """Predicted grasps → hand surface: wrist pose from (point, depth, quat), θ from its normalised value.

    ``wrist_pos = p + d·a − R·g`` with R the palm → world rotation, a = R[:, 0] the approach axis and g the
    type's palm-frame grasp centre (docs/sample.md "Depth")."""

    def __init__(self, hand: HandSpec) -> None:
        super().__init__()
        self.hand = hand
        self.layer = HandLayer(hand).float()
        open_, span = theta_span(hand)
        self.register_buffer("theta_open", torch.tensor(open_, dtype=torch.float32))
        self.register_buffer("theta_span", torch.tensor(span, dtype=torch.float32))
        self.register_buffer("centres", torch.tensor(
            np.array([hand.grasp_centre_of(g.name) for g in hand.grasp_types]), dtype=torch.float32))
        self.register_buffer("lower", torch.tensor(np.asarray(hand.lower), dtype=torch.float32))
        self.register_buffer("upper", torch.tensor(np.asarray(hand.upper), dtype=torch.float32))

    def theta_rad(self, theta_normalised: torch.Tensor, type_index: torch.Tensor) -> torch.Tensor:
        """(M, J) normalised → radians (``denormalise_theta``)."""
        return self.theta_open[type_index] + theta_normalised * self.theta_span[type_index]

    def wrist_pos(self, point: torch.Tensor, depth_m: torch.Tensor, quat: torch.Tensor,
                  type_index: torch.Tensor) -> torch.Tensor:
        """(M, 3) wrist position, world frame, from grasp points (M, 3), depths (M,) m, quats (M, 4)."""
        rot = quat_to_matrix_torch(quat)
        return point + depth_m[:, None] * rot[:, :, 0] - (rot @ self.centres[type_index][:, :, None])[..., 0]

    def losses(self, wrist_pos: torch.Tensor, quat: torch.Tensor, theta_rad: torch.Tensor, type_index: torch.Tensor,
               scene_points: torch.Tensor, scene_normals: torch.Tensor, threshold_m: float,
               table_z: float | None = 0.0, band_m: float | None = None, search: NearestSearch | None = None
               ) -> tuple[torch.Tensor, torch.Tensor]:
        """Per grasp (M,): the contact term (``contact_loss`` on the type's contact part) and the collision
        term (``collision_loss`` on all hand vertices, nearest scene points found by ``search``, default
        exhaustive) against ``scene_points``/``scene_normals`` (M, P, 3).

        The contact term looks only at the contact vertices with a scene point within T (their nearest
        point, from the collision term's search): a point within T of the contact part is within T of its
        nearest contact vertex, which therefore has a point within T, so the sum is the one over the whole
        part (tested), at a fraction of its cost when few vertices touch."""
        verts, _, _, _ = self.layer.vertices(wrist_pos, quat, theta_rad)
        detached = verts.detach()
        idx = nearest(detached, scene_points.detach())[1] if search is None else search(detached)
        gap = torch.linalg.vector_norm(detached - torch.gather(scene_points.detach(), 1, idx[..., None].expand(
            -1, -1, 3)), dim=-1)  # (M, V) m, each vertex to its nearest point (a farther one outside the band)
        contact = torch.zeros(len(type_index), dtype=verts.dtype, device=verts.device)
        for t, grasp_type in enumerate(self.hand.grasp_types):
            rows = torch.nonzero(type_index == t)[:, 0]
            if len(rows):
                part = self.layer.contact_index(grasp_type.name)
                touching = gap[rows][:, part] <= threshold_m * (1 + 1e-4)  # (R, K); the slack keeps it a superset
                width = int(touching.sum(-1).max())
                if width == 0:
                    continue
                first = touching.to(torch.int8).argsort(dim=-1, descending=True, stable=True)[:, :width]  # (R, A)
                chosen = part[first]
                picked = torch.gather(verts[rows], 1, chosen[..., None].expand(-1, -1, 3))
                far = torch.full_like(picked, 1e3)  # padding: no scene point is within T of it
                picked = torch.where(torch.gather(touching, 1, first)[..., None], picked, far)
                contact = contact.index_put((rows,), contact_loss(picked, scene_points[rows], threshold_m))
        return contact, collision_loss(verts, scene_points, scene_normals, table_z, band_m, lambda _: idx)

"""The pose cells of the seeded decoder (docs/train.md "Pose cells"): a grasp at an observed point as a
class over (depth, in-plane rotation) plus a residual angle, the approach taken from the surface normal.

A grasp's palm frame R (palm → world, columns x = approach a, y, z) is written as the approach and the
angle φ of palm +y about a, measured from a reference axis u: the world +z axis projected on the plane
normal to a; where a is within ``VERTICAL_COS`` of ±z (that projection vanishes, and a top-down grasp's
angle is a matter of the object's yaw) the point's in-surface direction t
(``graspforge.model.normals.estimate_tangents``) projected on that plane, or world −x where t has no such
part. φ = atan2(⟨y, a × u⟩, ⟨y, u⟩). φ ∈ [0, 2π) falls in one of
``n_rotations`` bins of width w = 2π / n_rotations; the residual ρ = φ / w − bin − 0.5 ∈ [−0.5, 0.5).
The depth is the nearest of the sample grid's depths (``depth_bins``). Cell index = depth · n_rotations +
rotation bin. Units: metres, radians; quaternions (w, x, y, z).
"""

from __future__ import annotations

import math

import torch

from graspforge.core.transforms import matrix_to_quat
from graspforge.hand.layer import quat_to_matrix_torch

#: Beyond this |⟨a, z⟩| the reference axis comes from world −x instead of +z.
VERTICAL_COS = 0.9


def reference_axis(approach: torch.Tensor, tangent: torch.Tensor | None = None) -> torch.Tensor:
    """(M, 3) unit axes u ⟂ ``approach`` (M, 3) unit: world +z projected; near vertical the ``tangent`` (M, 3)
    projected (module docstring), or world −x without one."""
    vertical = approach[:, 2].abs() > VERTICAL_COS
    up = torch.zeros_like(approach)
    up[:, 2] = 1.0
    side = torch.zeros_like(approach)
    side[:, 0] = -1.0
    if tangent is not None:
        along = tangent - (tangent * approach).sum(-1, keepdim=True) * approach
        side = torch.where(along.norm(dim=-1, keepdim=True) > 0.1, tangent, side)
    ref = torch.where(vertical[:, None], side, up)
    u = ref - (ref * approach).sum(-1, keepdim=True) * approach
    return u / u.norm(dim=-1, keepdim=True).clamp_min(1e-9)


def in_plane_angle(quat: torch.Tensor, tangent: torch.Tensor | None = None) -> torch.Tensor:
    """(M,) φ ∈ [0, 2π) of palm frames ``quat`` (M, 4) about their own approach, from ``reference_axis``."""
    rot = quat_to_matrix_torch(quat)
    a, y = rot[..., 0], rot[..., 1]
    u = reference_axis(a, tangent)
    v = torch.linalg.cross(a, u)
    return torch.atan2((y * v).sum(-1), (y * u).sum(-1)) % (2 * math.pi)


def pose_to_cell(depth_m: torch.Tensor, quat: torch.Tensor, depth_bins: torch.Tensor, n_rotations: int,
                 tangent: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Grasps (depths (M,) m, palm frames (M, 4), their points' ``tangent`` (M, 3)) → (cell index (M,) int64,
    residual ρ (M,) in [−0.5, 0.5))."""
    depth_index = (depth_m[:, None] - depth_bins[None]).abs().argmin(-1)
    scaled = in_plane_angle(quat, tangent) / (2 * math.pi / n_rotations)
    rot_index = scaled.floor().long().clamp(0, n_rotations - 1)
    return depth_index * n_rotations + rot_index, scaled - rot_index - 0.5


def cell_to_pose(approach: torch.Tensor, cell: torch.Tensor, residual: torch.Tensor, depth_bins: torch.Tensor,
                 n_rotations: int, tangent: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Approaches (M, 3) unit, cells (M,), residuals (M,) and the points' ``tangent`` (M, 3) → (depths (M,) m,
    palm frames (M, 4) unit wxyz)."""
    depth_index, rot_index = cell // n_rotations, cell % n_rotations
    phi = (rot_index.to(approach.dtype) + 0.5 + residual.clamp(-0.5, 0.5)) * (2 * math.pi / n_rotations)
    u = reference_axis(approach, tangent)
    v = torch.linalg.cross(approach, u)
    y = torch.cos(phi)[:, None] * u + torch.sin(phi)[:, None] * v
    z = torch.linalg.cross(approach, y)
    frames = torch.stack([approach, y, z], dim=-1).detach().cpu().double().numpy()
    quat = torch.from_numpy(matrix_to_quat(frames)).to(approach)
    return depth_bins[depth_index], quat


def decode_cells(logits: torch.Tensor, residuals: torch.Tensor, approach: torch.Tensor, tangent: torch.Tensor,
                 depth_bins: torch.Tensor, n_rotations: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Each row's most likely cell as a pose: cell logits (M, C), residuals (M, R), approaches and tangents
    (M, 3) → (the cell's probability (M,), depth (M,) m, palm frame (M, 4) wxyz)."""
    prob, cell = logits.softmax(-1).max(-1)
    residual = residuals.gather(-1, (cell % n_rotations)[:, None])[:, 0]
    depth, quat = cell_to_pose(approach, cell, residual, depth_bins, n_rotations, tangent)
    return prob, depth, quat


def rotation_angle(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """(M,) rad between palm frames ``q1`` and ``q2`` (M, 4)."""
    dot = (q1 / q1.norm(dim=-1, keepdim=True) * q2 / q2.norm(dim=-1, keepdim=True)).sum(-1).abs().clamp(max=1.0)
    return 2 * torch.acos(dot)


def approach_angle(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """(M,) rad between the approach axes (palm +x) of ``q1`` and ``q2`` (M, 4)."""
    a1, a2 = quat_to_matrix_torch(q1)[..., 0], quat_to_matrix_torch(q2)[..., 0]
    return torch.acos((a1 * a2).sum(-1).clamp(-1.0, 1.0))

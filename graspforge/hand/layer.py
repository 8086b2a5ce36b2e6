"""Differentiable hand layer (paper §V-D): (t, q, theta) → link frames, surface vertices, normals.

Batched torch, CPU or CUDA, float32 or float64 (the layer follows its buffers: use
``layer.to(device, dtype)``). The chain is the one of ``kinematics.forward_kinematics``.
"""

from __future__ import annotations

import numpy as np
import torch

from graspforge.hand.spec import HandSpec
from graspforge.hand.surface import hand_surface


def quat_to_matrix_torch(q: torch.Tensor) -> torch.Tensor:
    """(B, 4) quaternion (w, x, y, z), normalised here → (B, 3, 3) rotation."""
    q = q / q.norm(dim=-1, keepdim=True)
    w, x, y, z = q.unbind(-1)
    return torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], -1).reshape(q.shape[:-1] + (3, 3))


class HandLayer(torch.nn.Module):
    """The hand as a torch module.

    ``forward(t, q, theta)`` with t: (B, 3) metres (palm origin, world/object frame),
    q: (B, 4) (w, x, y, z), normalised inside, theta: (B, J) radians (couplings applied inside)
    returns link frames ``(rot (B, L, 3, 3), pos (B, L, 3))``; ``vertices`` adds the surface.
    Buffers: ``faces`` (F, 3) int64, ``vertex_link`` (V,) int64; ``contact_index(type)`` (K,) int64.
    """

    def __init__(self, hand: HandSpec, resolution: int = 8, spacing: float = 0.01) -> None:
        super().__init__()
        self.hand = hand
        n_links, n_joints = len(hand.links), hand.n_joints
        from graspforge.core.transforms import quat_to_matrix

        self.parents = [link.parent for link in hand.links]
        self.link_joints = [list(link.joints) for link in hand.links]
        self.register_buffer(
            "fixed_rot", torch.tensor(np.stack([quat_to_matrix(np.asarray(lk.quat)) for lk in hand.links]))
        )
        self.register_buffer("fixed_pos", torch.tensor(np.array([lk.pos for lk in hand.links], dtype=float)))
        axes = np.array([j.axis for j in hand.joints], dtype=float)
        skew = np.zeros((n_joints, 3, 3))
        skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
        skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = axes[:, 2], -axes[:, 1], axes[:, 0]
        self.register_buffer("skew", torch.tensor(skew))
        self.register_buffer("skew2", torch.tensor(skew @ skew))
        coupling = np.eye(n_joints)
        for c in hand.couplings:
            coupling[c.joint] = 0.0
            coupling[c.joint, c.master] = c.ratio
        self.register_buffer("coupling", torch.tensor(coupling))  # theta_coupled = theta @ coupling.T
        surf = hand_surface(hand, resolution, spacing)
        self.register_buffer("local_vertices", torch.tensor(surf.vertices))
        self.register_buffer("local_normals", torch.tensor(surf.normals))
        self.register_buffer("faces", torch.tensor(surf.faces))
        self.register_buffer("vertex_link", torch.tensor(surf.vertex_link))
        for g in hand.grasp_types:
            self.register_buffer(f"contact_{g.name}", torch.tensor(surf.contact_vertices(hand, g.name)))
        bounds = np.searchsorted(surf.vertex_link, np.arange(n_links + 1))
        self.link_slices = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        self.n_links = n_links

    def contact_index(self, grasp_type: str) -> torch.Tensor:
        """(K,) int64 vertex indices of the grasp type's contact part (inner side of its links)."""
        return getattr(self, f"contact_{self.hand.grasp_type(grasp_type).name}")

    def forward(self, t: torch.Tensor, q: torch.Tensor, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Link frames: rot (B, L, 3, 3) link → world, pos (B, L, 3) metres, world frame."""
        theta = theta @ self.coupling.T
        s, c = torch.sin(theta)[..., None, None], torch.cos(theta)[..., None, None]
        joint_rot = torch.eye(3, dtype=theta.dtype, device=theta.device) + s * self.skew + (1 - c) * self.skew2
        rots = [quat_to_matrix_torch(q)]
        poss = [t]
        for i in range(1, self.n_links):
            p = self.parents[i]
            r = rots[p] @ self.fixed_rot[i]
            poss.append(poss[p] + rots[p] @ self.fixed_pos[i])
            for j in self.link_joints[i]:
                r = r @ joint_rot[:, j]
            rots.append(r)
        return torch.stack(rots, 1), torch.stack(poss, 1)

    def vertices(self, t: torch.Tensor, q: torch.Tensor, theta: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Surface: vertices (B, V, 3) metres world frame, normals (B, V, 3), and the link
        frames (rot, pos) of ``forward``."""
        rot, pos = self.forward(t, q, theta)
        rot_t = rot.transpose(-1, -2)
        verts, normals = [], []
        for li, (a, b) in enumerate(self.link_slices):  # vertices are stored grouped by link
            if a == b:
                continue
            verts.append(self.local_vertices[a:b] @ rot_t[:, li] + pos[:, li, None])
            normals.append(self.local_normals[a:b] @ rot_t[:, li])
        return torch.cat(verts, 1), torch.cat(normals, 1), rot, pos

    @staticmethod
    def frames(rot: torch.Tensor, pos: torch.Tensor) -> torch.Tensor:
        """(B, L, 4, 4) homogeneous link → world transforms from ``forward``'s output."""
        bottom = torch.zeros(rot.shape[:-2] + (1, 4), dtype=rot.dtype, device=rot.device)
        bottom[..., 0, 3] = 1.0
        return torch.cat([torch.cat([rot, pos[..., None]], -1), bottom], -2)

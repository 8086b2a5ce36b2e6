"""Each loss term against a value computed by hand on a small example."""

from __future__ import annotations

import math

import numpy as np
import torch

from graspforge.hand import load_hand
from graspforge.model.losses import (
    GraspGeometry,
    LossWeights,
    collision_loss,
    contact_loss,
    contact_normaliser,
    reconstruction_loss,
    segmentation_loss,
    weighted_ce,
)


def test_weighted_ce_by_hand():
    logits = torch.tensor([[0.0, 1.0], [2.0, 0.0], [0.0, 0.0]])
    labels = torch.tensor([1, 0, -1])
    l_pos = -math.log(math.exp(1) / (1 + math.exp(1)))
    l_neg = -math.log(math.exp(2) / (1 + math.exp(2)))
    expected = (5 * l_pos + 1 * l_neg) / 6
    assert math.isclose(weighted_ce(logits, labels, 5.0).item(), expected, rel_tol=1e-6)
    assert weighted_ce(logits, torch.tensor([-1, -1, -1]), 5.0).item() == 0.0


def test_segmentation_table_points_only_where_sampled():
    # 3 points: an object point (positive), a sampled table point, an unsampled table point (ignored).
    aff_logits = torch.tensor([[[0.0, 1.0], [1.0, 0.0], [5.0, -5.0]]])
    gr_logits = torch.zeros(1, 3, 1, 2)
    seg = torch.tensor([[2, 1, 1]])
    aff, grs = segmentation_loss(aff_logits, gr_logits, torch.tensor([[1, 0, 0]]), torch.tensor([[[1], [-1], [-1]]]),
                                 torch.tensor([[False, True, False]]), seg, LossWeights())
    l_pos = -math.log(math.exp(1) / (1 + math.exp(1)))
    l_neg = -math.log(math.exp(1) / (1 + math.exp(1)))
    assert math.isclose(aff.item(), (5 * l_pos + l_neg) / 6, rel_tol=1e-6)
    # graspness: the object point positive (weight 10), the sampled table point negative (weight 1), both log 2
    assert math.isclose(grs.item(), math.log(2), rel_tol=1e-6)


def test_reconstruction_terms_by_hand():
    depth, depth_t = torch.tensor([0.5, 3.0]), torch.tensor([0.0, 0.0])
    q = torch.tensor([[1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    q_t = torch.tensor([[1.0, 0.0, 0.0, 0.0], [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]])
    theta, theta_t = torch.tensor([[0.0, 1.0], [0.5, 0.5]]), torch.tensor([[0.0, 0.0], [0.0, 0.0]])
    d, qq, th = reconstruction_loss(depth, q, theta, depth_t, q_t, theta_t, LossWeights())
    # smooth-L1 (beta 1): 0.5·0.5² = 0.125 and 3 − 0.5 = 2.5 → mean 1.3125, × λ1 = 10
    assert math.isclose(d.item(), 13.125, rel_tol=1e-6)
    # −(2⟨q,q̂⟩² − 1): −1 (same) and −(2·0.5 − 1) = 0 (90° apart) → mean −0.5, × λ2 = 1
    assert math.isclose(qq.item(), -0.5, abs_tol=1e-6)
    # ‖Δθ‖²: 1 and 0.5 → mean 0.75, × λ3 = 10
    assert math.isclose(th.item(), 7.5, rel_tol=1e-6)


def test_contact_term_by_hand():
    assert math.isclose(contact_normaliser(torch.tensor(0.0)).item(), 1 - 2 / (1 + math.exp(0.5)), rel_tol=1e-6)
    vertices = torch.tensor([[[0.0, 0.0, 0.0]]])
    points = torch.tensor([[[0.001, 0.0, 0.0], [0.004, 0.0, 0.0], [0.010, 0.0, 0.0]]])  # 1, 4 mm in; 10 mm out
    f = [1 - 2 / (1 + math.exp(-(2 * d - 0.5))) for d in (1.0, 4.0, 5.0)]
    assert math.isclose(contact_loss(vertices, points, 0.005).item(), (f[2] - f[0]) + (f[2] - f[1]), rel_tol=1e-5)


def _cube(centre: np.ndarray, half: float, step: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Surface points and outward normals of a cube, a grid of ``step`` on each face."""
    u = np.arange(-half, half + 1e-9, step)
    a, b = (g.ravel() for g in np.meshgrid(u, u, indexing="ij"))
    pts, nrm = [], []
    for axis in range(3):
        others = [i for i in range(3) if i != axis]
        for sign in (1.0, -1.0):
            p = np.zeros((len(a), 3))
            p[:, axis], p[:, others[0]], p[:, others[1]] = sign * half, a, b
            n = np.zeros((len(a), 3))
            n[:, axis] = sign
            pts.append(p + centre)
            nrm.append(n)
    return (torch.tensor(np.concatenate(pts), dtype=torch.float32)[None],
            torch.tensor(np.concatenate(nrm), dtype=torch.float32)[None])


def test_collision_term_by_hand():
    # a 10 cm cube centred at z = 0.15 (top face z = 0.2); vertices 1 cm inside under the top face, 5 cm
    # above the cube, and 2 mm under the table far from the cube (counted by the table plane z = 0)
    pts, normals = _cube(np.array([0.0, 0.0, 0.15]), 0.05, 0.01)
    verts = torch.tensor([[[0.0, 0.0, 0.19], [0.0, 0.0, 0.25], [0.5, 0.5, -0.002]]])
    assert math.isclose(collision_loss(verts, pts, normals).item(), 0.01 + 0.002, rel_tol=1e-4)
    assert collision_loss(verts[:, 1:2], pts, normals).item() == 0.0


def test_wrist_reconstruction_matches_the_label_convention():
    hand = load_hand("hit_dlr2")
    geo = GraspGeometry(hand)
    q = np.array([0.9238795, 0.0, 0.3826834, 0.0])
    from graspforge.core.transforms import quat_to_matrix
    r = quat_to_matrix(q)
    p, d, t = np.array([0.1, 0.2, 0.3]), 0.02, 3
    expected = p + d * r[:, 0] - r @ hand.grasp_centre_of(hand.grasp_types[t].name)
    f32 = torch.float32
    got = geo.wrist_pos(torch.tensor(p[None], dtype=f32), torch.tensor([d]), torch.tensor(q[None], dtype=f32),
                        torch.tensor([t]))
    np.testing.assert_allclose(got[0].numpy(), expected, atol=1e-6)
    from graspforge.scene.labeling import denormalise_theta
    v = np.full(20, 0.3)
    np.testing.assert_allclose(geo.theta_rad(torch.tensor(v[None], dtype=torch.float32), torch.tensor([t]))[0].numpy(),
                               denormalise_theta(hand, v, t), atol=1e-6)

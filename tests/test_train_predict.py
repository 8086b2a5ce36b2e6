"""The predictor's API, pose-NMS, and test-time optimisation (lowers contact + collision, stays in limits)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from test_train_model import TINY
from train_scene import tiny_view

from graspforge.core.transforms import quat_to_matrix
from graspforge.hand import load_hand
from graspforge.model.losses import GraspGeometry, contact_loss
from graspforge.model.net import GraspNet
from graspforge.model.normals import estimate_normals
from graspforge.model.predict import (
    COLLISION_BAND_M,
    SEED_FRACTION,
    Predictor,
    pose_nms,
    seed_rows,
    tree_search,
)


def _predictor() -> Predictor:
    torch.manual_seed(0)
    return Predictor(GraspNet(TINY), GraspGeometry(load_hand("hit_dlr2")))


def test_pose_nms_drops_near_duplicates_of_the_same_type():
    pos = np.array([[0, 0, 0], [0.01, 0, 0], [0.01, 0, 0], [0.1, 0, 0]], dtype=float)
    q = np.array([[1, 0, 0, 0], [1, 0, 0, 0], [np.cos(0.4), np.sin(0.4), 0, 0], [1, 0, 0, 0]])  # 3rd: 45.8°
    assert pose_nms(pos, q, np.array([0, 0, 0, 0]), 10).tolist() == [0, 2, 3]
    assert pose_nms(pos, q, np.array([0, 1, 0, 0]), 10).tolist() == [0, 1, 2, 3]
    assert pose_nms(pos, q, np.array([0, 1, 0, 0]), 2).tolist() == [0, 1]


def test_pose_nms_equals_checking_each_grasp_against_the_kept_ones():
    rng = np.random.default_rng(0)
    pos = rng.uniform(0, 0.08, (600, 3))
    quat = rng.normal(size=(600, 4)) * [8, 1, 1, 1]  # mostly near identity: many duplicates
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    types = rng.integers(0, 3, 600)
    reference: list[int] = []
    for i in range(600):
        if all(not (types[k] == types[i] and np.linalg.norm(pos[k] - pos[i]) <= 0.03
                    and 2 * np.arccos(min(1.0, abs(float(quat[k] @ quat[i])))) <= np.deg2rad(30.0))
               for k in reference):
            reference.append(i)
    assert 50 < len(reference) < 500
    assert pose_nms(pos, quat, types, 1000).tolist() == reference
    assert pose_nms(pos, quat, types, 50).tolist() == reference[:50]


def test_predict_returns_grasps_in_the_agreed_shape():
    view = tiny_view()
    grasps = _predictor().predict(view.points, np.eye(4), top_k=5)
    assert 0 < len(grasps) <= 5
    scores = [g.score for g in grasps]
    assert scores == sorted(scores, reverse=True)
    hand = load_hand("hit_dlr2")
    for g in grasps:
        assert g.point.shape == (3,) and g.wrist_pos.shape == (3,) and g.theta.shape == (20,)
        assert abs(np.linalg.norm(g.wrist_quat) - 1) < 1e-5 and 0 <= g.type_index < 5
        np.testing.assert_array_equal(g.point, view.points[g.point_row])
        assert np.all(g.theta >= np.asarray(hand.lower) - 1e-6) and np.all(g.theta <= np.asarray(hand.upper) + 1e-6)


def test_optimisation_lowers_contact_and_collision_within_limits():
    view = tiny_view(n_table=0, n_object=1000)
    p = _predictor()
    geo, hand = p.geometry, load_hand("hit_dlr2")
    # a medium wrap approaching the box's +x face, its palm 1 cm into the box, fingers half closed
    types = torch.tensor([4])
    quat = torch.tensor([[0.6532815, 0.2705981, -0.6532815, 0.2705981]])
    row = int(np.argmin(np.linalg.norm(view.points - [0.03, 0.0, 0.04], axis=1)))
    rows = torch.tensor([row])
    point = torch.from_numpy(view.points[[row]])
    wrist = geo.wrist_pos(point, torch.tensor([-0.01]), quat, types)
    theta = geo.theta_rad(torch.full((1, 20), 0.5), types)
    viewpoint = np.array([0.5, 0.0, 0.3])
    scene, normals = p.local_scene(view.points, viewpoint, rows, 256)
    before = p.optimisation_loss(wrist, quat, theta, types, scene, normals)
    w2, q2, t2 = p.optimise(view.points, viewpoint, rows, types, wrist, quat, theta, steps=10, local_points=256)
    after = p.optimisation_loss(w2, q2, t2, types, scene, normals)
    assert torch.all(after < before), (before, after)
    lower, upper = torch.tensor(np.asarray(hand.lower)), torch.tensor(np.asarray(hand.upper))
    assert torch.all(t2 >= lower.float() - 1e-6) and torch.all(t2 <= upper.float() + 1e-6)


def test_tree_search_finds_the_exhaustive_nearest_points():
    view = tiny_view(n_table=0, n_object=1000)
    p = _predictor()
    geo = p.geometry
    rows = torch.tensor([10, 200, 700])
    types = torch.tensor([0, 3, 4])
    quat = torch.tensor([[1.0, 0.2, 0.0, 0.1], [0.3, 1.0, 0.0, 0.0], [0.6, 0.3, -0.6, 0.3]])
    quat = quat / quat.norm(dim=-1, keepdim=True)
    wrist = geo.wrist_pos(torch.from_numpy(view.points[rows.numpy()]), torch.full((3,), -0.01), quat, types)
    theta = geo.theta_rad(torch.full((3, 20), 0.5), types)
    scene, normals = p.local_scene(view.points, np.array([0.5, 0.0, 0.3]), rows, 256)
    verts = geo.layer.vertices(wrist, quat, theta)[0]
    dist, exhaustive = torch.cdist(verts, scene).min(-1)
    np.testing.assert_array_equal(tree_search(scene)(verts).numpy(), exhaustive.numpy())
    within = dist <= COLLISION_BAND_M
    assert 0 < int(within.sum()) < within.numel()  # the example has vertices on both sides of the band
    banded = tree_search(scene, COLLISION_BAND_M)(verts)
    np.testing.assert_array_equal(banded[within].numpy(), exhaustive[within].numpy())
    reference = p.optimisation_loss(wrist, quat, theta, types, scene, normals)
    assert int((reference != 0).sum()) >= 2
    for search in (tree_search(scene), tree_search(scene, COLLISION_BAND_M)):
        np.testing.assert_allclose(p.optimisation_loss(wrist, quat, theta, types, scene, normals, search),
                                   reference, rtol=1e-6)


def test_local_scene_holds_each_grasps_nearest_points():
    view = tiny_view(n_table=0, n_object=1000)
    rows = torch.tensor([10, 200, 700])
    scene, normals = _predictor().local_scene(view.points, np.array([0.5, 0.0, 0.3]), rows, 256)
    x = torch.from_numpy(view.points)
    nearest = torch.cdist(x[rows], x).topk(256, largest=False).indices
    for local, expected in zip(scene.numpy(), view.points[nearest.numpy()]):
        assert {tuple(p) for p in local} == {tuple(p) for p in expected}
    np.testing.assert_allclose(torch.linalg.vector_norm(normals, dim=-1).numpy(), 1.0, rtol=1e-5)


def test_nms_takes_more_candidates_until_k_are_kept():
    view = tiny_view()
    p = _predictor()
    few = p.predict(view.points, np.eye(4), top_k=12, candidates=4)  # 4 candidates cannot give 12 grasps
    many = p.predict(view.points, np.eye(4), top_k=12, candidates=len(view.points) * 5)
    assert len(few) == len(many) == 12
    assert [(g.point_row, g.type_index) for g in few] == [(g.point_row, g.type_index) for g in many]
    assert set(p.timing) == {"network", "nms", "optimise"}


def test_clear_approach_keeps_the_clear_grasps_in_their_order():
    """With ``clear_approach`` the grasps are the clear ones among NMS's best 4 × K, in their order, cut at K.
    (Which grasps hit is ``CloudCollider``'s, tested in test_cloud_collision; here every odd type hits.)"""
    view = tiny_view()
    p = _predictor()
    pool = p.predict(view.points, np.eye(4), top_k=4 * 20)
    p.approach_hits = lambda points, types, wrist, quat: types.cpu().numpy() % 2 == 1
    clear = p.predict(view.points, np.eye(4), top_k=20, clear_approach=True)
    assert "approach" in p.timing
    expected = [(g.point_row, g.type_index) for g in pool if g.type_index % 2 == 0][:20]
    assert len(expected) > 5 and len(expected) < len(pool)
    assert [(g.point_row, g.type_index) for g in clear] == expected


def test_contact_term_over_touching_vertices_equals_the_whole_part():
    view = tiny_view(n_table=0, n_object=1000)
    p = _predictor()
    geo = p.geometry
    rows, types = torch.tensor([10, 200, 700, 400]), torch.tensor([4, 4, 0, 3])
    quat = torch.tensor([[0.6532815, 0.2705981, -0.6532815, 0.2705981], [1.0, 0.2, 0.0, 0.1],
                         [0.6, 0.3, -0.6, 0.3], [0.3, 1.0, 0.0, 0.0]])
    quat = quat / quat.norm(dim=-1, keepdim=True)
    scene, normals = p.local_scene(view.points, np.array([0.5, 0.0, 0.3]), rows, 256)
    params = [geo.wrist_pos(torch.from_numpy(view.points[rows.numpy()]), torch.full((4,), 0.0), quat, types),
              quat, geo.theta_rad(torch.full((4, 20), 0.8), types)]  # fingers closed onto the box
    grads = []
    for whole in (False, True):
        x = [t.clone().requires_grad_() for t in params]
        if whole:  # the plain formula: every contact vertex of the type
            verts = geo.layer.vertices(*x)[0]
            contact = torch.stack([contact_loss(verts[i:i + 1, geo.layer.contact_index(geo.hand.grasp_types[t].name)],
                                                scene[i:i + 1], 0.005)[0] for i, t in enumerate(types.tolist())])
        else:
            contact, _ = geo.losses(*x, types, scene, normals, 0.005, table_z=None, band_m=COLLISION_BAND_M,
                                    search=tree_search(scene, COLLISION_BAND_M))
        contact.sum().backward()
        grads.append((contact.detach(), [t.grad for t in x]))
    (fast, fast_grads), (plain, plain_grads) = grads
    assert int((plain < 0).sum()) == 3  # three of the four grasps touch
    np.testing.assert_allclose(fast.numpy(), plain.numpy(), rtol=1e-6)
    for a, b in zip(fast_grads, plain_grads):
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-5, atol=1e-7)


def test_optimisation_returns_each_grasps_best_pose():
    view = tiny_view(n_table=0, n_object=1000)
    p = _predictor()
    geo, rng, m, viewpoint = p.geometry, np.random.default_rng(3), 12, np.array([0.5, 0.0, 0.3])
    rows = torch.from_numpy(rng.choice(len(view.points), m, replace=False))
    types = torch.from_numpy(rng.integers(0, 5, m))
    quat = torch.nn.functional.normalize(torch.from_numpy(rng.normal(size=(m, 4))).float(), dim=-1)
    wrist = geo.wrist_pos(torch.from_numpy(view.points[rows.numpy()]), torch.zeros(m), quat, types)
    theta = geo.theta_rad(torch.full((m, 20), 0.8), types)
    scene, normals = p.local_scene(view.points, viewpoint, rows, 256)
    before = p.optimisation_loss(wrist, quat, theta, types, scene, normals)
    losses = []
    for steps in (3, 10):  # the same trajectory: the 10-step best is at least the 3-step best
        out = p.optimise(view.points, viewpoint, rows, types, wrist, quat, theta, steps=steps, local_points=256)
        losses.append(p.optimisation_loss(*out, types, scene, normals))
    assert torch.all(losses[0] <= before + 1e-6) and torch.all(losses[1] <= losses[0] + 1e-6)
    assert int((losses[1] < before - 1e-3).sum()) >= 6


def test_seeds_are_spread_object_points_among_the_most_graspable():
    rng = np.random.default_rng(0)
    x = torch.from_numpy(rng.uniform(-0.1, 0.1, (2000, 3)).astype(np.float32))
    objectness = (x[:, 0] > 0).float()  # half the points are "on an object"
    graspness = torch.stack([x[:, 1], -x[:, 1]], 1)  # the best type's score grows away from y = 0
    rows = seed_rows(x, objectness, graspness, 32)
    assert len(rows) == 32 and len(set(rows.tolist())) == 32 and bool((x[rows, 0] > 0).all())
    on_object = torch.nonzero(objectness > 0.5)[:, 0]
    cut = graspness[on_object].max(-1).values.quantile(1 - SEED_FRACTION)
    assert bool((graspness[rows].max(-1).values >= cut - 1e-6).all())
    gaps = torch.cdist(x[rows], x[rows]) + torch.eye(32)
    assert float(gaps.min(1).values.min()) > 0.01  # spread out, not clustered at the top score


def test_cells_predictor_approaches_against_the_estimated_normal():
    view = tiny_view()
    torch.manual_seed(0)
    config = dataclasses.replace(TINY, head="cells", depth_bins_m=(-0.01, 0.01), rotation_bins=6)
    predictor = Predictor(GraspNet(config), GraspGeometry(load_hand("hit_dlr2")))
    cam = np.eye(4)
    cam[:3, 3] = [0.0, -0.5, 0.6]
    grasps = predictor.predict(view.points, cam, top_k=8)
    assert 0 < len(grasps) <= 8
    normals = estimate_normals(view.points.astype(np.float64), cam[:3, 3], np.array([g.point_row for g in grasps]))
    for g, n in zip(grasps, normals):
        approach = quat_to_matrix(g.wrist_quat)[:, 0]
        np.testing.assert_allclose(approach, -n, atol=1e-5)


def test_a_seed_scores_its_graspness_times_its_cells_probability():
    """A likely point whose pose the cells leave open ranks below a less likely one with a sure cell."""
    torch.manual_seed(0)
    config = dataclasses.replace(TINY, head="cells", depth_bins_m=(-0.01, 0.01), rotation_bins=6, n_types=2)
    predictor = Predictor(GraspNet(config), GraspGeometry(load_hand("hit_dlr2")))
    x = torch.from_numpy(tiny_view().points)
    n = len(x)
    graspness = torch.full((n, 2), 0.1)
    graspness[7, 0], graspness[11, 1] = 0.95, 0.7  # point 7: more graspable, with every cell equally likely
    cells = torch.zeros(n, 2, config.n_cells)
    cells[11, 1, 3] = 20.0  # point 11: one sure cell
    logit = torch.log(graspness / (1 - graspness))
    out = {"objectness": torch.stack([torch.zeros(n), torch.full((n,), 5.0)], -1),
           "graspness": torch.stack([torch.zeros_like(logit), logit], -1), "affordance": torch.zeros(n, 2),
           "cells": cells, "residual": torch.zeros(n, 2, 6), "theta": torch.zeros(n, 2, 20)}
    field = predictor.field_from_output(x, out, np.array([0.0, -0.5, 0.6]))
    seeds = torch.nonzero(field.eligible[:, 0])[:, 0]
    assert {7, 11} <= set(seeds.tolist())
    best = int(field.graspness.flatten().where(field.eligible.flatten(), torch.tensor(-1.0)).argmax())
    assert (best // 2, best % 2) == (11, 1)
    assert float(field.graspness[7, 0]) == pytest.approx(0.95 / config.n_cells, rel=1e-5)
    assert float(field.graspness[11, 1]) == pytest.approx(0.7, rel=1e-5)

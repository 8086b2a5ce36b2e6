"""The network learns a tiny labelled scene; the backbone's pieces; same seed → same weights."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from train_scene import tiny_view

from graspforge.hand import load_hand
from graspforge.hand.layer import quat_to_matrix_torch
from graspforge.model.cells import cell_to_pose, pose_to_cell, rotation_angle
from graspforge.model.context import object_pieces, piece_context
from graspforge.model.data import ViewDataset, ViewSample, collate
from graspforge.model.losses import GraspGeometry
from graspforge.model.net import GraspNet, NetConfig
from graspforge.model.normals import estimate_tangents
from graspforge.model.pointnet2 import ball_query, farthest_point_sample
from graspforge.model.training import (
    LossSettings,
    learning_rate,
    step_generator,
    train_epoch,
)
from graspforge.model.validation import roc_auc, validate

LR = 0.01
TINY = NetConfig(width=0.25, centres=(128, 32), radii=((0.02, 0.04), (0.05, 0.1)), neighbours=((16, 16), (16, 16)),
                 sa_channels=((32, 32, 64), (64, 64, 128)), fp_channels=((128, 64), (64, 64)), head_channels=64)


def test_fps_and_ball_query_on_known_points():
    xyz = torch.tensor([[[0.0, 0, 0], [1, 0, 0], [0.1, 0, 0], [0, 2, 0], [0.05, 0, 0]]])
    assert farthest_point_sample(xyz, 3).tolist() == [[0, 3, 1]]
    idx, wide = ball_query(xyz, xyz[:, :1], radii=(0.07, 0.5), ks=(3, 4))
    assert idx.tolist() == [[[0, 4, 0]]]  # the centre, its one neighbour within 7 cm, padding with the nearest
    assert wide.tolist() == [[[0, 4, 2, 0]]]  # the same search's first four: three within 50 cm, then padding


def test_object_pieces_split_the_cloud_into_table_and_objects_and_pool_over_each():
    rng = np.random.default_rng(2)  # a table, two cubes 10 cm apart, and a third cube touching the second
    table = np.c_[rng.uniform(-0.2, 0.2, (4000, 2)), np.zeros(4000)]
    cubes = [np.mgrid[0:0.04:0.004, 0:0.04:0.004, 0.01:0.05:0.004].reshape(3, -1).T + [x, 0, 0]
             for x in (-0.1, 0.0, 0.044)]
    xyz = torch.from_numpy(np.concatenate([table, *cubes])[None].astype(np.float32))
    pieces = object_pieces(xyz - xyz.mean(1, keepdim=True))[0].numpy()  # centring moves nothing
    n = len(cubes[0])
    assert (pieces[:4000] == 0).all() and len(set(pieces[4000:4000 + n])) == 1
    assert pieces[4000] != pieces[4000 + n] and set(pieces[4000 + n:]) == {pieces[4000 + n]}  # touching: one
    features = torch.from_numpy(rng.normal(size=(1, len(pieces), 3)).astype(np.float32))
    context = piece_context(features, torch.from_numpy(pieces)[None])
    first = slice(4000, 4000 + n)
    np.testing.assert_allclose(context[0, 4000, :3], features[0, first].mean(0), rtol=1e-5)
    np.testing.assert_allclose(context[0, 4000, 3:], features[0, first].amax(0))
    np.testing.assert_allclose(context[0, 0, 3:], features[0, :4000].amax(0))
    net = GraspNet(dataclasses.replace(TINY, norm=True, object_context=True))  # a network with both runs
    assert NetConfig.from_json(net.config.to_json()) == net.config
    assert not NetConfig.from_json({k: v for k, v in TINY.to_json().items() if k != "norm"}).norm
    assert any(isinstance(m, torch.nn.LayerNorm) for m in net.backbone.modules())
    assert net(xyz - xyz.mean(1, keepdim=True))["graspness"].shape == (1, len(pieces), 5, 2)


def test_fps_and_shared_ball_query_equal_their_plain_forms():
    xyz = torch.from_numpy(np.random.default_rng(0).uniform(-0.2, 0.2, (2, 3000, 3)).astype(np.float32))
    reference = np.zeros((2, 200), dtype=np.int64)  # the textbook greedy loop, per cloud
    for b, p in enumerate(xyz.numpy()):
        dist, last = np.full(len(p), np.inf, dtype=np.float32), 0
        for i in range(200):
            reference[b, i] = last
            dist = np.minimum(dist, ((p - p[last]) ** 2).sum(-1))
            last = int(dist.argmax())
    np.testing.assert_array_equal(farthest_point_sample(xyz, 200).numpy(), reference)
    centres = xyz[:, :50]
    points = xyz.numpy().astype(np.float64)
    exact = np.linalg.norm(points[:, :50, None] - points[:, None], axis=-1)  # (2, 50, 3000), float64
    order = np.sort(exact, axis=-1)
    for (radius, k), shared in zip([(0.02, 8), (0.05, 16), (0.1, 32)],
                                   ball_query(xyz, centres, (0.02, 0.05, 0.1), (8, 16, 32))):
        # the plain form: each centre's k nearest within the radius, the missing ones the nearest (itself)
        within = order[..., :k] <= radius
        # a centre whose k-th and (k+1)-th neighbours tie, or with a point on the radius, has two right answers
        # in float32; those are left out (a few of 100), every other centre must get exactly its own set
        clear = (order[..., k] - order[..., k - 1] > 1e-6) & (np.abs(order[..., :k + 1] - radius) > 1e-6).all(-1)
        assert clear.mean() > 0.9
        want = np.where(within, np.argsort(exact, axis=-1, kind="stable")[..., :k], np.arange(50)[None, :, None])
        got = shared.numpy()
        for b, s in zip(*np.nonzero(clear)):
            assert set(got[b, s]) == set(want[b, s]), (b, s, radius)


def test_roc_auc_by_hand():
    assert roc_auc(np.array([0.1, 0.4, 0.35, 0.8]), np.array([0, 0, 1, 1])) == 0.75


def _loader(views: int = 8, seed: int = 0, augment: bool = True, load=None):
    data = ViewDataset(list(range(views)), load or (lambda k: tiny_view(seed=k)), num_points=384, seed=seed,
                       augment=augment)
    return data, torch.utils.data.DataLoader(data, batch_size=2, shuffle=False, collate_fn=collate)


def _train(epochs: int, seed: int = 0, settings: LossSettings = LossSettings(grasps_per_view=2)):
    torch.manual_seed(seed)
    net, geo = GraspNet(TINY), GraspGeometry(load_hand("hit_dlr2"))
    opt = torch.optim.Adam(net.parameters(), lr=LR)
    data, loader = _loader(seed=seed)
    rows = []
    for epoch in range(epochs):
        data.epoch = epoch
        for group in opt.param_groups:
            group["lr"] = learning_rate(LR, epoch, 30)
        rows += train_epoch(net, geo, loader, opt, settings, step_generator(seed, epoch), torch.device("cpu"))
    return net, rows, loader


def test_short_training_learns_the_tiny_scene():
    torch.set_num_threads(1)
    net, rows, loader = _train(90, settings=LossSettings(grasps_per_view=0))
    first = rows[0]["seg_affordance"] + rows[0]["seg_graspness"]
    last = np.mean([r["seg_affordance"] + r["seg_graspness"] for r in rows[-4:]])
    assert last <= 0.1 * first, (first, last)
    auc = validate(net, GraspGeometry(load_hand("hit_dlr2")), loader)
    assert min(auc[f"val_auc_graspness_{c}"] for c in range(5)) >= 0.95, auc


def test_same_seed_same_weights_after_one_epoch():
    torch.set_num_threads(1)
    a, rows_a, _ = _train(1)
    b, rows_b, _ = _train(1)
    assert rows_a == rows_b and np.isfinite(rows_a[0]["contact"]) and rows_a[0]["collision"] >= 0
    for (k, v), w in zip(a.state_dict().items(), b.state_dict().values()):
        assert torch.equal(v, w), k


CELLS = dataclasses.replace(TINY, head="cells", depth_bins_m=(-0.01, 0.01, 0.03), rotation_bins=8, normals_input=True)


def test_pose_cells_round_trip_any_frame():
    torch.manual_seed(0)
    quat = torch.nn.functional.normalize(torch.randn(500, 4, dtype=torch.float64), dim=-1)
    bins = torch.tensor(CELLS.depth_bins_m, dtype=torch.float64)
    depth = bins[torch.randint(0, 3, (500,))]
    tangent = torch.nn.functional.normalize(torch.randn(500, 3, dtype=torch.float64), dim=-1)
    cell, residual = pose_to_cell(depth, quat, bins, 8, tangent)
    assert residual.abs().max() <= 0.5 and int(cell.max()) < 24
    approach = quat_to_matrix_torch(quat)[:, :, 0]
    back_depth, back = cell_to_pose(approach, cell, residual, bins, 8, tangent)
    assert torch.equal(back_depth, depth) and float(rotation_angle(quat, back).max()) < 1e-6
    _, coarse = cell_to_pose(approach, cell, torch.zeros(500, dtype=torch.float64), bins, 8, tangent)
    assert float(rotation_angle(quat, coarse).max()) <= np.pi / 8 + 1e-6  # half a bin without the residual


def _top_grasps_only(k: int) -> ViewSample:
    """The tiny scene with only its top-face grasps (approaching along −z, against the top's normal), their
    in-plane angle measured from world −x (no tangents: the square top has no direction of its own)."""
    view = dataclasses.replace(tiny_view(seed=k), tangents=np.zeros_like(tiny_view(seed=k).tangents))
    top = view.points[view.target_point, 2] > view.points[:, 2].max() - 1e-6
    graspness = view.graspness.copy()
    graspness[view.target_point[~top], view.target_type[~top]] = 0
    return dataclasses.replace(view, graspness=graspness, target_point=view.target_point[top],
                               target_type=view.target_type[top], depth_m=view.depth_m[top], quat=view.quat[top],
                               theta=view.theta[top])


def test_cells_head_learns_the_tiny_scene_pose():
    torch.set_num_threads(1)
    torch.manual_seed(0)
    net, geo = GraspNet(CELLS), GraspGeometry(load_hand("hit_dlr2"))
    opt = torch.optim.Adam(net.parameters(), lr=LR)
    data, loader = _loader(augment=False, load=_top_grasps_only)  # top-down grasps: a world-fixed in-plane angle
    before = validate(net, geo, loader)
    rows = []
    for epoch in range(40):
        data.epoch = epoch
        rows += train_epoch(net, geo, loader, opt, LossSettings(), step_generator(0, epoch), torch.device("cpu"))
    assert all(rows[-1][t] == 0 for t in ("rec_depth", "rec_quat", "contact", "collision"))
    assert np.mean([r["rec_cell"] for r in rows[-4:]]) <= 0.2 * rows[0]["rec_cell"]
    after = validate(net, geo, loader)
    assert after["val_auc_objectness"] >= 0.95 and after["val_approach_error_deg"] <= 25.0, after
    # the rotation is off by the approach's error alone (the normal estimated on a 384-point box): the cell is right
    assert after["val_rotation_error_deg"] <= after["val_approach_error_deg"] + 5.0, after
    assert after["val_top10_precision"] > before["val_top10_precision"], (before, after)


def test_tangents_follow_an_elongated_patch_and_turn_with_the_scene():
    rng = np.random.default_rng(0)
    patch = np.column_stack([rng.uniform(-0.06, 0.06, 800), rng.uniform(-0.01, 0.01, 800), np.zeros(800)])
    up = np.tile([0.0, 0.0, 1.0], (800, 1))
    camera = np.array([0.3, -0.4, 0.5])
    tangents = estimate_tangents(patch, up, camera, np.arange(800))
    assert np.all(np.abs(tangents[:, 0]) > 0.95) and np.all(tangents[:, 0] > 0)  # along x, toward the camera's side
    angle = 0.7
    turn = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    turned = estimate_tangents(patch @ turn.T, up, camera @ turn.T, np.arange(800))
    np.testing.assert_allclose(turned, tangents @ turn.T, atol=1e-6)

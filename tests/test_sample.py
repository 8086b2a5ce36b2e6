"""Grasp-candidate sampling as pure functions: points, frames, wrist poses, ids and FCL pruning."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from graspforge.core.errors import InvalidInputError
from graspforge.core.transforms import matrix_to_quat, quat_to_matrix
from graspforge.hand import HandCollision, load_hand
from graspforge.hand.sampling import (
    ConvexParts,
    OpenHand,
    approach_frames,
    candidate_ids,
    curvature_directions,
    farthest_point_sampling,
    open_hand_penetration,
    opposition_angle,
    opposition_references,
    rotation_angles,
    sample_object,
    wrist_positions,
)
from graspforge.stages.sample import SampleConfig

HAND = load_hand()
TOL = 0.002


def sphere_samples(n: int, radius: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points (n, 3) m on a sphere and their outward normals."""
    v = np.random.default_rng(seed).normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return radius * v, v


def box_parts(extent: float) -> list[np.ndarray]:
    return [trimesh.creation.box(extents=(extent,) * 3).vertices]


def pose(point: np.ndarray, normal: np.ndarray, depth: float, angle: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The (3,) wrist position and (3, 3) rotation of one candidate."""
    rot = approach_frames(normal[None], np.array([angle]))
    pos = wrist_positions(point[None], rot, np.array([depth]), np.asarray(HAND.grasp_centre))
    return pos[0, 0, 0], rot[0, 0]


def test_fps_is_deterministic_spread_and_starts_where_told() -> None:
    pts, _ = sphere_samples(1024, 0.05)
    a = farthest_point_sampling(pts, 64, 17)
    assert a[0] == 17 and len(set(a.tolist())) == 64
    assert np.array_equal(a, farthest_point_sampling(pts, 64, 17))
    assert not np.array_equal(a, farthest_point_sampling(pts, 64, 18))

    def min_gap(idx: np.ndarray) -> float:
        d = np.linalg.norm(pts[idx, None] - pts[None, idx], axis=-1)
        return float(d[~np.eye(len(idx), dtype=bool)].min())

    random = np.random.default_rng(0).choice(len(pts), 64, replace=False)
    assert min_gap(a) > 2.0 * min_gap(random)
    with pytest.raises(ValueError):
        farthest_point_sampling(pts, 2000, 0)


def test_frames_wrist_poses_and_quaternions() -> None:
    pts, normals = sphere_samples(50, 0.04, seed=1)
    normals[0] = [0.0, 0.0, 1.0]  # vertical approach: the reference switches to object +x
    normals[1] = [0.0, 0.0, -1.0]
    angles = rotation_angles(24)
    rot = approach_frames(normals, angles)
    assert np.allclose(rot.transpose(0, 1, 3, 2) @ rot, np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(rot), 1.0)
    assert np.allclose(rot[..., 0], -normals[:, None], atol=1e-12)  # palm +x = inward normal
    z = rot[..., 2]
    step = np.arccos(np.clip(np.sum(z[:, 1:] * z[:, :-1], axis=-1), -1, 1))
    assert np.allclose(step, np.deg2rad(15.0), atol=1e-9)
    # positive rotation is right-handed about the approach: z_{i+1} = cos z_i + sin (a x z_i)
    a = rot[..., 0]
    expected = np.cos(angles[1]) * z[:, :-1] + np.sin(angles[1]) * np.cross(a[:, :-1], z[:, :-1])
    assert np.allclose(z[:, 1:], expected, atol=1e-12)
    quat = matrix_to_quat(rot)
    assert np.allclose(np.linalg.norm(quat, axis=-1), 1.0) and np.all(quat[..., 0] >= 0)
    assert np.allclose(quat_to_matrix(quat), rot, atol=1e-12)
    depths = np.array([-0.01, 0.0, 0.02])
    pos = wrist_positions(pts, rot, depths, np.asarray(HAND.grasp_centre))
    centre = pos + np.einsum("krij,j->kri", rot, np.asarray(HAND.grasp_centre))[:, None]
    assert np.allclose(centre, pts[:, None, None] - depths[None, :, None, None] * normals[:, None, None], atol=1e-15)


def cylinder_samples(n: int, radius: float, height: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points (n, 3) m on a closed cylinder about +z (side and caps, by area) and their normals."""
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=96)
    pts, faces = trimesh.sample.sample_surface_even(mesh, n, seed=seed)
    return pts, mesh.face_normals[faces]


def test_curvature_directions_go_around_a_cylinder_across_its_rim_and_not_on_a_flat_cap() -> None:
    pts, normals = cylinder_samples(3000, 0.03, 0.2)
    side = np.array([[0.03, 0.0, 0.0], [0.0, -0.03, 0.05]])
    side_n = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    t = curvature_directions(side, side_n, pts, normals, radius=0.02, min_spread=0.1)
    assert np.allclose(np.abs(t[:, 2]), 0.0, atol=0.05)  # around the cylinder, not along its axis
    assert np.allclose(np.abs(t[0, 1]), 1.0, atol=0.05) and np.allclose(np.abs(t[1, 0]), 1.0, atol=0.05)
    # at the middle of a cap the normals do not turn: no direction; near its rim they turn outwards
    cap = np.array([[0.0, 0.0, 0.1], [0.025, 0.0, 0.1]])
    cap_n = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    t = curvature_directions(cap, cap_n, pts, normals, radius=0.02, min_spread=0.1)
    assert np.allclose(t[0], 0.0)
    assert np.allclose(t[1], [1.0, 0.0, 0.0], atol=0.1)  # radial, away from the centroid
    assert np.array_equal(t, curvature_directions(cap, cap_n, pts, normals, radius=0.02, min_spread=0.1))


def test_opposition_references_put_each_types_thumb_to_finger_axis_along_the_direction() -> None:
    normals = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    directions = np.array([[0.0, 1.0, 0.0], [0.0, 0.6, 0.8], [0.0, 0.0, 0.0]])
    for name in HAND.grasp_type_names:
        assert len(HAND.grasp_type(name).key_links) >= 2
        angle = opposition_angle(HAND, name)
        rot = approach_frames(normals, np.zeros(1), opposition_references(directions, normals, angle))[:, 0]
        # the opposition axis at palm-frame angle `angle` from +z about +x, mapped to the object frame
        axis = rot @ np.array([0.0, np.sin(angle), np.cos(angle)])
        assert np.allclose(axis[:2], directions[:2], atol=1e-9), name
        assert np.allclose(rot[2], approach_frames(normals[2:], np.zeros(1))[0, 0])  # no direction: object axis
    assert opposition_references(np.zeros((2, 3)), normals[:2], 0.3) is None
    # a hand whose type has no thumb-versus-fingers key links: its fingers go across the turn
    bare = dataclasses.replace(HAND, grasp_types=tuple(dataclasses.replace(g, key_links=())
                                                      for g in HAND.grasp_types))
    assert opposition_angle(bare, "pen_pinch") == 0.0


def test_curvature_reference_turns_each_types_frames_and_keeps_the_grid() -> None:
    pts, normals = cylinder_samples(2000, 0.03, 0.15)
    parts = [trimesh.creation.cylinder(radius=0.03, height=0.15, sections=32).vertices]
    grid = SampleConfig(num_points=6, depths=2, rotations=4, rotation_reference="object").grid
    plain = sample_object(HAND, grid, pts, normals, parts, start=3)
    turned = sample_object(HAND, dataclasses.replace(grid, rotation_reference="curvature"), pts, normals, parts,
                           start=3)
    assert turned.wrist_quat.shape == (6, 4, 5, 4) and turned.pruned.shape == plain.pruned.shape
    assert np.array_equal(turned.points, plain.points) and np.array_equal(turned.depths, plain.depths)
    assert np.allclose(plain.wrist_quat[:, :, 0], plain.wrist_quat[:, :, 1])  # one frame for every type
    assert not np.allclose(turned.wrist_quat[:, :, 0], turned.wrist_quat[:, :, 3])
    with pytest.raises(InvalidInputError, match="rotation_reference"):
        SampleConfig(rotation_reference="random")
    with pytest.raises(InvalidInputError, match="curvature_min_spread"):
        SampleConfig(curvature_min_spread=-0.1)


def test_candidate_grid_counts_and_ids() -> None:
    pts, normals = sphere_samples(300, 0.035)
    config = SampleConfig(num_points=12, depths=3, rotations=4, grasp_types=["medium_wrap", "pen_pinch"])
    c = sample_object(HAND, config.grid, pts, normals, box_parts(0.05), start=5)
    assert c.pruned.shape == (12 * 3 * 4 * 2,) and c.point_indices[0] == 5
    assert c.type_indices.tolist() == [1, 4]  # hand order, whatever the config order
    ids = candidate_ids(12, 3, 4, c.type_indices, 5)
    assert np.all(np.diff(ids) > 0)
    k, d, r, t = np.unravel_index(np.arange(len(ids)), (12, 3, 4, 2))
    assert np.array_equal(ids, ((k * 3 + d) * 4 + r) * 5 + c.type_indices[t])
    # ids do not depend on which types were sampled
    alone = sample_object(HAND, dataclasses.replace(config.grid, grasp_types=("pen_pinch",)), pts, normals,
                          box_parts(0.05), start=5)
    assert set(candidate_ids(12, 3, 4, alone.type_indices, 5)) <= set(ids.tolist())
    assert np.array_equal(c.pruned.reshape(-1, 2)[:, 0], alone.pruned)


def test_each_type_uses_its_own_grasp_centre() -> None:
    pts, normals = sphere_samples(300, 0.035)
    config = SampleConfig(num_points=4, depths=3, rotations=4)
    c = sample_object(HAND, config.grid, pts, normals, box_parts(0.05), start=5)
    assert c.wrist_pos.shape == (4, 3, 4, 5, 3)
    rot = quat_to_matrix(c.wrist_quat)  # (K, R, T, 3, 3)
    for ti, t in enumerate(c.type_indices):
        g = HAND.grasp_centre_of(HAND.grasp_type_names[t])
        centre = c.wrist_pos[:, :, :, ti] + np.einsum("krij,j->kri", rot[:, :, ti], g)[:, None]
        assert np.allclose(centre, c.points[:, None, None] - c.depths[None, :, None, None] * c.normals[:, None, None],
                           atol=1e-12)
        alone = sample_object(HAND, SampleConfig(num_points=4, depths=3, rotations=4,
                                                 grasp_types=[HAND.grasp_type_names[t]]).grid,
                              pts, normals, box_parts(0.05), start=5)
        assert np.array_equal(alone.wrist_pos[:, :, :, 0], c.wrist_pos[:, :, :, ti])
        assert np.array_equal(alone.pruned, c.pruned.reshape(-1, 5)[:, ti])


def test_open_hand_deep_in_a_big_box_is_pruned_and_far_outside_is_kept() -> None:
    config = SampleConfig(num_points=1, depths=1, rotations=1, depth_start_m=0.15, grasp_types=["medium_wrap"])
    top = np.array([[0.0, 0.0, 0.2]]), np.array([[0.0, 0.0, 1.0]])
    deep = sample_object(HAND, config.grid, *top, box_parts(0.4), start=0)  # grasp centre 15 cm inside
    assert deep.pruned.tolist() == [True] and deep.penetration[0] > 0.05
    config.depth_start_m = -0.2  # palm face 22 cm above the top face (wrap centre g_x = 0.03)
    far = sample_object(HAND, config.grid, *top, box_parts(0.4), start=0)
    assert far.pruned.tolist() == [False] and far.penetration[0] == 0.0


def test_grazing_contact_within_tolerance_is_kept() -> None:
    """A block pressed into the palm face: 1 mm is grazing (kept), 4 mm is pruned (wrist at the identity)."""
    hand = OpenHand.build(HAND, HAND.grasp_type("medium_wrap").open)
    for sink, pruned in ((0.001, False), (0.004, True)):
        x0 = HAND.palm_face_offset - sink
        block = trimesh.creation.box(bounds=[[x0, -0.03, 0.02], [x0 + 0.02, 0.0, 0.05]]).vertices
        depth = open_hand_penetration(hand, ConvexParts.build([block]), np.zeros((1, 3)), np.eye(3)[None])[0]
        assert depth == pytest.approx(sink, abs=1e-4)
        assert (depth > TOL) == pruned


def test_pruning_agrees_with_hand_collision() -> None:
    rng = np.random.default_rng(3)
    hc = HandCollision(HAND)
    for name in ("pen_pinch", "medium_wrap"):
        theta = HAND.grasp_type(name).open
        hand = OpenHand.build(HAND, theta)
        vertices = [trimesh.creation.box(extents=(0.06, 0.04, 0.12)).vertices,
                    trimesh.creation.icosphere(1, radius=0.03).vertices + [0.0, 0.0, 0.07]]
        parts = ConvexParts.build(vertices)
        pts = rng.uniform(-0.05, 0.05, size=(60, 3))
        normals = rng.normal(size=(60, 3))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        rot = approach_frames(normals, np.array([rng.uniform(0, 2 * np.pi)]))[:, 0]
        pos = wrist_positions(pts, rot[:, None], np.array([0.0]), np.asarray(HAND.grasp_centre))[:, 0, 0]
        full = open_hand_penetration(hand, parts, pos, rot)
        early = open_hand_penetration(hand, parts, pos, rot, stop_above=TOL)
        quat = matrix_to_quat(rot)
        expected = np.array([max(hc.set_pose(p, q, theta).penetration(o) for o in parts.objects)
                             for p, q in zip(pos, quat)])
        # same pairs, same FCL calls; libccd's EPA moves by up to ~0.5 mm on 1e-16 changes of a box's pose
        assert np.allclose(full, expected, atol=1e-3) and np.mean(np.isclose(full, expected, atol=1e-9)) > 0.8
        clear = np.abs(expected - TOL) > 1e-3
        assert np.array_equal((full > TOL)[clear], (expected > TOL)[clear])
        assert 0 < np.mean(full > TOL) < 1  # the random set has both outcomes
        assert np.array_equal(early > TOL, full > TOL)
        assert np.all(early <= full + 1e-12) and np.array_equal(early[full <= TOL], full[full <= TOL])
        free = ~np.array([hc.set_pose(p, q, theta).collide(o) for p, q in zip(pos, quat) for o in parts.objects])
        assert np.all(full[free.reshape(60, -1).all(axis=1)] == 0.0)


def test_fcl_parts_are_solid() -> None:
    """A hand wholly inside a convex part collides (a mesh BVH, being a surface, would not)."""
    hand = OpenHand.build(HAND, HAND.grasp_type("pen_pinch").open)
    parts = ConvexParts.build(box_parts(0.8))
    pos, rot = pose(np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), 0.0)
    assert open_hand_penetration(hand, parts, pos[None], rot[None])[0] > 0.1

"""Point labels: the radius is exact, positives win, same-object rule, affordance rules, targets trace back."""

from __future__ import annotations

import numpy as np
import pytest

from graspforge.hand import load_hand
from graspforge.scene.labeling import (
    NEGATIVE,
    POSITIVE,
    UNKNOWN,
    SceneGraspPoints,
    SceneGrasps,
    denormalise_theta,
    label_points,
    normalise_theta,
)

HAND = load_hand()


def _scene(kept=(2, 0), robust=(True, True)):
    """Two grasp points of object 2 (type 0) at x = 0 and x = 0.02: the first with surviving grasps."""
    gp = SceneGraspPoints(instance=np.array([2, 2]), type_index=np.array([0, 0]),
                          point=np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0]]), kept=np.array(kept),
                          candidates=np.array([5, 5]), point_index=np.array([0, 1]))
    n = int(sum(kept))
    theta = np.tile(HAND.couple(HAND.grasp_types[0].close), (n, 1))
    theta[:, 5] += np.arange(n) * 0.01
    grasps = SceneGrasps(instance=np.full(n, 2), point_index=np.zeros(n, dtype=int), type_index=np.zeros(n, dtype=int),
                         candidate=np.array([40, 7][:n]), robust=np.array(robust[:n]),
                         depth_m=np.array([0.01, 0.02][:n]),
                         wrist_quat=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), theta=theta)
    return gp, grasps


def test_graspness_follows_the_radius_exactly() -> None:
    gp, grasps = _scene()
    x = np.array([0.0, 0.0049, 0.0051, 0.0151, 0.0199, 0.0251])
    points = np.column_stack([x, np.zeros((len(x), 2))])
    labels = label_points(points, np.full(len(x), 2), gp, grasps, HAND, radius=0.005)
    assert labels.graspness[:, 0].tolist() == [POSITIVE, POSITIVE, UNKNOWN, NEGATIVE, NEGATIVE, UNKNOWN]
    assert (labels.graspness[:, 1:] == UNKNOWN).all()  # no grasp points of the other types


def test_positive_wins_where_both_are_near_and_other_objects_and_the_table_do_not_count() -> None:
    gp, grasps = _scene()
    gp.point[1] = [0.004, 0.0, 0.0]  # the failed point moves next to the good one
    points = np.array([[0.002, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    labels = label_points(points, np.array([2, 3, 1]), gp, grasps, HAND)
    assert labels.graspness[:, 0].tolist() == [POSITIVE, UNKNOWN, UNKNOWN]  # object 3 and the table meet none


def test_target_traces_to_the_winning_grasp() -> None:
    gp, grasps = _scene(kept=(2, 0), robust=(False, True))
    labels = label_points(np.zeros((1, 3)), np.array([2]), gp, grasps, HAND)
    assert labels.target_point.tolist() == [0] and labels.target_type.tolist() == [0]  # one positive (point, type)
    row = labels.grasp_row[0]
    assert row == 1  # the robust grasp beats the non-robust one with the lower candidate id
    assert labels.depth_m[0] == pytest.approx(grasps.depth_m[row])
    np.testing.assert_allclose(labels.quat[0], grasps.wrist_quat[row])
    theta = denormalise_theta(HAND, labels.theta[0].astype(float), np.array(0))
    np.testing.assert_allclose(theta, grasps.theta[row], atol=1e-5)  # the label's θ is the grasp's θ


def test_normalised_theta_is_zero_open_and_one_closed() -> None:
    for t, g in enumerate(HAND.grasp_types):
        moving = np.abs(HAND.couple(g.close) - HAND.couple(g.open)) >= 1e-3
        np.testing.assert_allclose(normalise_theta(HAND, HAND.couple(g.open), np.array(t)), 0.0, atol=1e-9)
        np.testing.assert_allclose(normalise_theta(HAND, HAND.couple(g.close), np.array(t))[moving], 1.0)


def test_affordance_rules() -> None:
    gp, grasps = _scene()
    instance = np.array([2, 2, 3, 1, 0])
    inside = np.array([True, False, True, True, True])
    labels = label_points(np.zeros((5, 3)), instance, gp, grasps, HAND, affordance={2: inside, 3: None})
    assert labels.affordance.tolist() == [POSITIVE, NEGATIVE, UNKNOWN, NEGATIVE, UNKNOWN]
    assert not ((labels.affordance == POSITIVE) & ~inside).any()  # positives only inside boxes
    assert not ((labels.affordance == NEGATIVE) & (instance == 3)).any()  # unknown objects: no negatives


def test_a_target_radius_keeps_graspness_and_drops_the_far_points_targets() -> None:
    gp, grasps = _scene()
    x = np.array([0.0, 0.004, 0.008])
    points = np.column_stack([x, np.zeros((len(x), 2))])
    wide = label_points(points, np.full(len(x), 2), gp, grasps, HAND, radius=0.0115)
    split = label_points(points, np.full(len(x), 2), gp, grasps, HAND, radius=0.0115, target_radius=0.005)
    assert wide.graspness[:, 0].tolist() == split.graspness[:, 0].tolist() == [POSITIVE] * 3
    assert wide.target_point.tolist() == [0, 1, 2]
    assert split.target_point.tolist() == [0, 1]  # 8 mm from its grasp point: graspness only
    np.testing.assert_array_equal(split.grasp_row, wide.grasp_row[:2])


def test_a_target_radius_beyond_the_radius_is_refused() -> None:
    from graspforge.stages.label import LabelConfig

    with pytest.raises(ValueError, match="target_radius_m"):
        LabelConfig(radius_m=0.005, target_radius_m=0.01)
    assert LabelConfig(radius_m=0.0115, target_radius_m=0.005).target_radius_m == 0.005

"""The hand spec: structure, grasp types, limits, self-collision of every pose (FCL)."""

from __future__ import annotations

import numpy as np
import pytest

from graspforge.core.errors import InvalidInputError
from graspforge.hand import HandCollision, forward_kinematics, load_hand, tip_positions

HAND = load_hand()
TYPES = ["parallel_extension", "pen_pinch", "palmar_pinch", "precision_sphere", "medium_wrap"]


def test_structure() -> None:
    assert HAND.n_joints == 20 and HAND.n_dof == 15 and len(HAND.links) == 16
    assert HAND.grasp_type_names == TYPES
    assert HAND.actuated["index_TIP"] == "index_OUT" and HAND.actuated["thumb_ABD"] == "thumb_ABD"
    assert HAND.palm_face_offset == pytest.approx(0.010)
    assert HAND.contact_links("palmar_pinch") == ("index_distal", "thumb_distal")


def test_unknown_names() -> None:
    with pytest.raises(InvalidInputError):
        HAND.grasp_type("power_sphere")
    with pytest.raises(InvalidInputError):
        load_hand("no_such_hand")


@pytest.mark.parametrize("name", TYPES)
def test_poses_within_limits_and_self_collision_free(name: str) -> None:
    hc = HandCollision(HAND)
    g = HAND.grasp_type(name)
    for theta in (g.open, g.close):
        assert g.open.shape == (20,) and HAND.within_limits(theta)
        assert np.allclose(HAND.couple(theta), theta), "TIP must equal OUT in every pose"
        assert hc.self_collisions(np.zeros(3), np.array([1.0, 0, 0, 0]), theta) == []


@pytest.mark.parametrize("name", ["pen_pinch", "palmar_pinch"])
def test_pinch_brings_thumb_and_index_tips_together(name: str) -> None:
    theta = HAND.grasp_type(name).close
    tips = tip_positions(HAND, forward_kinematics(HAND, np.zeros(3), np.array([1.0, 0, 0, 0]), theta))
    assert np.linalg.norm(tips[0] - tips[1]) < 0.015


def test_grasp_centre_per_type_defaults_to_the_hand_level_one(tmp_path) -> None:
    import yaml

    data = yaml.safe_load(open(HAND.source))
    for g in data["grasp_types"].values():
        g.pop("grasp_centre", None)
    data["grasp_types"]["pen_pinch"]["grasp_centre"] = [0.05, 0.04, 0.17]
    path = tmp_path / "h.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    hand = load_hand(str(path))
    assert np.allclose(hand.grasp_centre_of("pen_pinch"), [0.05, 0.04, 0.17])
    assert np.allclose(hand.grasp_centre_of("medium_wrap"), hand.grasp_centre)
    for name in TYPES:  # the shipped spec: every centre lies in front of the palm face
        assert HAND.grasp_centre_of(name)[0] > HAND.palm_face_offset


@pytest.mark.parametrize(("edit", "expected"), [
    (lambda d: d.update(colour="red"), ": unknown key 'colour'"),
    (lambda d: d.pop("contact"), ": missing required key 'contact'"),
    (lambda d: d["modules"]["dlr_finger"]["joints"]["IN"].update(range_deg=[0]),
     ": modules.dlr_finger.joints.IN.range_deg: expected 2 values, got 1"),
    (lambda d: d["palm"]["geoms"][0].update(type="cone"), ": palm.geoms[0]: geom type 'cone' is not one of"),
    (lambda d: d["fingers"][1].update(module="nope"), ": fingers (index).module: unknown module 'nope'"),
    (lambda d: d["grasp_types"]["pen_pinch"].update(contact_links="index_distal"),
     ": grasp_types.pen_pinch.contact_links: expected a list, got str"),
    (lambda d: d["modules"]["dlr_finger"]["couplings"][0].update(master="KNEE"),
     ": modules.dlr_finger.couplings[0].master: unknown name 'KNEE'"),
])
def test_bad_hand_specs_are_one_line_naming_file_and_key(tmp_path, edit, expected: str) -> None:
    import yaml

    data = yaml.safe_load(open(HAND.source))
    edit(data)
    path = tmp_path / "bad_hand.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(InvalidInputError) as err:
        load_hand(str(path))
    message = str(err.value)
    assert message.startswith(f"{path}:") and expected in message and "\n" not in message
    assert err.value.exit_code == 3

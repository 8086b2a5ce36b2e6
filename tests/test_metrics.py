"""The benchmark metrics on a hand-made attempts table, against values worked out by hand."""

from __future__ import annotations

import pyarrow as pa
import pytest

from graspforge.evaluation.metrics import difference, summarise

# scene, object, type, success, in_affordance, has_affordance, failure, Int (cm^3)
ROWS = [
    ("A", 0, 0, True, True, True, "", 1.0),
    ("A", 0, 1, False, False, True, "dropped", 2.0),
    ("A", 1, 0, True, False, False, "", 3.0),
    ("A", 1, 0, True, False, False, "", 4.0),
    ("A", 2, 1, False, False, False, "no_contact", 5.0),
    ("B", 0, 1, True, False, False, "", 6.0),
    ("B", 1, 0, True, False, True, "", 7.0),
    ("B", 1, 0, False, False, True, "unstable_physics", 100.0),
]
NAMES = ("scene_id", "object_index", "type_index", "success", "in_affordance", "has_affordance", "failure_reason",
         "interpenetration_cm3")
ATTEMPTS = pa.table({n: [r[i] for r in ROWS] for i, n in enumerate(NAMES)})
SCENES = pa.table({"scene_id": ["A", "B"], "n_objects": [3, 2], "n_affordance_objects": [1, 1]})


def test_metrics_match_the_hand_computed_values() -> None:
    m = summarise(ATTEMPTS, SCENES, n_boot=4000, seed=1, type_names=("t0", "t1"))
    assert m["sr"]["value"] == pytest.approx(5 / 8)
    assert m["cr"]["value"] == pytest.approx(4 / 5)  # A: objects 0 and 1, B: objects 0 and 1
    assert m["sr_fg"]["value"] == pytest.approx(1 / 4)  # only A's object 0 was taken by its affordance box
    assert m["cr_fg"]["value"] == pytest.approx(1 / 2)
    assert m["int_cm3"] == pytest.approx(4.0)  # the unstable attempt's 100 cm^3 left out
    assert (m["attempts"], m["objects"], m["scenes"]) == (8, 5, 2)
    assert m["failures"] == {"dropped": 1, "no_contact": 1, "unstable_physics": 1}
    t0, t1 = m["per_type"]["t0"], m["per_type"]["t1"]
    assert (t0["sr"], t0["cr"], t0["int_cm3"], t0["attempts"]) == (pytest.approx(4 / 5), 1.0, 3.75, 5)
    assert (t1["sr"], t1["cr"], t1["int_cm3"]) == (pytest.approx(1 / 3), pytest.approx(1 / 3), pytest.approx(13 / 3))


def test_bootstrap_interval_spans_the_resampled_scene_sets() -> None:
    """Two scenes: the draws are AA (SR 3/5), AB or BA (5/8) and BB (2/3), a quarter each at the ends."""
    m = summarise(ATTEMPTS, SCENES, n_boot=4000, seed=1)
    assert m["sr"]["ci95"] == [pytest.approx(3 / 5), pytest.approx(2 / 3)]
    assert m["cr"]["ci95"] == [pytest.approx(2 / 3), pytest.approx(1.0)]  # AA 4/6 .. BB 4/4
    assert summarise(ATTEMPTS, SCENES, n_boot=500, seed=7) == summarise(ATTEMPTS, SCENES, n_boot=500, seed=7)


def test_no_attempts_give_undefined_rates() -> None:
    empty = ATTEMPTS.slice(0, 0)
    m = summarise(empty, SCENES, n_boot=10)
    assert m["sr"]["value"] is None and m["cr"]["value"] == 0.0 and m["int_cm3"] is None


def test_per_type_intervals_span_the_resampled_scene_sets() -> None:
    """Type t1: A has 0/2 successes on 2 objects, B 1/1 on 1 object; the draws AA, AB, BB give SR and CR
    0, 1/3, 1."""
    t1 = summarise(ATTEMPTS, SCENES, n_boot=4000, seed=1, type_names=("t0", "t1"))["per_type"]["t1"]
    assert t1["sr_ci95"] == [0.0, 1.0] and t1["cr_ci95"] == [0.0, 1.0]
    t0 = summarise(ATTEMPTS, SCENES, n_boot=4000, seed=1, type_names=("t0", "t1"))["per_type"]["t0"]
    assert t0["cr_ci95"] == [1.0, 1.0] and t0["sr_ci95"] == [0.5, 1.0]  # t0: A 3/3, B 1/2 (BB 1/2 .. AA 1)


WEAKER = pa.table({n: [r[i] for r in [("A", 2, 0, False, False, False, "dropped", 1.0),
                                      ("B", 0, 1, True, False, False, "", 1.0),
                                      ("B", 1, 1, False, False, True, "dropped", 1.0)]]
                   for i, n in enumerate(NAMES)})


def test_paired_difference_resamples_both_methods_on_the_same_scenes() -> None:
    """A = ATTEMPTS (SR: scene A 3/5, B 2/3), B = WEAKER (A 0/1, B 1/2): draws AA, AB, BB give
    3/5 - 0, 5/8 - 1/3 and 2/3 - 1/2; CR: AA 4/6 - 0, AB 4/5 - 1/5, BB 1 - 1/2."""
    d = difference(ATTEMPTS, WEAKER, SCENES, n_boot=4000, seed=1)
    assert d["sr"]["value"] == pytest.approx(5 / 8 - 1 / 3)
    assert d["sr"]["ci95"] == [pytest.approx(2 / 3 - 1 / 2), pytest.approx(3 / 5)]
    assert d["cr"]["value"] == pytest.approx(4 / 5 - 1 / 5)
    assert d["cr"]["ci95"] == [pytest.approx(1 / 2), pytest.approx(2 / 3)]
    assert d["sr"]["p_not_better"] == 0.0
    reverse = difference(WEAKER, ATTEMPTS, SCENES, n_boot=4000, seed=1)
    assert reverse["sr"]["value"] == pytest.approx(-(5 / 8 - 1 / 3)) and reverse["sr"]["p_not_better"] == 1.0

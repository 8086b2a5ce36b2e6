"""The value types of the grasp protocol: a grasp type as the simulator runs it, what a run has
measured so far (``Trace``), and a candidate's outcome (``GraspResult``, one row of the grasps table)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from graspforge.hand import HandSpec
from graspforge.hand.spec import GraspType
from graspforge.sim.motion import Pose
from graspforge.sim.protocol import ROBUST_DIRECTIONS

#: Why a candidate is not a success. The first three gates (``penetration``, ``self_collision``,
#: ``missing_key_links``) are checked at closure, in this order; ``not_reproducible`` is a success
#: that failed the perturbed re-run (``protocol.reproduce``).
FAILURE_REASONS = ("pruned", "no_contact", "penetration", "self_collision", "missing_key_links",
                   "slipped_while_closing", "fell_during_hold", "fell_during_shake", "not_reproducible",
                   "unstable_physics")
GATE_REASONS = ("penetration", "self_collision", "missing_key_links", "not_reproducible")

@dataclass
class GraspResult:
    """The outcome of one candidate (one row of the ``grasps`` table).

    ``theta`` (J,) float64 rad: joint angles at the end of closing (the grasp label);
    ``touched_links``: names of hand links touching the object after closing;
    ``displacement_m`` / ``rotation_rad``: object motion relative to the palm at the end of the last
    phase simulated, since the settled pose (the closure pose, for a candidate that failed before
    settling); ``penetration_m``: deepest hand–object
    penetration after closing; ``self_penetration_m``: deepest penetration between two
    non-adjacent hand links after closing; ``held``: per gravity direction of
    ``ROBUST_DIRECTIONS`` (+x, -x, +y, -y, +z, -z) whether the object held, None where not
    tested (not a success, the re-test is off, or an earlier direction failed); ``robust``:
    a success that held in all six; ``steps``: mj_step calls spent, ``robust_steps`` of them
    in the re-test; ``wrist_shift`` (3,) m, object frame: how far ``protocol.recentre`` moved the
    wrist from the candidate's pose (zero when it did not): the label is the moved pose's.
    """

    success: bool
    failure_reason: str
    theta: np.ndarray
    n_contacts: int
    touched_links: list[str]
    contact_coverage: float
    displacement_m: float
    rotation_rad: float
    penetration_m: float
    self_penetration_m: float
    held: tuple[bool | None, ...]
    robust: bool
    steps: int
    robust_steps: int
    wrist_shift: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def pruned(cls, theta_open: np.ndarray) -> GraspResult:
        """The row of a candidate the sample stage pruned (never simulated: 0 steps)."""
        return cls(False, "pruned", np.asarray(theta_open, dtype=float), 0, [], 0.0, 0.0, 0.0, 0.0, 0.0,
                   (None,) * len(ROBUST_DIRECTIONS), False, 0, 0)


class SimulatedType(NamedTuple):
    """One grasp type as the simulator runs it: (J,) rad coupled open and close poses, the link indices
    of its contact links and of each key-link group (none when ``gates.key_links`` is off)."""

    theta_open: np.ndarray
    theta_close: np.ndarray
    contact_links: set[int]
    key_links: list[set[int]]

    @classmethod
    def of(cls, hand: HandSpec, grasp: GraspType, key_links: bool) -> SimulatedType:
        """``grasp`` of ``hand``; ``key_links`` false leaves the key-link groups out."""
        key = [{hand.link_index(n) for n in k} for k in grasp.key_links] if key_links else []
        return cls(hand.couple(grasp.open), hand.couple(grasp.close), {hand.link_index(n) for n in grasp.contact_links},
                   key)


@dataclass
class Trace:
    """What a candidate's run has measured so far (see GraspResult); ``ref`` is the motion reference
    (the closure pose, then the settled pose), ``released`` the step count at the weld's release."""

    theta: np.ndarray
    steps: int = 0
    n_contacts: int = 0
    touched: set[int] = field(default_factory=set)
    penetration: float = 0.0
    self_penetration: float = 0.0
    ref: Pose | None = None
    released: int = 0
    disp: float = 0.0
    rot: float = 0.0

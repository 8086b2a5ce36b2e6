"""The grasp protocol compiled once for the simulator: every duration a count of ``physics.timestep``
steps, every threshold in the unit the checks compare in (``Schedule.of(protocol)``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from graspforge.sim.protocol import ROBUST_DIRECTIONS, Protocol


@dataclass(frozen=True)
class Schedule:
    """Step counts (``Protocol.steps``: ``duration_scale`` applied, at least 1) and thresholds of the phases
    ``GraspSimulator.PHASES`` run, in their order.

    ``check_steps``: steps between the numpy checks; ``press_min_steps`` / ``press_max_steps``: the press
    after the kinematic closing (``phases.close_settle_min_s`` / ``close_settle_s``); ``release_steps``;
    ``settle_max_steps``: counted from the weld's release, the release's steps included;
    ``hold_min_steps`` / ``hold_max_steps``; ``shake_pulses``: pulses per axis, the shake's threshold
    scale; ``robust_hold_min_steps`` / ``robust_hold_max_steps``: per gravity direction of the re-test;
    ``hold_direction``: the index (``ROBUST_DIRECTIONS``) of the re-test direction the hold has already
    run, or None: the one whose gravity is the hold's, when the re-test's minimum and maximum are no longer
    than the hold's (from the same settled state it re-runs a prefix of the hold, bit for bit).
    Thresholds: object motion relative to the palm (m, rad) and its rest speeds (m/s, rad/s).
    """

    check_steps: int
    press_min_steps: int
    press_max_steps: int
    release_steps: int
    settle_max_steps: int
    hold_min_steps: int
    hold_max_steps: int
    shake_pulses: int
    robust_hold_min_steps: int
    robust_hold_max_steps: int
    max_displacement_m: float
    max_rotation_rad: float
    settle_max_rotation_rad: float
    rest_speed_m_s: float
    rest_angular_speed_rad_s: float
    hold_direction: int | None

    @classmethod
    def of(cls, protocol: Protocol) -> Schedule:
        """The schedule of ``protocol``."""
        ph, rb, ok, steps = protocol.phases, protocol.robust, protocol.success, protocol.steps
        hold = [i for i, axis in enumerate(ROBUST_DIRECTIONS.values())
                if tuple(rb.gravity_m_s2 * a for a in axis) == tuple(protocol.gravity)]
        prefix = steps(rb.hold_min_s) <= steps(ph.hold_min_s) and steps(rb.hold_max_s) <= steps(ph.hold_max_s)
        return cls(
            check_steps=ph.check_steps,
            press_min_steps=steps(ph.close_settle_min_s), press_max_steps=steps(ph.close_settle_s),
            release_steps=steps(ph.release_s), settle_max_steps=steps(ph.settle_max_s),
            hold_min_steps=steps(ph.hold_min_s), hold_max_steps=steps(ph.hold_max_s),
            shake_pulses=protocol.shake_pulses(),
            robust_hold_min_steps=steps(rb.hold_min_s), robust_hold_max_steps=steps(rb.hold_max_s),
            max_displacement_m=ok.max_displacement_m, max_rotation_rad=math.radians(ok.max_rotation_deg),
            settle_max_rotation_rad=math.radians(ok.settle_max_rotation_deg),
            rest_speed_m_s=ph.rest_speed, rest_angular_speed_rad_s=ph.rest_angular_speed,
            hold_direction=hold[0] if hold and prefix else None,
        )

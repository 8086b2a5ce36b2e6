"""The MuJoCo grasp protocol (close, gates, release, hold, shake, robustness re-test), shared by
``simulate`` and ``evaluate``.

``Protocol`` holds every constant; ``SimObject`` is the object as plain arrays;
``GraspSimulator(hand, obj, protocol).simulate(type, wrist_pos, wrist_quat)`` runs one
candidate and returns a ``GraspResult``. See docs/simulate.md.
"""

from graspforge.sim.builder import ModelBuilder, SimObject
from graspforge.sim.model import GraspModel, actuator_table, grasp_builder
from graspforge.sim.protocol import (
    ROBUST_DIRECTIONS,
    Actuators,
    Contact,
    Gates,
    Phases,
    Physics,
    Protocol,
    Recentre,
    Reproduce,
    Robust,
    Shake,
    Success,
)
from graspforge.sim.run import FAILURE_REASONS, GATE_REASONS, GraspResult, GraspSimulator
from graspforge.sim.schedule import Schedule

__all__ = [
    "FAILURE_REASONS", "GATE_REASONS", "ROBUST_DIRECTIONS", "Actuators", "Contact", "Gates", "GraspModel",
    "GraspResult", "GraspSimulator", "ModelBuilder", "Phases", "Physics", "Protocol", "Recentre", "Reproduce", "Robust",
    "Schedule", "Shake", "SimObject", "Success", "actuator_table", "grasp_builder",
]

"""The MuJoCo grasp protocol (close, release, hold, shake), shared by ``simulate`` and ``evaluate``.

``Protocol`` holds every constant; ``SimObject`` is the object as plain arrays;
``GraspSimulator(hand, obj, protocol).simulate(type, wrist_pos, wrist_quat)`` runs one
candidate and returns a ``GraspResult``. See docs/simulate.md.
"""

from graspforge.sim.builder import ModelBuilder, SimObject
from graspforge.sim.model import GraspModel, actuator_table, grasp_builder
from graspforge.sim.protocol import Actuators, Contact, Phases, Physics, Protocol, Shake, Success
from graspforge.sim.run import FAILURE_REASONS, GraspResult, GraspSimulator

__all__ = [
    "FAILURE_REASONS",
    "Actuators",
    "Contact",
    "GraspModel",
    "GraspResult",
    "ModelBuilder",
    "GraspSimulator",
    "Phases",
    "Physics",
    "Protocol",
    "Shake",
    "SimObject",
    "Success",
    "actuator_table",
    "grasp_builder",
]

"""The hand, defined once (``specs/<name>.yaml``) and derived three ways: MjSpec parts for MuJoCo,
python-fcl collision geometry, and a differentiable torch layer. See docs/hand.md."""

from graspforge.hand.collision import HandCollision
from graspforge.hand.kinematics import forward_kinematics, tip_positions
from graspforge.hand.mjspec import HandIndex, add_hand
from graspforge.hand.spec import GraspType, HandSpec, available_hands, load_hand
from graspforge.hand.surface import HandSurface, hand_surface

__all__ = [
    "GraspType", "HandCollision", "HandIndex", "HandLayer", "HandSpec", "HandSurface", "available_hands",
    "forward_kinematics", "add_hand", "hand_surface", "load_hand", "tip_positions",
]


def __getattr__(name: str):
    """``HandLayer`` is imported lazily so that non-torch users do not pay torch's import."""
    if name == "HandLayer":
        from graspforge.hand.layer import HandLayer

        return HandLayer
    raise AttributeError(name)

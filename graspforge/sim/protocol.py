"""Every constant of the grasp-simulation protocol, as a typed config (justification: docs/simulate.md).

Times are seconds of simulated time, lengths metres, angles as named (``_deg`` degrees,
otherwise radians). ``duration_scale`` multiplies every phase duration (the benchmark's
label-stability check runs the protocol with 2.0).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np


def knob(default: Any, help_text: str) -> Any:
    """A config field with its default and its CLI help text (``metadata["help"]``)."""
    return field(default=default, metadata={"help": help_text})


@dataclass
class Physics:
    """MuJoCo ``<option>``: step size, integrator, friction cone, flags."""

    timestep: float = knob(0.002, "Step size (s). 2 ms is MuJoCo's default and stable with these soft contacts.")
    integrator: Literal["Euler", "implicitfast", "implicit", "RK4"] = knob("implicitfast",
        "``implicitfast``: implicit in velocity (joint damping, actuator gains) at Euler cost.")
    cone: Literal["elliptic", "pyramidal"] = knob("elliptic",
        "Elliptic friction cones: no pyramid approximation error on grasp friction.")
    impratio: float = knob(10.0, "Ratio of frictional to normal constraint impedance; 10 makes sticking contacts hold.")
    solver: Literal["Newton", "CG", "PGS"] = knob("Newton",
        "Constraint solver: Newton converges in a few iterations on small grasp problems.")
    iterations: int = knob(100, "Solver iteration cap (MuJoCo default 100).")
    ls_iterations: int = knob(50, "Line-search iteration cap (MuJoCo default 50).")
    tolerance: float = knob(1e-8,
        "Solver stops when the relative cost improvement is below this (MuJoCo default 1e-8).")
    flags: dict[str, str] = field(default_factory=dict, metadata={
        "help": "Extra ``<option><flag>`` attributes (e.g. ``{warmstart: disable}``); none by default."})

    def __post_init__(self) -> None:
        if not 0 < self.timestep <= 0.1:
            raise ValueError(f"physics.timestep must be in (0, 0.1] s, got {self.timestep}")
        if self.impratio < 1:
            raise ValueError(f"physics.impratio must be >= 1, got {self.impratio}")


@dataclass
class Contact:
    """Contact parameters of hand and object geoms (MuJoCo units)."""

    condim: Literal[1, 3, 4, 6] = knob(6,
        "6 = normal + 2 tangential + torsional + 2 rolling friction: a finger pad resists the object spinning "
        "and rolling in a pinch (4 drops rolling).")
    hand_friction: float = knob(1.0,
        "Hand sliding friction; unused hand–object (object geoms have priority), kept for hand–hand.")
    torsional_friction: float = knob(0.01, "Torsional friction (m): a 1 cm contact patch.")
    rolling_friction: float = knob(0.003,
        "Rolling friction (m): a soft finger pad's ~3 mm contact half-width (the scene drop uses 2 mm).")
    solref: tuple[float, float] = knob((0.004, 1.0),
        "(timeconst s, dampratio): critically damped, 2 timesteps (MuJoCo's recommended minimum).")
    solimp: tuple[float, float, float, float, float] = knob((0.95, 0.99, 0.001, 0.5, 2.0),
        "(dmin, dmax, width m, midpoint, power): stiff contacts reaching full impedance within 1 mm.")

    def __post_init__(self) -> None:
        if self.solref[0] <= 0 or self.solref[1] <= 0:
            raise ValueError(f"contact.solref must be positive, got {self.solref}")


@dataclass
class Actuators:
    """Scales applied to the hand spec's position-actuator gains and torque limits."""

    kp_scale: float = knob(1.0, "Multiplies every actuator's kp (spec: 4-6 N·m/rad).")
    force_limit_scale: float = knob(1.0, "Multiplies every torque limit (spec: ~10 N at the fingertip).")

    def __post_init__(self) -> None:
        if self.kp_scale <= 0 or self.force_limit_scale <= 0:
            raise ValueError("actuators.kp_scale and force_limit_scale must be > 0")


@dataclass
class Phases:
    """Durations and early-exit thresholds of close → release → settle → hold (seconds of simulated time).

    Simulate closes kinematically: the joints move without dynamics, ``kinematic_step_rad`` at a time, each
    stopping one step before its link or a link after it would touch the object; then the targets jump to
    the close pose and the fingers press for ``close_settle_s`` (at least ``close_settle_min_s``).
    Evaluate's ramp closing (``execution.closing``) uses ``close_ramp_s`` and ``close_settle_s``.
    """

    check_steps: int = knob(10,
        "Steps between the cheap numpy checks (early exits, NaN/instability); 10 = every 20 ms.")
    close_ramp_s: float = knob(0.25,
        "Evaluate's ramp closing: actuator targets ramp linearly from theta_open to theta_close over this time.")
    close_settle_s: float = knob(0.15,
        "After the kinematic closing (or evaluate's ramp), at most this long for the fingers to come to rest on "
        "the object.")
    kinematic_step_rad: float = knob(0.02, "Largest joint move of one kinematic closing step (rad).")
    close_settle_min_s: float = knob(0.05, "After the kinematic closing, the fingers press at least this long.")
    settle_joint_speed: float = knob(0.1, "Fingers are at rest when every joint speed is below this (rad/s).")
    release_s: float = knob(0.15,
        "Weld released, the object damped by release_damping (gravity as release_gravity says): an object "
        "squeezed out of the fingers here slipped.")
    release_gravity: bool = knob(True,
        "Gravity (protocol.gravity) acts from the weld's release on: the object settles into the fingers under "
        "its own weight, as it does when evaluate lets go of it in a scene. false: off until the hold "
        "(simulate code_version <= 12).")
    release_damping: tuple[float, float] = knob((0.0, 0.0),
        "Linear (N·s/m) and angular (N·m·s/rad) damping on the object during release_s only (code_version <= 12: "
        "20, 0.2 without gravity, so the object slid into the fingers' equilibrium); 0, 0: it is free.")
    settle_max_s: float = knob(0.3,
        "After the release, undamped, the object must come to rest in the hand within this long of the weld's "
        "release (else slipped_while_closing); the hold, shake and robust re-test measure motion from that "
        "settled pose.")
    hold_min_s: float = knob(0.02,
        "Gravity on: hold at least this long before checking for rest (0.02 s: the first check; the settle already "
        "ran under gravity; code_version <= 13: 0.1) ...")
    hold_max_s: float = knob(0.5, "... and at most this long.")
    rest_speed: float = knob(0.01, "The object is at rest when its speed is below this (m/s) ...")
    rest_angular_speed: float = knob(0.1, "... and its angular speed below this (rad/s).")

    def __post_init__(self) -> None:
        if self.check_steps < 1:
            raise ValueError(f"phases.check_steps must be >= 1, got {self.check_steps}")
        if min(self.close_ramp_s, self.release_s, self.hold_max_s) <= 0 or self.hold_min_s > self.hold_max_s:
            raise ValueError("phases: durations must be > 0 and hold_min_s <= hold_max_s")
        if not self.kinematic_step_rad > 0 or not 0 <= self.close_settle_min_s <= self.close_settle_s:
            raise ValueError("phases: kinematic_step_rad > 0 and 0 <= close_settle_min_s <= close_settle_s required")
        if len(self.release_damping) != 2 or min(self.release_damping) < 0:
            raise ValueError(f"phases.release_damping must be two values >= 0, got {self.release_damping}")
        if not self.settle_max_s > self.release_s:
            raise ValueError(f"phases.settle_max_s must be > release_s, got {self.settle_max_s}")


@dataclass
class Shake:
    """The shake along the hand's own x, y, z axes, at once (``axes: together``) or in turn: the hand stays
    fixed and the object's frame accelerates, gravity minus the hand's acceleration.

    Each axis gets ``cycles`` smooth bipolar pulses
    ``d(t) = A/1.299 (sin 2πft − ½ sin 4πft)``: peak ±A, zero velocity at both ends. The shake's motion is
    measured from the pose it starts in, against the success thresholds times the pulses per axis: they
    bound the mean motion per pulse set, so a longer shake tests the same.
    """

    amplitude_m: float = knob(0.005, "Peak displacement A (m).")
    frequency_hz: float = knob(4.0,
        "Pulse frequency f (Hz): peak acceleration ≈ 83 A f² (6.7 m/s² ≈ 0.68 g at the defaults).")
    cycles: int = knob(1, "Pulses per axis (multiplied by ``duration_scale``).")
    axes: Literal["together", "sequential"] = knob("together",
        "together: each palm axis gets its pulses at the same time, a pulse along the palm's diagonal (peak A per "
        "axis, sqrt(3) A along it) in a third of the steps; sequential: x, then y, then z (code_version <= 13).")

    def __post_init__(self) -> None:
        if self.amplitude_m < 0 or self.frequency_hz <= 0 or self.cycles < 0:
            raise ValueError("shake: amplitude_m >= 0, frequency_hz > 0, cycles >= 0 required")
        if self.axes not in ("sequential", "together"):
            raise ValueError(f"shake.axes must be sequential or together, got {self.axes!r}")


@dataclass
class Success:
    """Success = the object moved less than both thresholds relative to the palm: since closure while the
    release and settle run (the rotation against ``settle_max_rotation_deg``), since the settled pose in
    the hold, and per pulse set in the shake (``Shake``)."""

    max_displacement_m: float = knob(0.05,
        "Translation of the object's COM in the palm frame (m): since the settled pose (phases.settle_max_s), "
        "while the release and settle run since closure, in the shake per pulse set.")
    max_rotation_deg: float = knob(15.0, "Rotation of the object relative to the palm (degrees), measured alike.")
    settle_max_rotation_deg: float = knob(30.0,
        "While the object is released and settles, its rotation since closure is bounded by this "
        "(degrees) instead of max_rotation_deg: an object turning into the fingers' equilibrium, as a rim pinch "
        "pivots 15-20 deg on a thin wall, has not slipped.")

    def __post_init__(self) -> None:
        if not self.max_displacement_m > 0 or not self.max_rotation_deg > 0:
            raise ValueError("success: max_displacement_m and max_rotation_deg must be > 0")
        if not self.settle_max_rotation_deg > 0:
            raise ValueError(f"success.settle_max_rotation_deg must be > 0, got {self.settle_max_rotation_deg}")


@dataclass
class Gates:
    """Physical-validity gates a grasp must pass at closure to count as a success (docs/simulate.md).

    Each is checked once the fingers have closed; a candidate failing one ends there with the
    gate's failure reason (``penetration``, ``self_collision``, ``missing_key_links``).
    """

    max_penetration_m: float | None = knob(0.002,
        "Deepest hand-object penetration allowed at closure (m); null turns the gate off.")
    max_self_penetration_m: float | None = knob(0.001,
        "Deepest penetration allowed between two non-adjacent hand links at closure (m); null turns the gate off.")
    key_links: bool = knob(True, "Every key link of the grasp type (hand spec ``key_links``) must touch the object.")
    kinematic_key_links: bool = knob(False,
        "true: missing_key_links right after the kinematic closing, without the press, when a key-link group has "
        "no link on a finger that touched the object on the way (``FingerCloser.can_touch``: such a finger rests "
        "at the close pose, the press's target); the re-centring then moves from that closing's contacts. On five "
        "tuning objects: 0.76 x the steps, 6 % more robust labels, but 8 % of the default's lost (docs/simulate.md).")

    def __post_init__(self) -> None:
        for name in ("max_penetration_m", "max_self_penetration_m"):
            value = getattr(self, name)
            if value is not None and not value >= 0:
                raise ValueError(f"gates.{name} must be >= 0 or null, got {value}")


#: The six gravity directions of the robustness test, object frame (``Robust.order`` permutes them).
ROBUST_DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0),
    "-y": (0.0, -1.0, 0.0), "+z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0),
}


@dataclass
class Robust:
    """Robustness re-test of every success: hold under gravity along each of +-x, +-y, +-z (Dexonomy).

    Each direction starts from the settled state (the object at rest in the hand after the release, under
    ``protocol.gravity`` when ``phases.release_gravity``): gravity of ``gravity_m_s2``
    is set along the direction (weld off), and the object must stay
    within the ``success`` thresholds of the settled pose for the hold. Directions run
    in ``order`` and stop at the first one that fails.
    """

    enabled: bool = knob(True, "Re-test successes under the six gravity directions (false: robust = null columns).")
    gravity_m_s2: float = knob(9.81, "Magnitude of the gravity applied along each direction (m/s^2).")
    order: tuple[str, ...] = knob(("+z", "+y", "-y", "+x", "-x", "-z"),
        "Order the six directions are tested in (a permutation of +x -x +y -y +z -z): the likeliest failures first.")
    hold_min_s: float = knob(0.02,
        "Each direction holds at least this long before checking for rest ... 0.02 s is the first check "
        "(phases.check_steps): the object starts at rest, and a free one moves at 0.2 m/s by then.")
    hold_max_s: float = knob(0.5, "... and at most this long (rest: phases.rest_speed and rest_angular_speed).")

    def __post_init__(self) -> None:
        if sorted(self.order) != sorted(ROBUST_DIRECTIONS):
            raise ValueError(
                f"robust.order must list each of {', '.join(ROBUST_DIRECTIONS)} once, got {list(self.order)}"
            )
        if not self.gravity_m_s2 > 0 or not 0 < self.hold_min_s <= self.hold_max_s:
            raise ValueError("robust: gravity_m_s2 > 0 and 0 < hold_min_s <= hold_max_s required")


@dataclass
class Reproduce:
    """Reproducibility re-test of every success: the whole protocol again from the wrist pose moved
    ``offset_m`` along a random direction and turned ``angle_deg`` about a random axis.

    A success that fails any of the ``trials`` ends as ``not_reproducible``: a grasp that holds at
    one exact pose only is a knife-edge label (its outcome also flips with the phase timing,
    docs/simulate.md "label stability"), and no predictor places a hand that exactly. The
    directions are drawn from a generator seeded by the candidate's own pose and type, so the
    result does not depend on the order or the shard candidates run in.
    """

    trials: int = knob(0, "Perturbed re-runs every success must also pass; 0 (default) turns the re-test off.")
    offset_m: float = knob(0.002, "Wrist translation of each re-run (m), along a random unit direction.")
    angle_deg: float = knob(2.0, "Wrist rotation of each re-run (degrees), about a random unit axis.")

    def __post_init__(self) -> None:
        if self.trials < 0 or self.offset_m < 0 or self.angle_deg < 0:
            raise ValueError("reproduce: trials, offset_m and angle_deg must be >= 0")


@dataclass
class Recentre:
    """Re-runs of a candidate whose closing missed one of its grasp type's key links, the wrist moved
    toward the object each time.

    At closure, for each key-link group that does not touch, the nearest points between its links and
    the object (``mj_geomDistance``) give the vector that would bring it to the object; the wrist is
    translated by their mean (each lengthened by ``margin_m``) and the candidate runs again from the
    open hand, at most ``trials`` times while the total move stays within ``max_shift_m``. The label is
    the last run's, at the moved wrist (``wrist_pos``; the move is ``wrist_shift``): a grid pose that
    missed a digit by a few millimetres becomes the grasp it was aiming at.
    """

    trials: int = knob(2, "Re-runs of a missing_key_links candidate, each from the wrist moved again; 0 = off.")
    kinematic_trials: int = knob(2,
        "Before each re-run, up to this many kinematic closings (no dynamics, ~1 ms "
        "each) at the moved wrist, each moving it on toward the key-link groups that closing did not touch.")
    kinematic_gate: bool = knob(True,
        "A re-run is made only when the kinematic closing at the moved wrist touches every key-link group; "
        "otherwise the re-runs end (a re-run whose kinematic closing misses a key link almost always ends "
        "missing_key_links after its press).")
    margin_m: float = knob(0.002, "Each group's move goes this far (m) past the nearest object point.")
    max_shift_m: float = knob(0.03,
        "The total move of the wrist (m) a re-run may reach; a longer move ends the re-runs.")

    def __post_init__(self) -> None:
        if min(self.trials, self.kinematic_trials) < 0 or self.margin_m < 0 or not self.max_shift_m > 0:
            raise ValueError("recentre: trials >= 0, kinematic_trials >= 0, margin_m >= 0 and max_shift_m > 0 required")


@dataclass
class Protocol:
    """The whole grasp protocol: physics, contacts, actuators, phase timing, shake, success, gates,
    reproducibility, robustness and re-centring."""

    physics: Physics = field(default_factory=Physics)
    contact: Contact = field(default_factory=Contact)
    actuators: Actuators = field(default_factory=Actuators)
    phases: Phases = field(default_factory=Phases)
    shake: Shake = field(default_factory=Shake)
    success: Success = field(default_factory=Success)
    gates: Gates = field(default_factory=Gates)
    reproduce: Reproduce = field(default_factory=Reproduce)
    robust: Robust = field(default_factory=Robust)
    recentre: Recentre = field(default_factory=Recentre)
    gravity: tuple[float, float, float] = knob((0.0, 0.0, -9.81),
        "Gravity during hold and shake (m/s^2, object frame = world: procedural objects stand on z = 0).")
    object_friction: float | None = knob(None,
        "Sliding friction of the object surface; null = the object library's value.")
    noslip_iterations: int = knob(3,
        "Iterations of MuJoCo's no-slip post-solver (0 = off) in the grasp models, from the weld's release on "
        "(simulate) and throughout (evaluate): removes the slow slip that soft contacts allow inside the friction "
        "cone, which lets held objects creep under the shake.")
    closing_condim: Literal[1, 3, 4, 6] = knob(3,
        "Contact dimensionality while the fingers close on the welded object (simulate only): 3 = sliding "
        "friction, no torsional or rolling friction to resist a spin or roll of an object that cannot move; "
        "contact.condim from the weld's release on.")
    hand_self_collision: bool | Literal["thumb"] = knob(False,
        "Hand-hand contacts in the physics. false: fingers close through each other and the self_collision gate "
        "rejects the overlaps. thumb: the thumb's links collide with the other fingers', so a thumb closing over "
        "them rests on them; more labels, which execute worse in cluttered scenes (docs/simulate.md). true: "
        "every non-adjacent link pair.")
    duration_scale: float = knob(1.0,
        "Multiplies every phase duration and the shake's cycle count (label-stability checks).")

    def __post_init__(self) -> None:
        if self.duration_scale <= 0:
            raise ValueError(f"duration_scale must be > 0, got {self.duration_scale}")
        if self.noslip_iterations < 0:
            raise ValueError(f"noslip_iterations must be >= 0, got {self.noslip_iterations}")
        if self.object_friction is not None and self.object_friction <= 0:
            raise ValueError(f"object_friction must be > 0, got {self.object_friction}")
        if self.hand_self_collision not in (True, False, "thumb"):
            raise ValueError(f"hand_self_collision must be true, false or thumb, got {self.hand_self_collision!r}")

    def steps(self, seconds: float) -> int:
        """Steps of ``seconds`` of simulated time, scaled by ``duration_scale`` (at least 1)."""
        return max(1, round(seconds * self.duration_scale / self.physics.timestep))

    def shake_pulses(self) -> int:
        """Shake pulses per axis: ``shake.cycles`` scaled by ``duration_scale``."""
        return round(self.shake.cycles * self.duration_scale)

    def shake_trajectory(self) -> np.ndarray:
        """(n, 3) float64, metres, palm frame: the hand's shake offset at the end of each shake step."""
        s = self.shake
        cycles = self.shake_pulses()
        n_axis = round(cycles / s.frequency_hz / self.physics.timestep)
        if n_axis == 0 or s.amplitude_m == 0:
            return np.zeros((0, 3))
        u = 2 * np.pi * s.frequency_hz * self.physics.timestep * np.arange(1, n_axis + 1)
        d = s.amplitude_m / 1.299038 * (np.sin(u) - 0.5 * np.sin(2 * u))
        if s.axes == "together":
            return np.repeat(d[:, None], 3, axis=1)
        out = np.zeros((3 * n_axis, 3))
        for axis in range(3):
            out[axis * n_axis:(axis + 1) * n_axis, axis] = d
        return out

    def shake_acceleration(self) -> np.ndarray:
        """(n, 3) float64, m/s^2, palm frame: the acceleration of each shake step that moves a body at rest
        through ``shake_trajectory`` under MuJoCo's semi-implicit Euler update (its second difference from
        rest). The shake accelerates the object's frame instead of moving the hand: gravity minus this."""
        path = self.shake_trajectory()
        start = np.zeros((2, 3))
        return np.diff(np.vstack([start, path]), n=2, axis=0) / self.physics.timestep**2

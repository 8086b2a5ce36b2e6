"""Every constant of the grasp-simulation protocol, as a typed config (justification: docs/simulate.md).

Times are seconds of simulated time, lengths metres, angles as named (``_deg`` degrees,
otherwise radians). ``duration_scale`` multiplies every phase duration (the benchmark's
label-stability check runs the protocol with 2.0).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np


@dataclass
class Physics:
    """MuJoCo ``<option>``: step size, integrator, friction cone, flags."""

    #: Step size (s). 2 ms is MuJoCo's default and stable with these soft contacts.
    timestep: float = 0.002
    #: ``implicitfast``: implicit in velocity (joint damping, actuator gains) at Euler cost.
    integrator: Literal["Euler", "implicitfast", "implicit", "RK4"] = "implicitfast"
    #: Elliptic friction cones: no pyramid approximation error on grasp friction.
    cone: Literal["elliptic", "pyramidal"] = "elliptic"
    #: Ratio of frictional to normal constraint impedance; 10 makes sticking contacts hold.
    impratio: float = 10.0
    #: Constraint solver: Newton converges in a few iterations on small grasp problems.
    solver: Literal["Newton", "CG", "PGS"] = "Newton"
    #: Solver iteration cap (MuJoCo default 100).
    iterations: int = 100
    #: Line-search iteration cap (MuJoCo default 50).
    ls_iterations: int = 50
    #: Solver stops when the relative cost improvement is below this (MuJoCo default 1e-8).
    tolerance: float = 1e-8
    #: Extra ``<option><flag>`` attributes (e.g. ``{"warmstart": "disable"}``); none by default.
    flags: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not 0 < self.timestep <= 0.1:
            raise ValueError(f"physics.timestep must be in (0, 0.1] s, got {self.timestep}")
        if self.impratio < 1:
            raise ValueError(f"physics.impratio must be >= 1, got {self.impratio}")


@dataclass
class Contact:
    """Contact parameters of hand and object geoms (MuJoCo units)."""

    #: 4 = normal + 2 tangential + torsional friction (resists the object spinning in a pinch).
    condim: Literal[1, 3, 4, 6] = 4
    #: Hand sliding friction; unused hand–object (object geoms have priority), kept for hand–hand.
    hand_friction: float = 1.0
    #: Torsional friction (m): a 1 cm contact patch.
    torsional_friction: float = 0.01
    #: Rolling friction (m): practically none, as for rigid bodies.
    rolling_friction: float = 0.0001
    #: (timeconst s, dampratio): critically damped, 2 timesteps (MuJoCo's recommended minimum).
    solref: tuple[float, float] = (0.004, 1.0)
    #: (dmin, dmax, width m, midpoint, power): stiff contacts reaching full impedance within 1 mm.
    solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)

    def __post_init__(self) -> None:
        if self.solref[0] <= 0 or self.solref[1] <= 0:
            raise ValueError(f"contact.solref must be positive, got {self.solref}")


@dataclass
class Actuators:
    """Scales applied to the hand spec's position-actuator gains and torque limits."""

    #: Multiplies every actuator's kp (spec: 4-6 N·m/rad).
    kp_scale: float = 1.0
    #: Multiplies every torque limit (spec: ~10 N at the fingertip).
    force_limit_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.kp_scale <= 0 or self.force_limit_scale <= 0:
            raise ValueError("actuators.kp_scale and force_limit_scale must be > 0")


@dataclass
class Phases:
    """Durations and early-exit thresholds of close → release → hold (seconds of simulated time)."""

    #: Steps between the cheap numpy checks (early exits, NaN/instability); 10 = every 20 ms.
    check_steps: int = 10
    #: Actuator targets ramp linearly from theta_open to theta_close over this time.
    close_ramp_s: float = 0.25
    #: After the ramp, at most this long for the fingers to come to rest on the object.
    close_settle_s: float = 0.15
    #: Fingers are at rest when every joint speed is below this (rad/s).
    settle_joint_speed: float = 0.1
    #: Weld released, gravity still off: an object squeezed out of the fingers here slipped.
    release_s: float = 0.05
    #: Gravity on: hold at least this long before checking for rest ...
    hold_min_s: float = 0.1
    #: ... and at most this long.
    hold_max_s: float = 0.5
    #: The object is at rest when its speed is below this (m/s) ...
    rest_speed: float = 0.01
    #: ... and its angular speed below this (rad/s).
    rest_angular_speed: float = 0.1

    def __post_init__(self) -> None:
        if self.check_steps < 1:
            raise ValueError(f"phases.check_steps must be >= 1, got {self.check_steps}")
        if min(self.close_ramp_s, self.release_s, self.hold_max_s) <= 0 or self.hold_min_s > self.hold_max_s:
            raise ValueError("phases: durations must be > 0 and hold_min_s <= hold_max_s")


@dataclass
class Shake:
    """The hand (its mocap target) shakes along its own x, y, z axes in turn.

    Each axis gets ``cycles`` smooth bipolar pulses
    ``d(t) = A/1.299 (sin 2πft − ½ sin 4πft)``: peak ±A, zero velocity at both ends.
    """

    #: Peak displacement A (m).
    amplitude_m: float = 0.005
    #: Pulse frequency f (Hz): peak acceleration ≈ 83 A f² (6.7 m/s² ≈ 0.68 g at the defaults).
    frequency_hz: float = 4.0
    #: Pulses per axis (multiplied by ``duration_scale``).
    cycles: int = 1

    def __post_init__(self) -> None:
        if self.amplitude_m < 0 or self.frequency_hz <= 0 or self.cycles < 0:
            raise ValueError("shake: amplitude_m >= 0, frequency_hz > 0, cycles >= 0 required")


@dataclass
class Success:
    """Success = after the shake the object moved less than both thresholds relative to the palm."""

    #: Translation of the object's COM in the palm frame since closure (m).
    max_displacement_m: float = 0.05
    #: Rotation of the object relative to the palm since closure (degrees).
    max_rotation_deg: float = 15.0


@dataclass
class Protocol:
    """The whole grasp protocol: physics, contacts, actuators, phase timing, shake, success."""

    physics: Physics = field(default_factory=Physics)
    contact: Contact = field(default_factory=Contact)
    actuators: Actuators = field(default_factory=Actuators)
    phases: Phases = field(default_factory=Phases)
    shake: Shake = field(default_factory=Shake)
    success: Success = field(default_factory=Success)
    #: Gravity during hold and shake (m/s^2, object frame = world: procedural objects stand on z = 0).
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    #: Sliding friction of the object surface; None = the object library's value.
    object_friction: float | None = None
    #: Hand–hand contacts; off: candidate poses are self-collision free and fingers close in parallel.
    hand_self_collision: bool = False
    #: Multiplies every phase duration and the shake's cycle count (label-stability checks).
    duration_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.duration_scale <= 0:
            raise ValueError(f"duration_scale must be > 0, got {self.duration_scale}")
        if self.object_friction is not None and self.object_friction <= 0:
            raise ValueError(f"object_friction must be > 0, got {self.object_friction}")

    def steps(self, seconds: float) -> int:
        """Steps of ``seconds`` of simulated time, scaled by ``duration_scale`` (at least 1)."""
        return max(1, int(round(seconds * self.duration_scale / self.physics.timestep)))

    def shake_trajectory(self) -> np.ndarray:
        """(n, 3) float64, metres, palm frame: the mocap offset at the end of each shake step."""
        s = self.shake
        cycles = int(round(s.cycles * self.duration_scale))
        n_axis = int(round(cycles / s.frequency_hz / self.physics.timestep))
        if n_axis == 0 or s.amplitude_m == 0:
            return np.zeros((0, 3))
        u = 2 * np.pi * s.frequency_hz * self.physics.timestep * np.arange(1, n_axis + 1)
        d = s.amplitude_m / 1.299038 * (np.sin(u) - 0.5 * np.sin(2 * u))
        out = np.zeros((3 * n_axis, 3))
        for axis in range(3):
            out[axis * n_axis:(axis + 1) * n_axis, axis] = d
        return out

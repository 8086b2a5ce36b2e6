"""Settling a cluttered scene in MuJoCo: drop objects onto the table until every one is at rest.

Objects are free bodies of their convex parts on a static box table (``graspforge.sim.builder``).
They start from collision-free random poses above a square drop area and fall together; every
``check_interval_s`` the simulation checks each object's speed. Objects are removed (parked far
away, out of every contact) and counted by reason:

- ``fell_off_table``: the centre of mass dropped ``off_table_margin_m`` below the table top;
- ``left_workspace``: at rest, but the centre of mass lies outside the central square of side
  ``workspace_m`` (what the render stage crops to);
- ``not_at_rest``: still moving when a pass hits ``max_time_s``.

After a removal the remaining objects settle again (a new pass, at most ``passes``); objects still
moving at the end of the last pass are removed without a further pass. Docs: docs/scenes.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from graspforge.sim.builder import ModelBuilder
from graspforge.sim.model import SimObject
from graspforge.sim.protocol import Contact, Physics

REMOVAL_REASONS = ("fell_off_table", "left_workspace", "not_at_rest")


@dataclass
class Table:
    """The static table: a box whose top surface is the world's z = 0, centred on the z axis."""

    size_m: tuple[float, float, float] = field(
        default=(1.2, 1.2, 0.05), metadata={"help": "Full x, y, z extents of the table box (m); its top is z = 0."})
    friction: float = field(default=0.8, metadata={"help": "Sliding friction of the table top."})

    def __post_init__(self) -> None:
        if min(self.size_m) <= 0 or self.friction <= 0:
            raise ValueError(f"table: size_m and friction must be > 0, got {self.size_m}, {self.friction}")


@dataclass
class Drop:
    """Where and how objects start: collision-free random poses above a square on the table."""

    area_m: float = field(default=0.45, metadata={
        "help": "Side of the square drop area centred on the table (m); the paper's real setup is 45 cm x 45 cm."})
    clearance_m: float = field(default=0.01, metadata={
        "help": "Gap between an object's bounding sphere and the table top at its lowest start (m)."})
    extra_height_m: float = field(default=0.10, metadata={
        "help": "A uniform random extra start height in [0, this] (m)."})
    lift_step_m: float = field(default=0.01, metadata={
        "help": "A start pose overlapping an object already placed is redrawn this much higher (m)."})
    max_tries: int = field(default=200, metadata={"help": "Redraws per object before giving up (a bug if hit)."})

    def __post_init__(self) -> None:
        if self.area_m <= 0 or self.clearance_m < 0 or self.extra_height_m < 0 or self.lift_step_m <= 0:
            raise ValueError("drop: area_m and lift_step_m must be > 0, clearance_m and extra_height_m >= 0")
        if self.max_tries < 1:
            raise ValueError(f"drop.max_tries must be >= 1, got {self.max_tries}")


def _settle_physics() -> Physics:
    return Physics(flags={"multiccd": "enable"})


def _settle_contact() -> Contact:
    return Contact(condim=6, rolling_friction=0.002)


@dataclass
class Settle:
    """Physics, rest thresholds and time caps of settling (seconds of simulated time)."""

    physics: Physics = field(default_factory=_settle_physics, metadata={
        "help": "MuJoCo options; multiccd gives flat faces several contact points, so boxes do not rock forever."})
    contact: Contact = field(default_factory=_settle_contact, metadata={
        "help": "Contact settings; condim 6 with 2 mm rolling friction stops round objects rolling away."})
    check_interval_s: float = field(default=0.05, metadata={"help": "Time between rest / removal checks (s)."})
    rest_speed_m_s: float = field(default=0.005, metadata={"help": "At rest: centre-of-mass speed below this (m/s)."})
    rest_angular_speed_rad_s: float = field(default=0.05, metadata={
        "help": "At rest: angular speed below this (rad/s)."})
    rest_hold_s: float = field(default=0.2, metadata={"help": "Every object must stay at rest this long (s)."})
    max_time_s: float = field(default=6.0, metadata={"help": "Time cap of one settling pass (s)."})
    passes: int = field(default=3, metadata={"help": "Settling passes at most (a removal starts a new one)."})
    workspace_m: float = field(default=1.0, metadata={
        "help": "Objects at rest whose centre of mass is outside the central square of this side are removed (m)."})
    off_table_margin_m: float = field(default=0.02, metadata={
        "help": "An object whose centre of mass is this far below the table top fell off (m)."})

    def __post_init__(self) -> None:
        if min(self.check_interval_s, self.rest_speed_m_s, self.rest_angular_speed_rad_s, self.max_time_s,
               self.workspace_m) <= 0 or self.rest_hold_s < 0:
            raise ValueError("settle: intervals, thresholds, max_time_s and workspace_m must be > 0")
        if self.passes < 1:
            raise ValueError(f"settle.passes must be >= 1, got {self.passes}")


@dataclass
class SettleResult:
    """How a scene settled.

    ``poses`` (n, 7) float64: final centre-of-mass position m and orientation (w, x, y, z) of each
    object in the world frame (meaningless for removed ones); ``kept`` (n,) bool; ``reasons``: ""
    for kept objects, else one of ``REMOVAL_REASONS``; ``time_s`` simulated time, ``steps``
    ``mj_step`` calls, ``passes`` settling passes run; ``settled``: the last pass ended with every
    kept object at rest and none removed (False: the last removals were not settled again);
    ``max_penetration_m``: deepest contact between the kept objects and the table (convex
    parts, MuJoCo's contact distance).
    """

    poses: np.ndarray
    kept: np.ndarray
    reasons: list[str]
    time_s: float
    steps: int
    passes: int
    settled: bool
    max_penetration_m: float

    def removed(self) -> dict[str, int]:
        """Removed objects per reason (every reason listed)."""
        return {r: sum(1 for x in self.reasons if x == r) for r in REMOVAL_REASONS}


def _park(i: int) -> np.ndarray:
    """A far-away pose for object ``i``: apart from everything, so it is in no contact."""
    return np.array([100.0 + 2.0 * i, 100.0, 100.0, 1.0, 0.0, 0.0, 0.0])


class SceneSimulator:
    """A table and ``objects`` as free bodies, in one MuJoCo model (``object{i}``, in order)."""

    def __init__(self, objects: Sequence[SimObject], table: Table, settle: Settle, *, name: str = "scene") -> None:
        self.settle_params = settle
        builder = ModelBuilder(name=name, physics=settle.physics, contact=settle.contact)
        builder.add_table(size=table.size_m, top_z=0.0, friction=table.friction)
        for i, obj in enumerate(objects):
            builder.add_object(obj, name=f"object{i}", pos=_park(i)[:3])
        self.model = builder.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.bodies = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"object{i}")
                                for i in range(len(objects))], dtype=int)
        joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"object{i}_root") for i in range(len(objects))]
        self.qpos_adr = np.array([m.jnt_qposadr[j] for j in joints], dtype=int)
        self.dof_adr = np.array([m.jnt_dofadr[j] for j in joints], dtype=int)
        #: Bounding-sphere radius of each object about its centre of mass (m).
        self.radii = np.array([max(float(np.linalg.norm(p, axis=1).max()) for p in obj.parts) for obj in objects])

    @property
    def n(self) -> int:
        return len(self.bodies)

    def _set_poses(self, poses: np.ndarray) -> None:
        for i, adr in enumerate(self.qpos_adr):
            self.data.qpos[adr:adr + 7] = poses[i]
            self.data.qvel[self.dof_adr[i]:self.dof_adr[i] + 6] = 0.0

    def _poses(self) -> np.ndarray:
        return np.stack([self.data.qpos[a:a + 7] for a in self.qpos_adr]).copy()

    def _overlaps(self, i: int) -> bool:
        """Whether object ``i`` touches or overlaps another at the current poses (geoms have no
        contact margin, so MuJoCo reports exactly the touching and penetrating pairs)."""
        mujoco.mj_fwdPosition(self.model, self.data)
        body = self.model.geom_bodyid
        return any(self.bodies[i] in (body[c.geom[0]], body[c.geom[1]]) for c in self.data.contact[:self.data.ncon])

    def drop_poses(self, rng: np.random.Generator, drop: Drop) -> np.ndarray:
        """Collision-free random start poses (n, 7), placed one object at a time in order.

        Each object's centre starts uniformly in the drop square, with a uniformly random
        orientation, its bounding sphere ``clearance_m`` plus up to ``extra_height_m`` above the
        table; a pose whose convex parts touch or overlap an object already placed is redrawn
        ``lift_step_m`` higher.
        """
        poses = np.stack([_park(i) for i in range(self.n)])
        half = drop.area_m / 2
        for i in range(self.n):
            base = self.radii[i] + drop.clearance_m + rng.uniform(0.0, drop.extra_height_m)
            for attempt in range(drop.max_tries):
                xy = rng.uniform(-half, half, size=2)
                quat = Rotation.random(random_state=rng).as_quat(canonical=True, scalar_first=True)
                poses[i] = [xy[0], xy[1], base + attempt * drop.lift_step_m, *quat]
                self._set_poses(poses)
                if not self._overlaps(i):
                    break
            else:
                raise RuntimeError(f"no collision-free start pose for object {i} in {drop.max_tries} tries")
        return poses

    def settle(self, start: np.ndarray) -> SettleResult:
        """Simulate from ``start`` (n, 7) poses at rest until every object is at rest (module docstring)."""
        p = self.settle_params
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self._set_poses(np.asarray(start, dtype=float))
        steps_per_check = max(1, round(p.check_interval_s / m.opt.timestep))
        hold_checks = max(1, int(np.ceil(p.rest_hold_s / p.check_interval_s - 1e-9)))
        active = np.ones(self.n, dtype=bool)
        reasons = [""] * self.n
        steps, passes, settled = 0, 0, False
        half = p.workspace_m / 2
        while passes < p.passes and not settled:
            passes += 1
            start_time, rest_checks, moving = d.time, 0, active.copy()
            while d.time - start_time < p.max_time_s - 1e-9 and rest_checks < hold_checks:
                mujoco.mj_step(m, d, nstep=steps_per_check)
                steps += steps_per_check
                self._park_removed(active)
                for i in np.flatnonzero(active & (self._poses()[:, 2] < -p.off_table_margin_m)):
                    active[i], reasons[i] = False, "fell_off_table"
                moving = active & self._moving()
                rest_checks = 0 if moving.any() else rest_checks + 1
            poses = self._poses()
            outside = active & ~moving & ((np.abs(poses[:, 0]) > half) | (np.abs(poses[:, 1]) > half))
            for i in np.flatnonzero(outside):
                active[i], reasons[i] = False, "left_workspace"
            for i in np.flatnonzero(moving):
                active[i], reasons[i] = False, "not_at_rest"
            settled = not (outside.any() or moving.any())
            self._park_removed(active)
        mujoco.mj_forward(m, d)
        return SettleResult(poses=self._poses(), kept=active, reasons=reasons, time_s=float(d.time), steps=steps,
                            passes=passes, settled=settled, max_penetration_m=self._max_penetration(active))

    def _moving(self) -> np.ndarray:
        """(n,) bool: objects faster than the rest thresholds."""
        p = self.settle_params
        v = np.stack([self.data.qvel[a:a + 6] for a in self.dof_adr])
        return (np.linalg.norm(v[:, :3], axis=1) >= p.rest_speed_m_s) | \
            (np.linalg.norm(v[:, 3:], axis=1) >= p.rest_angular_speed_rad_s)

    def _park_removed(self, active: np.ndarray) -> None:
        for i in np.flatnonzero(~active):
            a, v = self.qpos_adr[i], self.dof_adr[i]
            self.data.qpos[a:a + 7] = _park(i)
            self.data.qvel[v:v + 6] = 0.0

    def _max_penetration(self, active: np.ndarray) -> float:
        """Deepest contact among kept objects and the table (m, >= 0)."""
        mujoco.mj_fwdPosition(self.model, self.data)
        kept = set(self.bodies[active].tolist())
        body = self.model.geom_bodyid
        depth = 0.0
        for c in self.data.contact[:self.data.ncon]:
            if body[c.geom[0]] in kept or body[c.geom[1]] in kept:
                depth = max(depth, -float(c.dist))
        return depth

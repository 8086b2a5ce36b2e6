"""Newton's iterations and the no-slip's in one step of the grasp protocol (not a test).

MuJoCo's ``solver_niter`` counts the main solver's iterations and, where the no-slip post-solver is
on, the no-slip's too. This script tells them apart on a medium wrap of a 6 cm cylinder (the test
suite's grasp): before each step with the no-slip on it runs ``mj_forward`` on a copy of the data with
the no-slip off, from the same warm start, and counts Newton's iterations there; then it takes the
real step and reads ``solver_niter``. The difference is the no-slip's (at most
``noslip_iterations``). Printed per protocol phase (``GraspSimulator.phase``)::

    python bench/solver_iterations.py [--radius 0.03]
"""

from __future__ import annotations

import argparse
import copy
from collections import defaultdict

import mujoco
import numpy as np
import trimesh

from graspforge.hand import load_hand
from graspforge.hand.kinematics import matrix_to_quat
from graspforge.sim import GraspSimulator, Protocol, SimObject


def medium_wrap(hand, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The test suite's wrist pose: the cylinder's axis across the palm, at mid-height."""
    r_wrap = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]).T
    centre_in_palm = np.array([hand.palm_face_offset + radius + 0.005, 0.0, 0.105])
    return -r_wrap @ centre_in_palm, matrix_to_quat(r_wrap)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--radius", type=float, default=0.03, help="cylinder radius (m), 15 cm tall")
    args = ap.parse_args()
    hand = load_hand()
    mesh = trimesh.creation.cylinder(radius=args.radius, height=0.15, sections=32)
    sim = GraspSimulator(hand, SimObject.from_mesh("cylinder", mesh, density=500.0, friction=1.0), Protocol())
    per_phase: dict[str, list[tuple[int, int]]] = defaultdict(list)
    step = mujoco.mj_step

    def counted(model: mujoco.MjModel, data: mujoco.MjData, nstep: int = 1) -> None:
        noslip = model.opt.noslip_iterations
        if noslip == 0:
            return step(model, data, nstep=nstep)
        for _ in range(nstep):
            probe = copy.copy(data)
            model.opt.noslip_iterations = 0
            mujoco.mj_forward(model, probe)
            model.opt.noslip_iterations = noslip
            step(model, data)
            per_phase[sim.phase].append((int(probe.solver_niter[0]), int(data.solver_niter[0])))

    mujoco.mj_step = counted
    try:
        result = sim.simulate("medium_wrap", *medium_wrap(hand, args.radius))
    finally:
        mujoco.mj_step = step
    print(f"medium wrap of a {2 * args.radius * 100:.0f} cm cylinder: success {result.success}, {result.steps} steps; "
          f"noslip_iterations {sim.protocol.noslip_iterations}")
    print("phase      steps  Newton alone  solver_niter (Newton + no-slip)  no-slip")
    for phase, counts in per_phase.items():
        newton, total = np.array(counts, dtype=float).T
        print(f"{phase:9s} {len(newton):6d}  {newton.mean():12.2f}  {total.mean():31.2f}  "
              f"{(total - newton).mean():7.2f}")


if __name__ == "__main__":
    main()

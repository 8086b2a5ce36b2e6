"""What a step of a held grasp costs with the palm welded to the mocap body and with it rigid on it (not a test).

``protocol.wrist`` (simulate code_version 11) makes the palm the mocap body's child, without a joint: 6 fewer
dofs and no weld rows. This script draws ``--n`` successes of a ``bench/generalise.py --dump`` table, runs each
under ``wrist: weld`` and ``wrist: rigid``, keeps the state the shake starts from (the object settled, gravity
on) and times ``--steps`` steps from it, best of 3, in each model. Printed per grasp and as medians: µs per
step, the rigid/weld ratio, dofs, constraint rows, and how far apart the two objects end (mm)::

    python bench/generalise.py --objects can_000,mug_001,box_000 --recheck 0 --workspace WS --dump DIR
    python bench/wrist.py --dump DIR/objects.parquet --workspace WS
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
import pyarrow.parquet as pq
from generalise import draw, set_rng  # bench/generalise.py

from graspforge.artifacts.objects import ObjectsReader
from graspforge.executors import LocalExecutor
from graspforge.hand import load_hand
from graspforge.runner import run_stage
from graspforge.sim import GraspSimulator, SimObject
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.simulate import SimulateConfig
from graspforge.store import Workspace


class ShakeStart(GraspSimulator):
    """A ``GraspSimulator`` that keeps a copy of ``data`` as the shake starts (its first motion reference)."""

    start: mujoco.MjData | None = None

    def _relative(self):
        if self.phase == "shake" and self.start is None:
            self.start = copy.copy(self.data)
        return super()._relative()


def step_cost(sim: ShakeStart, steps: int) -> tuple[float, int, np.ndarray]:
    """(µs per step, constraint rows at the start, object position after ``steps``) from ``sim.start``."""
    m, best = sim.model, np.inf
    for _ in range(3):
        d = copy.copy(sim.start)
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, nstep=steps)
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / steps, sim.start.nefc, d.xpos[sim.gm.object_body].copy()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dump", type=Path, required=True, help="a grasps table of bench/generalise.py --dump")
    ap.add_argument("--n", type=int, default=20, help="successes drawn")
    ap.add_argument("--steps", type=int, default=200, help="steps timed from each shake start")
    ap.add_argument("--workspace", type=Path, help="reuse this workspace (the objects artifact is cached)")
    args = ap.parse_args()
    table = pq.read_table(args.dump).to_pydict()
    hand, protocol = load_hand(), SimulateConfig().protocol
    protocols = {w: dataclasses.replace(protocol, wrist=w) for w in ("weld", "rigid")}
    rows = draw(np.array(table["success"]), args.n, set_rng(args.dump.stem))
    out: dict[str, list[float]] = {"weld": [], "rigid": []}
    with tempfile.TemporaryDirectory() as tmp:
        ws = Workspace(args.workspace or Path(tmp) / "ws")
        library = ObjectsReader(run_stage(ObjectsStage(), ObjectsConfig(), ws, executor=LocalExecutor(2)).artifact)
        for i in rows:
            obj = SimObject.from_record(library.object(table["object_id"][i]))
            sims = {}
            for wrist, p in protocols.items():
                sims[wrist] = ShakeStart(hand, obj, p)
                sims[wrist].simulate(table["grasp_type"][i], np.array(table["wrist_pos"][i]),
                                     np.array(table["wrist_quat"][i]))
            if any(s.start is None for s in sims.values()):  # did not reach the shake under one of them
                continue
            costs = {w: step_cost(s, args.steps) for w, s in sims.items()}
            (weld_us, weld_rows, weld_at), (rigid_us, rigid_rows, rigid_at) = costs["weld"], costs["rigid"]
            out["weld"].append(weld_us)
            out["rigid"].append(rigid_us)
            print(f"{table['object_id'][i]:10s} {table['grasp_type'][i]:18s} weld {weld_us:6.0f} us "
                  f"(nv {sims['weld'].model.nv}, nefc {weld_rows}), rigid {rigid_us:6.0f} us "
                  f"(nv {sims['rigid'].model.nv}, nefc {rigid_rows}): {rigid_us / weld_us:.2f} x; "
                  f"objects {1000 * np.linalg.norm(weld_at - rigid_at):.2f} mm apart after {args.steps} steps")
    weld, rigid = np.array(out["weld"]), np.array(out["rigid"])
    if not len(weld):
        raise SystemExit("no drawn success reached the shake under both wrists")
    ratio = rigid / weld
    print(f"{len(weld)} held grasps: weld {np.median(weld):.0f} us/step, rigid {np.median(rigid):.0f} us/step "
          f"(median); rigid / weld {np.median(ratio):.2f} (range {ratio.min():.2f}-{ratio.max():.2f})")


if __name__ == "__main__":
    main()

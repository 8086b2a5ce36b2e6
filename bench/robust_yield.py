"""Run a bench script and count what its simulate stage bought: robust grasps per core-second (not a test).

    python bench/robust_yield.py SCRIPT [ARGS ...]

Runs ``SCRIPT`` (a bench of the tree on ``PYTHONPATH``, e.g. that tree's ``bench/generalise.py``) in this
process, with ``SimulateStage.run_unit`` timed in process CPU and the ``GraspSimulator.simulate`` results
inside it counted, and prints after the script's own output::

    robust grasps per core-second: X (R robust of C simulated candidates, S s process CPU in run_unit)

Only the stage's own calls count (a bench's re-checks outside ``run_unit`` do not). The two names it hooks
are in every commit since the simulate stage began, so ``bench/against_reference.py`` measures a reference
commit and the working tree with this one script, each running its own tree's bench.
"""

from __future__ import annotations

import runpy
import sys
import time

from graspforge.sim import GraspSimulator
from graspforge.stages.simulate import SimulateStage


def main() -> None:
    if len(sys.argv) < 2:
        sys.exit(__doc__.split("\n\n")[1].strip())
    counts = {"robust": 0, "simulated": 0, "cpu": 0.0, "inside": False}
    run_unit, simulate = SimulateStage.run_unit, GraspSimulator.simulate

    def timed_run_unit(self, *args, **kwargs):
        counts["inside"], start = True, time.process_time()
        try:
            return run_unit(self, *args, **kwargs)
        finally:
            counts["cpu"] += time.process_time() - start
            counts["inside"] = False

    def counted_simulate(self, *args, **kwargs):
        result = simulate(self, *args, **kwargs)
        if counts["inside"]:
            counts["simulated"] += 1
            counts["robust"] += result.robust is True
        return result

    SimulateStage.run_unit, GraspSimulator.simulate = timed_run_unit, counted_simulate
    script, sys.argv = sys.argv[1], sys.argv[1:]
    runpy.run_path(script, run_name="__main__")
    print(f"robust grasps per core-second: {counts['robust'] / max(counts['cpu'], 1e-9):.3f} ({counts['robust']} "
          f"robust of {counts['simulated']} simulated candidates, {counts['cpu']:,.1f} s process CPU in run_unit)")


if __name__ == "__main__":
    main()

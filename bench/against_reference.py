"""The simulate stage's robust grasps per core-second beside a reference commit's, measured by one bench (not a test).

What a dataset maker pays for is a robust grasp, not a simulated candidate, so the figure is the robust
grasps a run found per second of its process CPU (its candidates/s/core is printed beside it). This script
checks the reference commit out into a temporary git worktree and runs the bench twice per round: the
working tree's and the reference's, each its own tree's bench script with its own package, under one counter
(``bench/robust_yield.py``: the robust results and the process CPU of the stage's ``run_unit``), so both
codes are measured alike on their benches' objects and grid (the same for d202056 and this tree). This
machine's speed moves by up to ±25 % within minutes (BENCHMARKS.md, top), so the two run at the same time:
while the current run goes, the reference runs again and again on the other core, and its rate is the
length-weighted mean of its runs that finished inside the current one (the run still going at the end is
stopped; when none finished, the first is waited for). ``--alone`` runs them one at a time instead: the
reference, the current code, the reference again. Printed per round, and then once for all rounds::

    robust grasps per core-second: current X, reference Y, ratio R

    python bench/against_reference.py [--reference d202056] [--bench five|tuning|report|simulate]
                                      [--rounds 1] [--alone]

``--bench five`` is the issue's grid on five tuning objects (``bench/generalise.py --objects
can_000,mug_001,pan_000,box_000,pen_000 --recheck 0``); ``tuning`` and ``report`` the same grid on the
tuning and the untuned object sets (``bench/generalise.py --sets tuning|report --recheck 0``);
``simulate`` the paper's grid (``bench/simulate.py --points 32 --per-object 600 --recheck 0``). The
reference must have that bench and still run under this interpreter (d202056 does).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
COMMANDS = {
    "five": ["bench/generalise.py", "--objects", "can_000,mug_001,pan_000,box_000,pen_000", "--recheck", "0"],
    "tuning": ["bench/generalise.py", "--sets", "tuning", "--recheck", "0"],
    "report": ["bench/generalise.py", "--sets", "report", "--recheck", "0"],
    "simulate": ["bench/simulate.py", "--points", "32", "--per-object", "600", "--recheck", "0"],
}
CANDIDATES = re.compile(r"([\d.,]+) candidates/s/core")
ROBUST = re.compile(r"robust grasps per core-second\s*:\s*([\d.]+)")


def start(command: list[str], root: Path) -> subprocess.Popen:
    """The bench ``command`` of the tree ``root`` run there with its package first on the path, under the
    working tree's ``bench/robust_yield.py`` (the one counter of both runs); its output goes to a temporary
    file (``process.log``), so a long run never blocks on a full pipe."""
    env = dict(os.environ, PYTHONPATH=str(root))
    log = tempfile.TemporaryFile("w+")
    process = subprocess.Popen([sys.executable, str(REPO / "bench" / "robust_yield.py"), *command], cwd=root, env=env,
                               stdout=log, stderr=subprocess.STDOUT, text=True)
    process.log = log
    return process


def rates(process: subprocess.Popen, name: str) -> tuple[float, float]:
    """(robust grasps per core-second, candidates/s/core) that a finished bench ``process`` printed (its
    output's last line on failure)."""
    process.wait()
    process.log.seek(0)
    out = process.log.read()
    process.log.close()
    robust, candidates = ROBUST.findall(out), CANDIDATES.findall(out)
    if process.returncode != 0 or not robust or not candidates:
        last = (out.strip().splitlines() or [""])[-1]
        sys.exit(f"{name} bench failed (exit {process.returncode}): {last}")
    return float(robust[-1]), float(candidates[-1].replace(",", ""))


def side_by_side(command: list[str], tree: Path) -> tuple[np.ndarray, np.ndarray, int]:
    """The current ``command`` run once with the reference's run again and again beside it: (current rates,
    the reference runs' length-weighted mean rates, their count); rates as ``rates`` returns them."""
    current = start(command, REPO)
    finished: list[tuple[tuple[float, float], float]] = []  # (rates, seconds) of each reference run that ended
    while True:
        began = time.perf_counter()
        reference = start(command, tree)
        while reference.poll() is None and (current.poll() is None or not finished):
            time.sleep(0.5)
        if reference.poll() is None:  # the current run is over: this reference run would run alone
            reference.kill()
            reference.wait()
            reference.log.close()
            break
        finished.append((rates(reference, "reference"), time.perf_counter() - began))
        if current.poll() is not None:
            break
    values = np.array([r for r, _ in finished])
    seconds = np.array([s for _, s in finished])
    return np.array(rates(current, "current")), seconds @ values / seconds.sum(), len(finished)


def sandwiched(command: list[str], tree: Path) -> tuple[np.ndarray, np.ndarray, int]:
    """The reference, the current ``command`` and the reference again, each alone on the machine: (current
    rates, the mean of the two reference runs' rates, 2)."""
    before = np.array(rates(start(command, tree), "reference"))
    now = np.array(rates(start(command, REPO), "current"))
    after = np.array(rates(start(command, tree), "reference"))
    return now, (before + after) / 2, 2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reference", default="d202056", help="the reference commit (any commit of this repository)")
    ap.add_argument("--bench", choices=list(COMMANDS), default="five",
                    help="the bench both codes run: the issue's grid on five tuning objects, on the tuning or the "
                    "untuned (report) set, or the paper's grid (simulate)")
    ap.add_argument("--rounds", type=int, default=1, help="pairs run one after the other")
    ap.add_argument("--alone", action="store_true",
                    help="run each alone, the reference before and after the current code, instead of side by side")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "reference"
        added = subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), args.reference],
                               capture_output=True, text=True)
        if added.returncode != 0:
            last = (added.stderr.strip().splitlines() or [""])[-1]
            sys.exit(f"cannot check out {args.reference} (a shallow clone?): {last}")
        try:
            now_all, then_all = [], []
            for round_ in range(1, args.rounds + 1):
                pair = sandwiched if args.alone else side_by_side
                now, then, runs = pair(COMMANDS[args.bench], tree)
                now_all.append(now)
                then_all.append(then)
                how = "alone, before and after" if args.alone else "at the same time"
                print(f"round {round_} ({runs} reference runs, {how}): robust grasps per core-second current "
                      f"{now[0]:.3f}, reference {then[0]:.3f} ({now[0] / then[0]:.3f} x); candidates/s/core "
                      f"{now[1]:.1f} against {then[1]:.1f} ({now[1] / then[1]:.3f} x)", flush=True)
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)], capture_output=True)
    now, then = np.mean(now_all, axis=0), np.mean(then_all, axis=0)
    print(f"{args.bench}, reference {args.reference}, {args.rounds} round(s)")
    print(f"robust grasps per core-second: current {now[0]:.3f}, reference {then[0]:.3f}, ratio {now[0] / then[0]:.3f}")


if __name__ == "__main__":
    main()

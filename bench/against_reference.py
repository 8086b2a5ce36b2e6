"""The simulate stage's candidates/s/core beside the code the throughput bar was set on, at the same time (not a test).

This machine's speed moves by up to ±25 % within minutes (BENCHMARKS.md, top), so a throughput is
comparable only with one measured at the same time. This script checks a reference commit out into a
temporary git worktree (default 4242828: simulate code_version 1, 98.0 candidates/s/core on 2026-12-12, the
figure issue 9's "still ≥ 60" was written against). While the current code's benchmark runs on one core, that
commit's ``bench/simulate.py`` runs on the other, again and again, so the two share the machine from the
current run's start to its end: the reference rate of a round is the mean of the reference runs that
finished inside it, weighted by their length (the run still going at the end is stopped and left out;
when none finished, the first one is waited for). Printed, ``--rounds`` times: both rates, their ratio,
and the current rate at the reference's recorded speed (ratio × ``--reference-rate``)::

    python bench/against_reference.py [--bench five|tuning|report|simulate] [--rounds 2] [--alone]

``--alone`` runs them one at a time instead, the reference before and after the current run, as the
reference's own figure was measured. Two runs side by side on this machine's two virtual cores slow each
other: the five objects read 48.5 beside the reference and 66.0 alone minutes later (CHANGELOG.md,
simulate 10).

``--bench five`` is the issue's grid on five tuning objects (``bench/generalise.py --objects
can_000,mug_001,pan_000,box_000,pen_000 --recheck 0``); ``tuning`` and ``report`` the issue's grid on the
tuning and the untuned object sets (``bench/generalise.py --sets tuning|report --recheck 0``), the sets its
"Done when" names; ``simulate`` the paper's grid (``bench/simulate.py --points 32 --per-object 600
--recheck 0``, the reference's own command). The reference runs in this interpreter, so the venv must
still run it (it does for 4242828).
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
REFERENCE_COMMAND = ["bench/simulate.py", "--points", "32", "--per-object", "600", "--recheck", "0"]
CURRENT_COMMANDS = {
    "five": ["bench/generalise.py", "--objects", "can_000,mug_001,pan_000,box_000,pen_000", "--recheck", "0"],
    "tuning": ["bench/generalise.py", "--sets", "tuning", "--recheck", "0"],
    "report": ["bench/generalise.py", "--sets", "report", "--recheck", "0"],
    "simulate": REFERENCE_COMMAND,
}
THROUGHPUT = re.compile(r"throughput\s*:\s*([\d.]+) candidates/s/core")


def start(command: list[str], root: Path) -> subprocess.Popen:
    """``command`` (a bench script and its arguments) run from ``root`` with that tree's package first; its
    output goes to a temporary file (``process.log``), so a long run never blocks on a full pipe."""
    env = dict(os.environ, PYTHONPATH=str(root))
    log = tempfile.TemporaryFile("w+")
    process = subprocess.Popen([sys.executable, *command], cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT,
                               text=True)
    process.log = log
    return process


def throughput(process: subprocess.Popen, name: str) -> float:
    """The candidates/s/core a finished bench ``process`` printed (its output's last line on failure)."""
    process.wait()
    process.log.seek(0)
    out = process.log.read()
    process.log.close()
    found = THROUGHPUT.findall(out)
    if process.returncode != 0 or not found:
        last = (out.strip().splitlines() or [""])[-1]
        sys.exit(f"{name} bench failed (exit {process.returncode}): {last}")
    return float(found[-1])


def side_by_side(command: list[str], tree: Path) -> tuple[float, float, int]:
    """The current ``command`` run once with the reference's ``REFERENCE_COMMAND`` (from ``tree``) run
    again and again beside it: (current rate, the reference runs' length-weighted mean rate, their count)."""
    current = start(command, REPO)
    finished: list[tuple[float, float]] = []  # (rate, seconds) of each reference run that ended in time
    while True:
        began = time.perf_counter()
        reference = start(REFERENCE_COMMAND, tree)
        while reference.poll() is None and (current.poll() is None or not finished):
            time.sleep(0.5)
        if reference.poll() is None:  # the current run is over: this reference run would run alone
            reference.kill()
            reference.wait()
            reference.log.close()
            break
        finished.append((throughput(reference, "reference"), time.perf_counter() - began))
        if current.poll() is not None:
            break
    rates, seconds = np.array(finished).T
    return throughput(current, "current"), float(rates @ seconds / seconds.sum()), len(finished)


def sandwiched(command: list[str], tree: Path) -> tuple[float, float, int]:
    """The reference, the current ``command`` and the reference again, each alone on the machine: (current
    rate, the mean of the two reference rates, 2)."""
    before = throughput(start(REFERENCE_COMMAND, tree), "reference")
    now = throughput(start(command, REPO), "current")
    after = throughput(start(REFERENCE_COMMAND, tree), "reference")
    return now, (before + after) / 2, 2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bench", choices=list(CURRENT_COMMANDS), default="five",
                    help="the current code's benchmark: the issue's grid on five tuning objects, the tuning or the "
                    "untuned (report) set, or the paper's grid (simulate)")
    ap.add_argument("--rounds", type=int, default=2, help="pairs run one after the other")
    ap.add_argument("--alone", action="store_true",
                    help="run each bench alone, the reference before and after the current one (as the reference's "
                    "own figure was measured), instead of side by side")
    ap.add_argument("--commit", default="4242828", help="the reference commit")
    ap.add_argument("--reference-rate", type=float, default=98.0,
                    help="the reference's candidates/s/core where the bar was set (4242828: 98.0)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "reference"
        added = subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), args.commit],
                               capture_output=True, text=True)
        if added.returncode != 0:
            last = (added.stderr.strip().splitlines() or [""])[-1]
            sys.exit(f"cannot check out {args.commit} (a shallow clone?): {last}")
        try:
            ratios = []
            for round_ in range(1, args.rounds + 1):
                pair = sandwiched if args.alone else side_by_side
                now, then, runs = pair(CURRENT_COMMANDS[args.bench], tree)
                ratios.append(now / then)
                how = "alone, before and after" if args.alone else "at the same time"
                print(f"round {round_}: current {now:.1f}, reference {args.commit} {then:.1f} candidates/s/core "
                      f"({runs} runs, {how}): {ratios[-1]:.3f} x", flush=True)
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)], capture_output=True)
    low, high = min(ratios), max(ratios)
    print(f"{args.bench}: {low:.3f}-{high:.3f} x the reference, i.e. {low * args.reference_rate:.1f}-"
          f"{high * args.reference_rate:.1f} candidates/s/core at its {args.reference_rate} (bar: 60)")


if __name__ == "__main__":
    main()

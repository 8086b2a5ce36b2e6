"""The simulate stage's candidates/s/core beside the code the throughput bar was set on, at the same time (not a test).

This machine's speed moves by up to ±25 % within minutes (BENCHMARKS.md, "Session 13"), so a throughput is
comparable only with one measured at the same time. This script checks a reference commit out into a
temporary git worktree (default 4242828: simulate code_version 1, 98.0 candidates/s/core on 2026-12-12, the
figure issue 9's "still ≥ 60" was written against). It runs that commit's ``bench/simulate.py`` on one core
while the current code's benchmark runs on the other, ``--rounds`` times. Printed: each pair, their ratio,
and the current rate at the reference's recorded speed (ratio × ``--reference-rate``)::

    python bench/against_reference.py [--bench generalise|simulate] [--rounds 2]

``--bench generalise`` is the issue's grid on five tuning objects (``bench/generalise.py --objects
can_000,mug_001,pan_000,box_000,pen_000 --recheck 0``); ``simulate`` the paper's grid (``bench/simulate.py
--points 32 --per-object 600 --recheck 0``, the reference's own command). The reference runs in this
interpreter, so the venv must still run it (it does for 4242828). The five-object run is the shorter: the
reference's last 10-20 % runs alone, which reads the ratio slightly low.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
REFERENCE_COMMAND = ["bench/simulate.py", "--points", "32", "--per-object", "600", "--recheck", "0"]
CURRENT_COMMANDS = {
    "generalise": ["bench/generalise.py", "--objects", "can_000,mug_001,pan_000,box_000,pen_000", "--recheck", "0"],
    "simulate": REFERENCE_COMMAND,
}
THROUGHPUT = re.compile(r"throughput\s*:\s*([\d.]+) candidates/s/core")


def start(command: list[str], root: Path) -> subprocess.Popen:
    """``command`` (a bench script and its arguments) run from ``root`` with that tree's package first."""
    env = dict(os.environ, PYTHONPATH=str(root))
    return subprocess.Popen([sys.executable, *command], cwd=root, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def throughput(process: subprocess.Popen, name: str) -> float:
    """The candidates/s/core a finished bench ``process`` printed (its output's tail on failure)."""
    out, _ = process.communicate()
    found = THROUGHPUT.findall(out)
    if process.returncode != 0 or not found:
        last = (out.strip().splitlines() or [""])[-1]
        sys.exit(f"{name} bench failed (exit {process.returncode}): {last}")
    return float(found[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bench", choices=sorted(CURRENT_COMMANDS), default="generalise",
                    help="the current code's benchmark: the issue's grid (generalise) or the paper's (simulate)")
    ap.add_argument("--rounds", type=int, default=2, help="pairs run one after the other")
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
                reference = start(REFERENCE_COMMAND, tree)
                current = start(CURRENT_COMMANDS[args.bench], REPO)
                now, then = throughput(current, "current"), throughput(reference, "reference")
                ratios.append(now / then)
                print(f"round {round_}: current {now:.1f}, reference {args.commit} {then:.1f} candidates/s/core "
                      f"at the same time: {ratios[-1]:.3f} x", flush=True)
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)], capture_output=True)
    low, high = min(ratios), max(ratios)
    print(f"{args.bench}: {low:.3f}-{high:.3f} x the reference, i.e. {low * args.reference_rate:.1f}-"
          f"{high * args.reference_rate:.1f} candidates/s/core at its {args.reference_rate} (bar: 60)")


if __name__ == "__main__":
    main()

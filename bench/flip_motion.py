"""Would a tighter motion bound catch the successes that flip when every phase is doubled?

``bench/generalise.py --dump DIR`` writes each set's grasps table; its label-stability check re-runs up
to ``--recheck`` successes drawn with the set's own seed. This script draws the same successes, re-runs
each at 1x and 2x (the robust re-test off: ``success`` only) and records, per phase, the largest motion
of the object relative to the palm that the success checks saw (``GraspSimulator.phase``): the release
and settle (since closure), the hold (since the settled pose) and the shake (per pulse set, the
thresholds' scale divided out). It prints the 2x flips by failure reason and, for bounds on the hold
and the shake tighter than the protocol's, what a success under that bound would read: the successes
kept at 1x, the flips among them at 2x, and the rows kept at 2x but not at 1x (failure -> success).

A bound that catches the flips keeps nearly all successes and lowers the flips; one that moves them to
its own threshold lowers nothing::

    python bench/generalise.py --sets tuning --recheck 0 --workspace WS --dump DIR
    python bench/flip_motion.py --dump DIR/tuning.parquet --workspace WS
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from collections import Counter
from functools import partial
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from generalise import draw, resimulate, seeded_manifest, set_rng  # bench/generalise.py

from graspforge.artifacts.objects import ObjectsReader
from graspforge.hand import HandSpec, load_hand
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.sim import GraspSimulator, Protocol, SimObject
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.simulate import SimulateConfig
from graspforge.store.workspace import Workspace

REPO = Path(__file__).resolve().parent.parent
#: (displacement mm, rotation deg) bounds on the hold's and the shake's motion, the protocol's first
BOUNDS = ((50, 15), (20, 10), (10, 10), (10, 7.5), (7.5, 7.5), (5, 5), (50, 7.5), (10, 15))
MEASURED = ("release", "hold", "shake")  # the settle's checks count as the release's: both since closure


class MotionRecorder(GraspSimulator):
    """A ``GraspSimulator`` that appends to ``log``, per ``simulate``, the largest (displacement m,
    rotation rad) its success checks measured in each phase of ``MEASURED`` (``motion_hook``, the shake's
    threshold scale divided out); the robust re-test's are left out."""

    def __init__(self, hand: HandSpec, obj: SimObject, protocol: Protocol, log: list[dict]) -> None:
        super().__init__(hand, obj, protocol)
        self.log = log
        self.motion_hook = self.record

    def simulate(self, *args, **kwargs):
        self.log.append({name: [0.0, 0.0] for name in MEASURED})
        return super().simulate(*args, **kwargs)

    def record(self, phase: str, disp: float, rot: float, scale: float) -> None:
        if phase != "robust":
            worst = self.log[-1]["release" if phase == "settle" else phase]
            worst[0], worst[1] = max(worst[0], disp / scale), max(worst[1], rot / scale)


def rerun(hand, library: ObjectsReader, protocol: Protocol, table: dict, rows: list[int]) -> dict[str, np.ndarray]:
    """``rows`` of the grasps table re-run under ``protocol``: success, robust, failure reason, and per
    phase of ``MEASURED`` the largest displacement (m) and rotation (deg) the checks saw."""
    log: list[dict] = []
    results = resimulate(hand, library, protocol, table, rows, simulator=partial(MotionRecorder, log=log))
    out = {"success": np.array([r.success for r in results]), "robust": np.array([r.robust for r in results]),
           "reason": np.array([r.failure_reason for r in results])}
    for name in MEASURED:
        out[f"{name}_m"] = np.array([motion[name][0] for motion in log])
        out[f"{name}_deg"] = np.degrees([motion[name][1] for motion in log])
    return out


def kept(run: dict[str, np.ndarray], disp_mm: float, rot_deg: float) -> np.ndarray:
    """Successes whose hold and shake stayed within ``disp_mm`` / ``rot_deg``."""
    ok = run["success"].copy()
    for name in ("hold", "shake"):
        ok &= (run[f"{name}_m"] < disp_mm / 1000) & (run[f"{name}_deg"] < rot_deg)
    return ok


def summary(x: np.ndarray) -> str:
    return f"{np.median(x):.1f} ({np.percentile(x, 75):.1f})" if len(x) else "-"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dump", type=Path, required=True, help="a grasps table of bench/generalise.py --dump")
    ap.add_argument("--name", help="the set's name, which seeds the draw (default: the dump's file stem)")
    ap.add_argument("--n", type=int, default=1000, help="successes re-run (generalise.py's --recheck)")
    ap.add_argument("--manifest", type=Path, default=REPO / "objects_manifest.yaml")
    ap.add_argument("--procedural-seed", type=int, help="the manifest's procedural objects drawn with this seed "
                    "(as bench/generalise.py --procedural-seed made the dump)")
    ap.add_argument("--workspace", type=Path, help="reuse this workspace (the objects artifact is cached)")
    ap.add_argument("--robust", action="store_true",
                    help="keep the robust re-test on, and print the robust -> not robust flips too")
    args = ap.parse_args()
    table = pq.read_table(args.dump).to_pydict()
    name = args.name or args.dump.stem
    with tempfile.TemporaryDirectory() as tmp:
        ws = Workspace(args.workspace or Path(tmp) / "ws")
        manifest = args.manifest if args.procedural_seed is None else seeded_manifest(
            args.manifest, args.procedural_seed, Path(tmp))
        objects = run_stage(ObjectsStage(), ObjectsConfig(manifest=manifest), ws, executor=LocalExecutor(2))
        library = ObjectsReader(objects.artifact)
        rows = draw(np.array(table["success"]), args.n, set_rng(name))  # bench/generalise.py's recheck draw
        protocol = SimulateConfig().protocol
        if not args.robust:
            protocol = dataclasses.replace(protocol, robust=dataclasses.replace(protocol.robust, enabled=False))
        hand = load_hand()
        x1 = rerun(hand, library, protocol, table, rows)
        x2 = rerun(hand, library, dataclasses.replace(protocol, duration_scale=2.0), table, rows)
    flips = x1["success"] & ~x2["success"]
    reasons = ", ".join(f"{k} {v}" for k, v in Counter(x2["reason"][flips]).most_common())
    print(f"{name}: {len(rows)} successes re-run; {x1['success'].sum()} succeed again at 1x, "
          f"{flips.sum()} of them fail at 2x ({reasons})")
    if args.robust:
        robust = x1["robust"]
        n_robust = max(int(robust.sum()), 1)
        lost, failed = robust & ~x2["robust"], robust & ~x2["success"]
        print(f"  robust at 1x: {robust.sum()}; not robust at 2x: {lost.sum()} ({100 * lost.sum() / n_robust:.2f} %), "
              f"{failed.sum()} of them failures at 2x ({100 * failed.sum() / n_robust:.2f} %)")
    held = x1["success"] & ~flips
    for phase in MEASURED:
        mm, deg = x1[f"{phase}_m"] * 1000, x1[f"{phase}_deg"]
        print(f"  {phase:8s} motion at 1x, median (75th percentile): held at 2x {summary(mm[held])} mm, "
              f"{summary(deg[held])} deg; flipped {summary(mm[flips])} mm, {summary(deg[flips])} deg")
    print("bound on the hold and the shake | kept at 1x | 2x flips among kept | kept at 2x only")
    for disp_mm, rot_deg in BOUNDS:
        k1, k2 = kept(x1, disp_mm, rot_deg), kept(x2, disp_mm, rot_deg)
        n = max(int(k1.sum()), 1)
        print(f"  {disp_mm:5.1f} mm, {rot_deg:4.1f} deg | {k1.sum():5d} ({100 * k1.sum() / len(rows):5.1f} %) | "
              f"{(k1 & ~k2).sum():3d} ({100 * (k1 & ~k2).sum() / n:4.2f} %) | {(~k1 & k2).sum():3d}")


if __name__ == "__main__":
    main()

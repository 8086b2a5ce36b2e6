"""Probe of rim grasps on round open objects (bowls, cups, pans; not a test): a fine candidate grid
at rim-top grasp points, and where on it the default protocol's successes lie.

Usage::

    python bench/rim.py bowl_007 [bowl_004 ...] [--points 3] [--depths 13] [--depth-step 0.005]
                        [--rotations 24] [--workers 2] [--workspace DIR]

It builds the default object library with the real ``objects`` stage, picks ``--points`` grasp
points (farthest-point sampled) among each object's surface samples on its rim top (within 2 mm of
the top, normal within 25.8 degrees of +z), builds their candidates with the sample stage's own
``sample_object`` (open-hand pruning included) and simulates every unpruned one with the default
``Protocol`` in ``--workers`` processes. Printed per object: candidates, simulated, failures by
reason, successes per grasp type, and each success's depth (metres, the sample stage's definition)
and angle (degrees) of the fingers (palm +z) from the radial outward direction at the point,
counter-clockwise seen from above: 180 points the fingers at the object's axis, 90 along the rim.
Its figures for two wide bowls: CHANGELOG.md, simulate 7 ("Bowls").
"""

from __future__ import annotations

import argparse
import multiprocessing
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

from graspforge.artifacts.objects import ObjectsReader
from graspforge.core.transforms import quat_to_matrix
from graspforge.hand import load_hand
from graspforge.hand.sampling import REFERENCE_SWITCH, farthest_point_sampling, sample_object
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage
from graspforge.sim import GraspSimulator, Protocol, SimObject
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.sample import SampleConfig
from graspforge.store.workspace import Workspace

REPO = Path(__file__).resolve().parent.parent
_worker: GraspSimulator | None = None


def _start(record) -> None:
    global _worker
    _worker = GraspSimulator(load_hand(), SimObject.from_record(record), Protocol())


def _simulate(job: tuple[str, np.ndarray, np.ndarray]) -> tuple[bool, str]:
    result = _worker.simulate(*job)
    return result.success, result.failure_reason


def rim_points(points: np.ndarray, normals: np.ndarray, k: int) -> np.ndarray:
    """Indices of ``k`` farthest-point-sampled rim-top samples (within 2 mm of the top, normal near +z)."""
    top = (points[:, 2] > points[:, 2].max() - 0.002) & (normals[:, 2] > REFERENCE_SWITCH)
    rim = np.flatnonzero(top)
    return rim[farthest_point_sampling(points[rim], min(k, len(rim)), 0)]


def probe(record, args) -> None:
    hand = load_hand()
    points = np.asarray(record.surface_points, dtype=np.float64)
    normals = np.asarray(record.surface_normals, dtype=np.float64)
    idx = rim_points(points, normals, args.points)
    config = SampleConfig(num_points=len(idx), depths=args.depths, depth_step_m=args.depth_step,
                          rotations=args.rotations)
    c = sample_object(hand, config.grid, points[idx], normals[idx], record.parts, 0)
    k, d, r, t = len(c.points), len(c.depths), len(c.angles), len(c.type_indices)
    pruned = c.pruned.reshape(k, d, r, t)
    jobs, where = [], []
    for ki in range(k):
        radial = c.points[ki, :2] / np.linalg.norm(c.points[ki, :2])
        along = np.array([-radial[1], radial[0]])
        for ri in range(r):
            for ti in range(t):
                fingers = quat_to_matrix(c.wrist_quat[ki, ri, ti])[:2, 2]
                angle = np.degrees(np.arctan2(fingers @ along, fingers @ radial)) % 360.0
                for di in range(d):
                    if not pruned[ki, di, ri, ti]:
                        name = hand.grasp_type_names[c.type_indices[ti]]
                        jobs.append((name, c.wrist_pos[ki, di, ri, ti], c.wrist_quat[ki, ri, ti]))
                        where.append((name, c.depths[di], angle))
    with multiprocessing.get_context("spawn").Pool(args.workers, initializer=_start, initargs=(record,)) as pool:
        results = pool.map(_simulate, jobs, chunksize=16)
    reasons = Counter(reason or "success" for _, reason in results)
    print(f"\n== {record.id}: rim points {np.round(c.points * 100, 1).tolist()} cm; "
          f"{k * d * r * t} candidates, {len(jobs)} simulated")
    print("failures:", ", ".join(f"{n} {v}" for n, v in sorted(reasons.items())))
    for name in dict.fromkeys(w[0] for w in where):
        hits = [(depth, angle) for (n, depth, angle), (ok, _) in zip(where, results) if n == name and ok]
        tried = sum(n == name for n, _, _ in where)
        cells = " ".join(f"{depth * 1000:+.0f}mm/{angle:.0f}°" for depth, angle in sorted(hits, key=lambda h: h[1]))
        print(f"  {name:18s} {len(hits):3d} / {tried:4d}  {cells}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("objects", nargs="+", help="object ids of the default library")
    ap.add_argument("--points", type=int, default=3)
    ap.add_argument("--depths", type=int, default=13)
    ap.add_argument("--depth-step", type=float, default=0.005, help="metres between depths (from -0.035)")
    ap.add_argument("--rotations", type=int, default=24)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--workspace", type=Path, help="reuse this workspace (the objects artifact is cached)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        ws = Workspace(args.workspace or Path(tmp) / "ws")
        objects = run_stage(ObjectsStage(), ObjectsConfig(manifest=REPO / "objects_manifest.yaml"), ws,
                            executor=LocalExecutor(2)).artifact
        library = ObjectsReader(objects)
        for object_id in args.objects:
            probe(library.object(object_id), args)


if __name__ == "__main__":
    main()

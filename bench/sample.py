"""Benchmark the sample stage on default-library objects at the paper's counts (512 x 15 x 24 x 5).

Measures, per object, candidates per CPU-second of one process (= per core: the stage runs one
object per worker, single-threaded) for the whole unit (FPS, poses, FCL pruning) and the
Parquet write, then projects core-hours for the 179-object library.

Run: ``python bench/sample.py [--objects mug_000 hammer_000 box_000 ball_000 pan_000] [--points 512]
[--rotation-reference curvature|object]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from graspforge.artifacts.base import write_table  # noqa: E402
from graspforge.artifacts.candidates import CANDIDATES_TABLE, candidate_columns  # noqa: E402
from graspforge.hand import load_hand  # noqa: E402
from graspforge.hand.sampling import sample_object  # noqa: E402
from graspforge.objectlib.build import build_object  # noqa: E402
from graspforge.objectlib.manifest import load_manifest  # noqa: E402
from graspforge.objectlib.types import RepairTolerance  # noqa: E402
from graspforge.stages.sample import SampleConfig  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
LIBRARY_OBJECTS = 179


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--objects", nargs="+", default=["mug_000", "hammer_000", "box_000", "ball_000", "pan_000"])
    parser.add_argument("--points", type=int, default=512)
    parser.add_argument("--manifest", type=Path, default=REPO / "objects_manifest.yaml")
    parser.add_argument("--rotation-reference", default=SampleConfig.rotation_reference,
                        help="sample config rotation_reference: curvature (default) or object")
    args = parser.parse_args()
    entries = {e.id: e for e in load_manifest(args.manifest).entries}
    hand = load_hand()
    config = SampleConfig(num_points=args.points, rotation_reference=args.rotation_reference)
    total_n = total_cpu = 0.0
    print(f"{'object':14} {'parts':>5} {'candidates':>10} {'kept %':>6} {'cpu s':>7} {'wall s':>7} "
          f"{'cand/s/core':>11} {'write s':>7} {'MB':>5}")
    with tempfile.TemporaryDirectory() as tmp:
        for object_id in args.objects:
            record = build_object(entries[object_id], surface_samples=2048, seed=0, cache_dir=None,
                                  tolerance=RepairTolerance())
            cpu, wall = time.process_time(), time.perf_counter()
            c = sample_object(hand, config.grid, record.surface_points, record.surface_normals, record.parts,
                              start=0)
            cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
            write = time.process_time()
            path = Path(tmp) / f"{object_id}.parquet"
            n = write_table(path, candidate_columns(object_id, hand, c), CANDIDATES_TABLE)
            write = time.process_time() - write
            total_n += n
            total_cpu += cpu + write
            print(f"{object_id:14} {len(record.parts):5d} {n:10d} {100 * (1 - c.pruned.mean()):6.1f} {cpu:7.2f} "
                  f"{wall:7.2f} {n / cpu:11.0f} {write:7.2f} {path.stat().st_size / 1e6:5.1f}")
    rate = total_n / total_cpu
    per_object = total_n / len(args.objects)
    print(f"overall {rate:.0f} candidates/s/core (incl. write); {per_object:.0f} candidates/object -> "
          f"{LIBRARY_OBJECTS * per_object / rate / 3600:.2f} core-hours for {LIBRARY_OBJECTS} objects")


if __name__ == "__main__":
    main()

"""Repair of imported meshes: defects, method, surface deviation and CPU time per mesh.

    python bench/imported.py [--manifest assets/imported_manifest.yaml] [--tolerance-mm 2] [--fraction 0.02]

For every file object of the manifest: what ``graspforge.objectlib.repair`` diagnosed, how it made
the mesh solid, the measured symmetric Hausdorff deviation against the allowed bound, the volume
of the stored solid, and the process CPU time of the repair and of the CoACD convex decomposition
that follows it in the objects stage (no cache), or the reason the mesh was refused.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from graspforge.core.errors import InvalidInputError
from graspforge.objectlib.build import convex_decomposition, load_mesh_file
from graspforge.objectlib.manifest import load_manifest
from graspforge.objectlib.types import RepairTolerance


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--manifest", type=Path, default=Path("assets/imported_manifest.yaml"))
    parser.add_argument("--tolerance-mm", type=float, default=2.0)
    parser.add_argument("--fraction", type=float, default=0.02)
    args = parser.parse_args()
    tolerance = RepairTolerance(args.tolerance_mm / 1000.0, args.fraction)
    print(f"{'object':20} {'method':9} {'dev mm':>7} {'bound mm':>8} {'faces':>6} {'volume cm3':>10} "
          f"{'repair s':>8} {'coacd s':>7} {'parts':>5}  defects")
    for entry in load_manifest(args.manifest).entries:
        if entry.mesh_path is None:
            continue
        start = time.process_time()
        try:
            solid, repair = load_mesh_file(entry, tolerance, None)
        except InvalidInputError as exc:
            print(f"{entry.id:20} {'refused':9} {'':>7} {'':>8} {'':>6} {'':>10} {time.process_time() - start:8.2f} "
                  f"{'':>7} {'':>5}  {exc}")
            continue
        cpu = time.process_time() - start
        start = time.process_time()
        parts = convex_decomposition(solid, None)
        coacd_cpu = time.process_time() - start
        bound = tolerance.bound_m(float(np.max(solid.extents)))
        print(f"{entry.id:20} {repair.method:9} {repair.max_deviation_m * 1000:7.2f} {bound * 1000:8.2f} "
              f"{len(solid.faces):6d} {solid.volume * 1e6:10.2f} {cpu:8.2f} {coacd_cpu:7.1f} {len(parts):5d}  "
              f"{repair.defects}", flush=True)


if __name__ == "__main__":
    main()

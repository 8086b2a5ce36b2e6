"""Benchmark ``Predictor.predict`` on one 40,000-point view: network, NMS and test-time optimisation.

Without ``--model`` the network has the paper-size default ``NetConfig`` (or ``--width`` / ``--centres``)
with seeded random weights: the time does not depend on the weights (every step runs on fixed-size
tensors: all N points, the best 1,024 candidates, K grasps). The cloud is a 45 cm table (a grid with
noise) with five boxes on it, world frame. Reports wall time and process CPU time (all threads) of the
median of ``--repeat`` runs after one warm-up, with and without the optimisation. Target: ≤ 1.5 s on 2 cores
(paper: 0.27 s on a GPU).

Run: ``python bench/predict.py [--points 40000] [--threads 2] [--device cpu] [--model REF --workspace DIR]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from graspforge.hand import load_hand
from graspforge.model.losses import GraspGeometry
from graspforge.model.net import GraspNet, NetConfig
from graspforge.model.predict import Predictor
from graspforge.store import Workspace


def synthetic_view(n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) float32: 70 % table points, 30 % on the top and sides of five 4–8 cm boxes."""
    rng = np.random.default_rng(seed)
    n_table = int(0.7 * n)
    table = np.column_stack([rng.uniform(-0.225, 0.225, (n_table, 2)), rng.normal(0, 0.001, n_table)])
    boxes = []
    for i in range(5):
        centre, half = rng.uniform(-0.15, 0.15, 2), rng.uniform(0.02, 0.04, 3)
        m = (n - n_table) // 5 + (1 if i < (n - n_table) % 5 else 0)
        p = rng.uniform(-1, 1, (m, 3)) * half
        face = rng.integers(0, 3, m)
        p[face == 0, 2] = half[2]
        p[face == 1, 0] = half[0]
        p[face == 2, 1] = -half[1]
        boxes.append(p + [centre[0], centre[1], half[2]])
    return np.concatenate([table, *boxes]).astype(np.float32)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--points", type=int, default=40000)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--width", type=float, default=1.0)
    parser.add_argument("--centres", default="1024,256,64,16")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--model", default=None, help="A train artifact ref (with --workspace).")
    parser.add_argument("--workspace", default="graspforge-data")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.model:
        predictor = Predictor.from_artifact(Workspace(args.workspace).resolve(args.model), device=args.device)
    else:
        torch.manual_seed(0)
        centres = tuple(int(c) for c in args.centres.split(","))
        d, n = NetConfig(), len(centres)
        config = NetConfig(width=args.width, centres=centres, radii=d.radii[:n], neighbours=d.neighbours[:n],
                           sa_channels=d.sa_channels[:n], fp_channels=d.fp_channels[-n:])
        predictor = Predictor(GraspNet(config), GraspGeometry(load_hand("hit_dlr2")), device=args.device)
    points, cam = synthetic_view(args.points), np.eye(4)
    cam[:3, 3] = [0.0, -0.5, 0.5]
    params = sum(p.numel() for p in predictor.net.parameters())
    print(f"device {args.device}, torch threads {args.threads}, {args.points} points, network {params:,} parameters")
    for optimise in (False, True):
        predictor.predict(points, cam, optimise=optimise)  # warm-up
        walls, cpus = [], []
        for _ in range(args.repeat):
            if args.device == "cuda":
                torch.cuda.synchronize()
            w0, c0 = time.perf_counter(), time.process_time()
            grasps = predictor.predict(points, cam, optimise=optimise)
            if args.device == "cuda":
                torch.cuda.synchronize()
            walls.append(time.perf_counter() - w0)
            cpus.append(time.process_time() - c0)
        print(f"optimise={optimise}: {len(grasps)} grasps, median wall {np.median(walls):.3f} s, "
              f"median process CPU {np.median(cpus):.3f} s (runs: {', '.join(f'{w:.3f}' for w in walls)})")


if __name__ == "__main__":
    main()

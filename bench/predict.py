"""Benchmark ``Predictor.predict`` on one 40,000-point view: network, NMS and test-time optimisation.

Without ``--model`` the network has the paper-size default ``NetConfig`` (or ``--width`` / ``--centres``)
with seeded random weights: the time does not depend on the weights (every step runs on fixed-size
tensors: all N points, the best 1,024 candidates, K grasps). The cloud is a 45 cm table (a grid with
noise) with five boxes on it, world frame. Reports wall time and process CPU time (all threads) of the
median of ``--repeat`` runs after one warm-up, with and without the optimisation. Target: ≤ 1.5 s on 2 cores
(paper: 0.27 s on a GPU).

``--grasps M`` also times the optimisation alone on M fixed grasps (seeded points on the boxes, random
orientations, half-closed θ), with the per-grasp KD-tree search and with the exhaustive search it equals,
alternating, ``--repeat`` times each.

Run: ``python bench/predict.py [--points 40000] [--threads 2] [--device cpu] [--model REF --workspace DIR]
[--grasps 50]``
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
    parser.add_argument("--grasps", type=int, default=0, help="Also time the optimisation alone on this many grasps.")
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
    if args.grasps:
        time_search(predictor, points, cam, args.grasps, args.repeat)


def time_search(predictor: Predictor, points: np.ndarray, cam: np.ndarray, m: int, repeat: int) -> None:
    """The optimisation alone on ``m`` fixed grasps, KD-tree and exhaustive nearest-point search alternating."""
    rng = np.random.default_rng(1)
    geo = predictor.geometry
    rows = torch.from_numpy(rng.choice(np.flatnonzero(points[:, 2] > 0.01), m, replace=False))
    types = torch.from_numpy(rng.integers(0, len(geo.hand.grasp_types), m))
    quat = torch.nn.functional.normalize(torch.from_numpy(rng.normal(size=(m, 4))).float(), dim=-1)
    wrist = geo.wrist_pos(torch.from_numpy(points[rows.numpy()]), torch.zeros(m), quat, types)
    theta = geo.theta_rad(torch.full((m, geo.hand.n_joints), 0.5), types)
    times: dict[str, list[tuple[float, float]]] = {"tree": [], "exhaustive": []}
    for _ in range(repeat):
        for search in times:
            w0, c0 = time.perf_counter(), time.process_time()
            predictor.optimise(points, cam[:3, 3], rows, types, wrist, quat, theta, 10, search=search)
            times[search].append((time.perf_counter() - w0, time.process_time() - c0))
    for search, runs in times.items():
        walls, cpus = zip(*runs)
        print(f"optimisation alone, {m} grasps, {search} search: median wall {np.median(walls):.3f} s, "
              f"median process CPU {np.median(cpus):.3f} s")


if __name__ == "__main__":
    main()

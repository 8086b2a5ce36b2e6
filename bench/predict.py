"""Benchmark ``Predictor.predict`` on one 40,000-point view: network, NMS and test-time optimisation.

The view: a synthetic 45 cm table (a grid with noise) with five boxes, world frame, or with ``--view SCENE:K``
a view of a render artifact (``--render``, e.g. one rendered with ``--points 40000``). The network: without
``--model`` the paper-size default ``NetConfig`` (or ``--width`` / ``--centres``) with seeded random weights
(the time does not depend on the weights, only on how many grasps survive NMS); with ``--model REF`` a
``train`` artifact (``--workspace``). Every run must keep ``--top-k`` grasps (default K = 50): the
predictor takes 4× more than ``--candidates`` (point, type) pairs into NMS until K survive, and the bench
stops if even every pair leaves fewer.

Reports, per setting (without / with the optimisation), the median over ``--repeat`` runs after one
warm-up of the whole ``predict`` and of its stages (``Predictor.timing``: network with scoring, pose-NMS,
optimisation), wall and process CPU time (all threads), and the 1-minute load average before and after.
``--steps`` sets the optimisation's steps (default the predictor's 10).

``--grasps M`` also times the optimisation alone on M fixed grasps (seeded points on the boxes, random
orientations, half-closed θ), with the per-grasp KD-tree search and with the exhaustive search it equals,
alternating, ``--repeat`` times each.

Run: ``python bench/predict.py [--points 40000] [--threads 2] [--device cpu] [--model REF --workspace DIR]
[--view SCENE:K --render REF] [--candidates 1024] [--top-k 50] [--optimise-threads 1] [--grasps 50]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
import torch

from graspforge.artifacts.model import ModelReader
from graspforge.artifacts.views import ViewsReader
from graspforge.hand import load_hand
from graspforge.model.losses import GraspGeometry
from graspforge.model.net import GraspNet, NetConfig
from graspforge.model.pointnet2 import torch_threads
from graspforge.model.predict import Predictor
from graspforge.store.workspace import Workspace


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
    parser.add_argument("--points", type=int, default=40000, help="Points of the synthetic view.")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--width", type=float, default=1.0)
    parser.add_argument("--centres", default="1024,256,64,16")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--model", default=None, help="A train artifact ref (with --workspace).")
    parser.add_argument("--workspace", default="graspforge-data")
    parser.add_argument("--view", default=None, help="SCENE:K, a view of the --render artifact.")
    parser.add_argument("--render", default="render:latest")
    parser.add_argument("--candidates", type=int, default=1024, help="(point, type) pairs that go into NMS.")
    parser.add_argument("--top-k", type=int, default=50, help="Grasps every run must keep.")
    parser.add_argument("--steps", type=int, default=10, help="Optimisation steps.")
    parser.add_argument("--optimise-threads", type=int, default=1, help="torch threads of the optimisation.")
    parser.add_argument("--grasps", type=int, default=0, help="Also time the optimisation alone on this many grasps.")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ws = Workspace(args.workspace)
    if args.model:
        predictor = ModelReader(ws.resolve(args.model)).predictor(device=args.device,
                                            optimise_threads=args.optimise_threads)
    else:
        torch.manual_seed(0)
        centres = tuple(int(c) for c in args.centres.split(","))
        d, n = NetConfig(), len(centres)
        config = NetConfig(width=args.width, centres=centres, radii=d.radii[:n], neighbours=d.neighbours[:n],
                           sa_channels=d.sa_channels[:n], fp_channels=d.fp_channels[-n:])
        predictor = Predictor(GraspNet(config), GraspGeometry(load_hand("hit_dlr2")), device=args.device,
                              optimise_threads=args.optimise_threads)
    if args.view:
        scene_id, _, k = args.view.rpartition(":")
        reader = ViewsReader(ws.resolve(args.render))
        points = reader.cloud(scene_id, int(k)).points.astype(np.float32)
        cam = reader.cam_to_world(scene_id, int(k))
    else:
        points, cam = synthetic_view(args.points), np.eye(4)
        cam[:3, 3] = [0.0, -0.5, 0.5]
    params = sum(p.numel() for p in predictor.net.parameters())
    print(f"device {args.device}, torch threads {args.threads} (optimisation {args.optimise_threads}), "
          f"OMP_WAIT_POLICY {os.environ.get('OMP_WAIT_POLICY', 'unset')}, {len(points)} points "
          f"({args.view or 'synthetic'}), network {params:,} parameters, {args.candidates} candidates, "
          f"K = {args.top_k}, {args.steps} optimisation steps")
    for optimise in (False, True):
        def run() -> int:
            return len(predictor.predict(points, cam, optimise=optimise, top_k=args.top_k,
                                         candidates=args.candidates, steps=args.steps))
        kept = run()  # warm-up
        if kept < args.top_k:
            sys.exit(f"only {kept} of K = {args.top_k} grasps survive NMS over every (point, type) pair")
        load = os.getloadavg()[0]
        walls, cpus, stages = [], [], []
        for _ in range(args.repeat):
            w0, c0 = time.perf_counter(), time.process_time()
            run()
            walls.append(time.perf_counter() - w0)
            cpus.append(time.process_time() - c0)
            stages.append(predictor.timing)
        parts = ", ".join(f"{name} {np.median([s[name]['wall_s'] for s in stages]):.3f} / "
                          f"{np.median([s[name]['cpu_s'] for s in stages]):.3f}" for name in stages[0])
        print(f"optimise={optimise}: {kept} grasps, median wall {np.median(walls):.3f} s, median process CPU "
              f"{np.median(cpus):.3f} s (runs: {', '.join(f'{w:.3f}' for w in walls)}); stages wall / CPU s: "
              f"{parts}; load {load:.2f} -> {os.getloadavg()[0]:.2f}")
    if args.grasps:
        time_search(predictor, points, cam, args.grasps, args.repeat, args.steps)


def time_search(predictor: Predictor, points: np.ndarray, cam: np.ndarray, m: int, repeat: int, steps: int) -> None:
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
            with torch_threads(predictor.optimise_threads):
                predictor.optimise(points, cam[:3, 3], rows, types, wrist, quat, theta, steps, search=search)
            times[search].append((time.perf_counter() - w0, time.process_time() - c0))
    for search, runs in times.items():
        walls, cpus = zip(*runs)
        print(f"optimisation alone, {m} grasps, {search} search: median wall {np.median(walls):.3f} s, "
              f"median process CPU {np.median(cpus):.3f} s")


if __name__ == "__main__":
    main()

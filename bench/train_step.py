"""The train step's cost per view pass at several network sizes, against cpu-mini's network.

    python bench/train_step.py --workspace WS [--labels label:latest] [--configs mini,points,width,paper]
                               [--threads 1] [--batches 3] [--rounds 2]

Times ``graspforge.model.training.train_epoch`` (the stage's step: every loss term, backward, Adam) on the
labelled train-split views of a workspace (views loaded before the clock starts), batches of 2 views, after
one warm-up batch, for each configuration in turn, ``--rounds`` times round-robin so that a changing load
falls on all of them:

- ``mini``: cpu-mini's network: 8,192 points, width 0.5, centres 512/128/32/8, 1,024 + 256 scene surface
  points, 2 grasps per view through the hand layer;
- ``points``: the same at 40,000 points (a view with fewer points is drawn with replacement);
- ``width``: the same at width 1;
- ``paper``: the paper's: 40,000 points, width 1, centres 1024/256/64/16, 8,096 + 2,048 surface points,
  16 grasps per view.

Prints, per configuration, the median process CPU and wall seconds per view pass and the CPU ratio to the
first configuration, with the 1-minute load average before and after.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from typing import Any

import torch

from graspforge.artifacts.labels import LabelsReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.artifacts.training_views import LabelledViews, train_validation_views
from graspforge.hand import load_hand
from graspforge.model.data import ViewDataset, collate
from graspforge.model.losses import GraspGeometry, LossWeights
from graspforge.model.net import GraspNet
from graspforge.model.training import LossSettings, train_epoch
from graspforge.stages.train import TrainConfig, TrainStage
from graspforge.store.workspace import Workspace

MINI: dict[str, Any] = {"num_points": 8192, "width": 0.5, "centres": [512, 128, 32, 8], "object_points": 1024,
                        "affordance_points": 256, "grasps_per_view": 2}
CONFIGS: dict[str, dict[str, Any]] = {
    "mini": MINI,
    "points": {**MINI, "num_points": 40000},
    "width": {**MINI, "width": 1.0},
    "paper": {"num_points": 40000, "width": 1.0, "centres": [1024, 256, 64, 16], "object_points": 8096,
              "affordance_points": 2048, "grasps_per_view": 16},
}
BATCH = 2


class Setup:
    """One configuration's network, optimiser and loaded batches."""

    def __init__(self, ws: Workspace, labels: str, params: dict[str, Any], batches: int) -> None:
        stage = TrainStage()
        self.config = stage.bind(TrainConfig(labels=labels, batch_size=BATCH, device="cpu", **params), ws, {})
        inputs = {k: ws.resolve(v) for k, v in stage.input_refs(self.config).items()}
        train, _ = train_validation_views(LabelsReader(inputs["labels"]), ScenesReader(inputs["scenes"]),
                                          self.config.val_fraction, self.config.seed)
        source = LabelledViews(inputs, seed=0, object_points=self.config.object_points,
                               affordance_points=self.config.affordance_points)
        data = ViewDataset(train[:BATCH * (batches + 1)], source.load, self.config.num_points, seed=0, augment=True,
                           jitter_m=self.config.jitter_m)
        self.batches = list(torch.utils.data.DataLoader(data, batch_size=BATCH, collate_fn=collate))
        hand = load_hand(self.config.hand)
        torch.manual_seed(0)
        self.net = GraspNet(self.config.net_config(len(hand.grasp_types), hand.n_joints))
        self.geometry = GraspGeometry(hand)
        self.optimiser = torch.optim.Adam(self.net.parameters(), lr=self.config.lr)
        self.settings = LossSettings(weights=LossWeights(), grasps_per_view=self.config.grasps_per_view)
        self.generator = torch.Generator().manual_seed(0)
        self.step(self.batches[:1])  # warm-up

    def step(self, batches: list[dict[str, torch.Tensor]]) -> None:
        train_epoch(self.net, self.geometry, batches, self.optimiser, self.settings, self.generator,
                    torch.device("cpu"))

    def timed(self) -> tuple[float, float]:
        """(process CPU, wall) seconds per view pass over the timed batches."""
        views = sum(len(b["viewpoint"]) for b in self.batches[1:])
        wall, cpu = time.perf_counter(), time.process_time()
        self.step(self.batches[1:])
        return (time.process_time() - cpu) / views, (time.perf_counter() - wall) / views


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workspace", required=True, help="A workspace holding a label artifact (read only).")
    parser.add_argument("--labels", default="label:latest")
    parser.add_argument("--configs", default=",".join(CONFIGS))
    parser.add_argument("--threads", type=int, default=1, help="Torch threads.")
    parser.add_argument("--batches", type=int, default=3, help="Timed batches of 2 views per configuration.")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ws = Workspace(args.workspace)
    names = args.configs.split(",")
    load = os.getloadavg()[0]
    setups = {name: Setup(ws, args.labels, CONFIGS[name], args.batches) for name in names}
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in names}
    for _ in range(args.rounds):
        for name in names:
            times[name].append(setups[name].timed())
    base = statistics.median(c for c, _ in times[names[0]])
    for name in names:
        cpu, wall = statistics.median(c for c, _ in times[name]), statistics.median(w for _, w in times[name])
        print(f"{name:>7}: {cpu:.3f} s CPU, {wall:.3f} s wall per view pass, {cpu / base:.2f} x {names[0]} "
              f"({CONFIGS[name]})")
    print(f"{args.rounds} rounds x {args.batches} batches of {BATCH} views, {args.threads} torch thread(s); "
          f"load {load:.1f} before, {os.getloadavg()[0]:.1f} after")


if __name__ == "__main__":
    main()

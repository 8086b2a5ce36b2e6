"""One training step's losses, the epoch loop (``fit``, validated by ``graspforge.model.validation``) and
checkpoints (safetensors + JSON, no pickle)."""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.torch import load_file, save_file

from graspforge.core.console import ProgressReporter
from graspforge.core.errors import InvalidInputError
from graspforge.model.cells import pose_to_cell
from graspforge.model.data import ViewDataset, collate
from graspforge.model.losses import (
    GraspGeometry,
    LossWeights,
    cell_loss,
    dense_graspness,
    objectness_loss,
    reconstruction_loss,
    segmentation_loss,
    table_negatives,
)
from graspforge.model.net import GraspNet, centre_points
from graspforge.model.terms import TERMS, VALIDATION_METRICS
from graspforge.model.validation import validate

log = logging.getLogger(__name__)

@dataclass(frozen=True)
class LossSettings:
    """How the grasp (contact, collision) terms are sampled: ``grasps_per_view`` positive (point, type) pairs
    per view go through the hand layer (0: those terms are off; the cells head has none)."""

    weights: LossWeights = LossWeights()
    grasps_per_view: int = 16


def compute_losses(net: GraspNet, geometry: GraspGeometry, batch: dict[str, torch.Tensor], settings: LossSettings,
                   generator: torch.Generator) -> dict[str, torch.Tensor]:
    """Every term of L_grasp (``TERMS``) for one collated batch (``graspforge.model.data.collate``)."""
    w, device, config = settings.weights, batch["points"].device, net.config
    inputs, _ = centre_points(batch["points"])
    with torch.autocast(device_type=device.type, dtype=torch.bfloat16, enabled=device.type == "cuda"):
        out = net(inputs, batch["normals"])
    out = {k: v.float() for k, v in out.items()}
    cells = config.head == "cells"
    zero = out["theta"].sum() * 0.0
    losses = dict.fromkeys(TERMS, zero)
    sample = table_negatives(batch["segmentation"], w.table_fraction, generator)
    graspness = dense_graspness(batch["graspness"], batch["segmentation"]) if cells else batch["graspness"]
    losses["seg_affordance"], losses["seg_graspness"] = segmentation_loss(
        out["affordance"], out["graspness"], batch["affordance"], graspness, sample, batch["segmentation"], w)
    b, p, t = batch["target_batch"], batch["target_point"], batch["target_type"]
    theta = out["theta"][b, p, t]
    if cells:
        losses["seg_objectness"] = w.objectness * objectness_loss(out["objectness"], batch["segmentation"])
        bins = torch.tensor(config.depth_bins_m, dtype=torch.float32, device=device)
        cell, residual = pose_to_cell(batch["depth_m"], batch["quat"], bins, config.rotation_bins,
                                      batch["tangents"][b, p])
        losses["rec_cell"], losses["rec_residual"] = cell_loss(out["cells"][b, p, t], out["residual"][b, p, t], cell,
                                                               residual, config.rotation_bins, w)
        if len(theta):
            losses["rec_theta"] = w.cell_theta * ((theta - batch["theta"]) ** 2).mean()
        return losses
    scale = config.depth_scale_m
    depth, quat = out["depth"][b, p, t], out["quat"][b, p, t]
    losses["rec_depth"], losses["rec_quat"], losses["rec_theta"] = reconstruction_loss(
        depth, quat, theta, batch["depth_m"] / scale, batch["quat"], batch["theta"], w)
    chosen = _pick_grasps(b, batch["points"].shape[0], settings.grasps_per_view, generator).to(device)
    if len(chosen):
        bb, tt = b[chosen], t[chosen]
        point = batch["points"][bb, p[chosen]]
        wrist = geometry.wrist_pos(point, depth[chosen] * scale, quat[chosen], tt)
        cont, coll = geometry.losses(wrist, quat[chosen], geometry.theta_rad(theta[chosen], tt), tt,
                                     batch["scene_points"][bb], batch["scene_normals"][bb], w.contact_threshold_m)
        losses["contact"], losses["collision"] = w.contact * cont.mean(), w.collision * coll.mean()
    return losses


def _pick_grasps(target_batch: torch.Tensor, n_views: int, per_view: int, generator: torch.Generator) -> torch.Tensor:
    """Indices of up to ``per_view`` random targets of each view (sorted)."""
    if per_view <= 0 or not len(target_batch):
        return torch.zeros(0, dtype=torch.long)
    keys = torch.rand(len(target_batch), generator=generator)
    tb = target_batch.cpu()
    chosen = [torch.nonzero(tb == v)[:, 0] for v in range(n_views)]
    chosen = [c[keys[c].argsort()[:per_view]] for c in chosen]
    return torch.cat(chosen).sort().values


def learning_rate(base: float, epoch: int, halve_every: int) -> float:
    """The paper's schedule: ``base`` halved every ``halve_every`` epochs."""
    return base * 0.5 ** (epoch // halve_every)


def save_checkpoint(folder: Path, net: GraspNet, optimiser: torch.optim.Adam, epoch: int, extra: dict) -> None:
    """``weights.safetensors``, ``optimiser.safetensors`` (Adam moments and steps) and ``state.json`` (epoch
    done, learning rate, ``extra``), each written to a temporary name and renamed, state last."""
    folder.mkdir(parents=True, exist_ok=True)
    weights = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    opt = {}
    for i, state in optimiser.state_dict()["state"].items():
        for name, value in state.items():
            opt[f"{i}.{name}"] = torch.as_tensor(value).detach().cpu().contiguous()
    for name, tensors in (("weights", weights), ("optimiser", opt)):
        save_file(tensors, folder / f"{name}.safetensors.tmp")
        (folder / f"{name}.safetensors.tmp").replace(folder / f"{name}.safetensors")
    state = {"epoch": epoch, "lr": optimiser.param_groups[0]["lr"], **extra}
    (folder / "state.json.tmp").write_text(json.dumps(state, indent=1, sort_keys=True))
    (folder / "state.json.tmp").replace(folder / "state.json")


def load_checkpoint(folder: Path, net: GraspNet, optimiser: torch.optim.Adam | None = None) -> dict:
    """Restore what ``save_checkpoint`` wrote; returns ``state.json``'s content."""
    state = json.loads((folder / "state.json").read_text())
    device = next(net.parameters()).device
    net.load_state_dict(load_file(folder / "weights.safetensors", device=str(device)))
    if optimiser is not None:
        tensors = load_file(folder / "optimiser.safetensors", device=str(device))
        per_param: dict[int, dict[str, torch.Tensor]] = {}
        for key, value in tensors.items():
            i, name = key.split(".", 1)
            per_param.setdefault(int(i), {})[name] = value.cpu() if name == "step" else value
        sd = optimiser.state_dict()
        sd["state"] = per_param
        optimiser.load_state_dict(sd)
    return state


def step_generator(seed: int, epoch: int) -> torch.Generator:
    """The generator of an epoch's table sampling and grasp picks (a function of seed and epoch, for resume)."""
    return torch.Generator().manual_seed(int(np.random.SeedSequence((seed, epoch)).generate_state(1)[0]))


def train_epoch(net: GraspNet, geometry: GraspGeometry, batches: Iterable[dict[str, torch.Tensor]],
                optimiser: torch.optim.Optimizer, settings: LossSettings, generator: torch.Generator,
                device: torch.device) -> list[dict[str, float]]:
    """One pass over ``batches``: per step, every term and ``total`` (L_grasp) as floats."""
    net.train()
    rows = []
    for batch in batches:
        batch = {k: v.to(device) for k, v in batch.items()}
        losses = compute_losses(net, geometry, batch, settings, generator)
        total = sum(losses.values())
        optimiser.zero_grad(set_to_none=True)
        total.backward()
        optimiser.step()
        rows.append({**{k: v.item() for k, v in losses.items()}, "total": total.item()})
    return rows


def torch_device(name: str) -> torch.device:
    """``auto`` (CUDA when torch sees a device, else the CPU), ``cpu`` or ``cuda``."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise InvalidInputError("train: --device cuda, but torch sees no CUDA device")
    return torch.device(name)


@dataclass(frozen=True)
class Schedule:
    """The epoch loop: ``epochs`` in all, Adam's ``lr`` halved every ``lr_halve_every`` epochs, batches of
    ``batch_size`` views loaded by ``loader_workers`` processes, every draw seeded by ``seed``."""

    epochs: int
    lr: float
    lr_halve_every: int
    batch_size: int
    seed: int
    loader_workers: int = 0


@dataclass
class History:
    """What a run logged. Results: ``steps`` (per optimiser step: epoch, step, lr and every term) and
    ``epochs`` (per epoch: lr, mean terms, validation AUCs). Measurements: ``seconds`` (wall seconds of
    each epoch) and ``timing`` (wall and process CPU seconds of the epochs this process ran, their count,
    torch's thread count)."""

    steps: list[dict[str, Any]] = field(default_factory=list)
    epochs: list[dict[str, Any]] = field(default_factory=list)
    seconds: list[float] = field(default_factory=list)
    timing: dict[str, Any] = field(default_factory=dict)


def fit(net: GraspNet, geometry: GraspGeometry, train_data: ViewDataset, val_data: ViewDataset,
        settings: LossSettings, schedule: Schedule, checkpoint: Path, device: torch.device) -> History:
    """Train ``net`` for ``schedule.epochs`` epochs, resuming from ``checkpoint`` when it holds finished ones
    and saving it after every epoch; the same seed gives the same weights however often it was resumed."""
    loader_gen = torch.Generator()
    loader = torch.utils.data.DataLoader(train_data, batch_size=schedule.batch_size, shuffle=True,
                                         collate_fn=collate, num_workers=schedule.loader_workers, generator=loader_gen)
    val_loader = torch.utils.data.DataLoader(val_data, batch_size=schedule.batch_size, collate_fn=collate,
                                             num_workers=schedule.loader_workers)
    optimiser = torch.optim.Adam(net.parameters(), lr=schedule.lr)
    history, start = History(), 0
    if (checkpoint / "state.json").exists():
        state = load_checkpoint(checkpoint, net, optimiser)
        start = state["epoch"] + 1
        history = History(state["steps"], state["epochs"], state["seconds"])
    wall0, cpu0 = time.perf_counter(), time.process_time()
    with ProgressReporter("train: epochs", schedule.epochs - start) as bar:
        for epoch in range(start, schedule.epochs):
            began = time.perf_counter()
            lr = learning_rate(schedule.lr, epoch, schedule.lr_halve_every)
            for group in optimiser.param_groups:
                group["lr"] = lr
            train_data.epoch = epoch
            loader_gen.manual_seed(int(np.random.SeedSequence((schedule.seed, epoch, 7)).generate_state(1)[0]))
            rows = train_epoch(net, geometry, loader, optimiser, settings, step_generator(schedule.seed, epoch), device)
            history.steps += [{"epoch": epoch, "step": len(history.steps) + i, "lr": lr, **row}
                              for i, row in enumerate(rows)]
            history.epochs.append({"epoch": epoch, "lr": lr, **_epoch_means(rows),
                                   **_validation(net, geometry, val_loader, device, len(val_data) > 0)})
            history.seconds.append(time.perf_counter() - began)
            save_checkpoint(checkpoint, net, optimiser, epoch,
                            {"steps": history.steps, "epochs": history.epochs, "seconds": history.seconds})
            mean = history.epochs[-1]
            log.info("train: epoch %d L_grasp %.4f (L_seg %.4f)", epoch, mean["total"],
                     mean["seg_affordance"] + mean["seg_graspness"])
            bar.advance()
    history.timing = {"wall_s": time.perf_counter() - wall0, "cpu_s": time.process_time() - cpu0,
                      "epochs_timed": schedule.epochs - start, "torch_threads": torch.get_num_threads()}
    return history


def _epoch_means(rows: list[dict[str, float]]) -> dict[str, float]:
    return {t: float(np.mean([r[t] for r in rows])) for t in (*TERMS, "total")}


def _validation(net: GraspNet, geometry: GraspGeometry, batches: Iterable[dict[str, torch.Tensor]],
                device: torch.device, any_views: bool) -> dict[str, float]:
    """``validate``'s metrics (every one NaN without validation views)."""
    if not any_views:
        return dict.fromkeys(VALIDATION_METRICS, math.nan)
    metrics = validate(net, geometry, ({k: v.to(device) for k, v in b.items()} for b in batches))
    return {k: metrics.get(k, math.nan) for k in VALIDATION_METRICS}

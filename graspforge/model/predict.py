"""Grasps from one observed point cloud with a trained model (paper §V-C, §V-D; docs/train.md "Prediction").

``ModelReader(artifact).predictor().predict(points_world, cam_to_world)``: the network scores every
(point, type) by s = μ·s_f + (1 − μ)·s_g (softmax scores of affordance and the type's graspness), rebuilds
the wrist pose of the best ones, keeps a diverse set by pose-NMS, returns the top K, and optionally refines
them by test-time optimisation of the contact and collision terms against the observed points (θ clamped
to the joint limits). The pose comes from the regression head's depth and quaternion, or, with the cells
head (the seeded decoder), only at seed points: object points (objectness > ½) among the most graspable
``SEED_FRACTION``, spread by farthest-point sampling, each approached against its estimated surface normal
at its most likely (depth, rotation) cell (``graspforge.model.cells``), and scored by graspness times the
cell's probability: the chance that the point is graspable with this type and that this pose is its grasp.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file
from scipy.spatial import cKDTree

from graspforge.core.errors import IntegrityError, InvalidInputError
from graspforge.hand import load_hand
from graspforge.hand.cloud_collision import CloudCollider
from graspforge.model.cells import decode_cells
from graspforge.model.context import table_height
from graspforge.model.losses import GraspGeometry, LossWeights, NearestSearch
from graspforge.model.net import GraspNet, NetConfig, centre_points
from graspforge.model.normals import estimate_normals, estimate_tangents
from graspforge.model.pointnet2 import farthest_point_sample, torch_threads
from graspforge.scene.labeling import POSITIVE, PointLabels

#: Pose-NMS: a grasp is dropped when a kept grasp of the same type is within both of these.
NMS_DISTANCE_M = 0.03
NMS_ANGLE_RAD = np.deg2rad(30.0)
#: Test-time optimisation: hand vertices farther than this from every observed point count as collision-free.
COLLISION_BAND_M = 0.01
#: The approach check (``clear_approach``): the open hand on its straight approach, from this far back along the
#: approach axis (evaluate's ``execution.pregrasp_m``) to the wrist pose, ...
APPROACH_M = 0.05
#: ... at this many evenly spaced poses, holds no observed point deeper than this inside it (evaluate's
#: ``max_approach_penetration_m``, the depth at which an approach fails) ...
APPROACH_POSES = 6
APPROACH_DEPTH_M = 0.002
#: ... and NMS keeps this many times ``top_k`` grasps for the check to choose from.
APPROACH_POOL = 4
#: Seeded decoder: seeds are drawn from the object points whose best type's graspness is in this top fraction,
SEED_FRACTION = 0.25
#: ... this many of them, by farthest-point sampling.
SEEDS = 128


@dataclass
class PredictedGrasp:
    """One grasp, world frame: ``point`` (3,) m the observed point it was predicted at (row ``point_row`` of
    the input), ``wrist_pos`` (3,) m, ``wrist_quat`` (4,) wxyz palm → world, ``theta`` (J,) rad,
    ``type_index`` (hand spec order), ``score`` s = μ·s_f + (1 − μ)·s_g."""

    point: np.ndarray
    wrist_pos: np.ndarray
    wrist_quat: np.ndarray
    theta: np.ndarray
    type_index: int
    score: float
    point_row: int


@dataclass
class GraspField:
    """Per-point, per-type grasp predictions of one view of N points and T types, the network's decoded
    output or a label artifact's targets (the ``labels`` evaluation method): ``affordance`` (N,) and
    ``graspness`` (N, T) scores in [0, 1], ``depth_m`` (N, T) m, ``quat`` (N, T, 4) unit wxyz world frame,
    ``theta`` (N, T, J) normalised (``graspforge.scene.labeling.normalise_theta``); ``eligible`` (N, T) bool or
    None: the pairs that may be chosen (None: every pair)."""

    affordance: torch.Tensor
    graspness: torch.Tensor
    depth_m: torch.Tensor
    quat: torch.Tensor
    theta: torch.Tensor
    eligible: torch.Tensor | None = None

    #: The labels' scores carry a seeded tie-break below this, so equal labels are ranked at random.
    TIE_BREAK = 1e-3

    @classmethod
    def from_labels(cls, labels: PointLabels, rng: np.random.Generator) -> GraspField:
        """A view's labels (``graspforge.scene.labeling.PointLabels`` of N points, T types) as a field: graspness
        and affordance 1 where positive, the regression targets at the positive pairs (the only eligible
        ones); ties among equal scores are broken by ``rng``."""
        n, n_types = labels.graspness.shape
        rows, types = labels.target_point.astype(np.int64), labels.target_type.astype(np.int64)
        graspness = np.zeros((n, n_types), dtype=np.float32)
        graspness[rows, types] = 1.0 - cls.TIE_BREAK * rng.uniform(size=len(rows))
        depth = np.zeros((n, n_types), dtype=np.float32)
        depth[rows, types] = labels.depth_m
        quat = np.zeros((n, n_types, 4), dtype=np.float32)
        quat[..., 0] = 1.0
        quat[rows, types] = labels.quat / np.linalg.norm(labels.quat, axis=-1, keepdims=True)
        theta = np.zeros((n, n_types, labels.theta.shape[1]), dtype=np.float32)
        theta[rows, types] = labels.theta
        eligible = np.zeros((n, n_types), dtype=bool)
        eligible[rows, types] = True
        return cls(affordance=torch.from_numpy((labels.affordance == POSITIVE).astype(np.float32)),
                   graspness=torch.from_numpy(graspness), depth_m=torch.from_numpy(depth),
                   quat=torch.from_numpy(quat), theta=torch.from_numpy(theta), eligible=torch.from_numpy(eligible))


class Predictor:
    """A trained network and the hand geometry, on ``device``."""

    def __init__(self, net: GraspNet | None, geometry: GraspGeometry, device: str = "cpu", optimise_threads: int = 1
                 ) -> None:
        """``net`` None: a decoder only (``decode`` of a label artifact's targets; ``predict`` needs a net).
        ``optimise_threads``: torch's CPU threads during the test-time optimisation (at most the process's
        setting): its many small kernels gain little from a second thread and lose much when the other core
        is busy (docs/train.md "Timing")."""
        self.device = torch.device(device)
        self.optimise_threads = optimise_threads
        self.net = None if net is None else net.to(self.device).eval()
        self.geometry = geometry.to(self.device)
        self.weights = LossWeights()
        self.timing: dict[str, dict[str, float]] = {}

    @classmethod
    def load(cls, config: dict[str, Any], weights: Path, ref: str, device: str = "cpu", optimise_threads: int = 1
             ) -> Predictor:
        """A trained network from a ``train`` artifact's ``config`` (``model/config.json``) and its safetensors
        ``weights`` file; ``ref`` names the artifact in errors. ``ModelReader.predictor`` calls this."""
        net = GraspNet(NetConfig.from_json(config["net"]))
        try:
            net.load_state_dict(load_file(weights))
        except (OSError, RuntimeError, SafetensorError) as exc:
            raise IntegrityError(f"{weights}: the weights of {ref} are damaged ({exc}); "
                                 f"check the artifact with graspforge artifacts audit {ref}") from None
        return cls(net, GraspGeometry(load_hand(config["hand"])), device, optimise_threads)

    def predict(self, points_world: np.ndarray, cam_to_world: np.ndarray, *, mu: float = 0.1, top_k: int = 50,
                optimise: bool = False, candidates: int = 1024, steps: int = 10,
                local_points: int = 512, clear_approach: bool = False) -> list[PredictedGrasp]:
        """Grasps for one view: ``points_world`` (N, 3) float32 m world frame, ``cam_to_world`` (4, 4) (its
        translation is the viewpoint for normals). ``candidates``: the best (point, type) pairs that go into
        NMS; when they leave fewer than ``top_k``, NMS runs again on 4× as many (the same grasps first, more
        after them), until ``top_k`` are kept or every pair was considered; ``steps``: optimisation steps;
        ``local_points``: observed points per grasp in its optimisation; ``clear_approach``: drop the grasps
        whose open hand's straight approach runs into the observed points or the table (``APPROACH_M``,
        ``graspforge.hand.cloud_collision``), choosing from ``APPROACH_POOL`` × ``top_k`` after NMS.
        Returns at most ``top_k`` grasps, best score first. ``self.timing`` then holds the wall and process
        CPU seconds (all threads) of its stages: ``network`` (with scoring and the candidates' poses),
        ``nms``, ``approach`` (with ``clear_approach`` only) and ``optimise`` (0 when off)."""
        points = np.asarray(points_world, dtype=np.float32)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 16 or not np.isfinite(points).all():
            raise InvalidInputError(f"point cloud: expected (N >= 16, 3) finite points, got shape {points.shape}")
        self.timing = {}
        with self._timed("network"), torch.inference_mode():
            x = torch.from_numpy(points).to(self.device)
            field = self.field(x, np.asarray(cam_to_world, dtype=float)[:3, 3])
        return self.decode(points, field, cam_to_world, mu=mu, top_k=top_k, optimise=optimise,
                           candidates=candidates, steps=steps, local_points=local_points,
                           clear_approach=clear_approach)

    def field(self, x: torch.Tensor, viewpoint: np.ndarray) -> GraspField:
        """The network's per-point predictions on ``x`` (N, 3) m world (softmax scores, depth in metres) seen
        from ``viewpoint`` (3,) m world (the estimated normals face it); with the cells head only the seeds'
        pairs are eligible."""
        if self.net is None:
            raise ValueError("this Predictor is a decoder only: it has no network")
        normals = None
        if self.net.config.normals_input:
            cloud = x.cpu().numpy().astype(np.float64)
            normals = torch.from_numpy(estimate_normals(cloud, viewpoint, np.arange(len(cloud)))).to(x)
        out = self.net(centre_points(x[None])[0], None if normals is None else normals[None])
        return self.field_from_output(x, {k: v[0] for k, v in out.items()}, viewpoint, normals)

    def field_from_output(self, x: torch.Tensor, out: dict[str, torch.Tensor], viewpoint: np.ndarray,
                          normals: torch.Tensor | None = None) -> GraspField:
        """``field`` from the network's output ``out`` on ``x`` (one view's, without the batch axis); ``normals``:
        the points' estimated normals (N, 3) where already known (else estimated at the seeds)."""
        affordance, graspness = out["affordance"].softmax(-1)[:, 1], out["graspness"].softmax(-1)[..., 1]
        if self.net.config.head == "regression":
            return GraspField(affordance=affordance, graspness=graspness, quat=out["quat"], theta=out["theta"],
                              depth_m=out["depth"] * self.net.config.depth_scale_m)
        return self._cells_field(x, out, affordance, graspness, viewpoint, normals)

    def _cells_field(self, x: torch.Tensor, out: dict[str, torch.Tensor], affordance: torch.Tensor,
                     graspness: torch.Tensor, viewpoint: np.ndarray, normals: torch.Tensor | None) -> GraspField:
        """The seeded decoder's field (module docstring): poses at the seeds, every other pair ineligible."""
        c = self.net.config
        rows = seed_rows(x, out["objectness"].softmax(-1)[:, 1], graspness, SEEDS)
        n, n_types = graspness.shape
        cloud, seeds = x.cpu().numpy().astype(np.float64), rows.cpu().numpy()
        tree = cKDTree(cloud)
        seed_normals = (normals[rows].cpu().numpy().astype(np.float64) if normals is not None
                        else estimate_normals(cloud, viewpoint, seeds, tree=tree))
        tangents = estimate_tangents(cloud, seed_normals, viewpoint, seeds, tree=tree)
        approach = -torch.from_numpy(seed_normals).to(x).repeat_interleave(n_types, 0)
        tangent = torch.from_numpy(tangents).to(x).repeat_interleave(n_types, 0)
        bins = torch.tensor(c.depth_bins_m, dtype=x.dtype, device=x.device)
        cell_prob, depth, quat = decode_cells(out["cells"][rows].flatten(0, 1), out["residual"][rows].flatten(0, 1),
                                              approach, tangent, bins, c.rotation_bins)
        cell_prob = cell_prob.view(-1, n_types)  # (S, T)
        depth_m = torch.zeros((n, n_types), dtype=x.dtype, device=x.device)
        depth_m[rows] = depth.view(-1, n_types)
        quats = torch.zeros((n, n_types, 4), dtype=x.dtype, device=x.device)
        quats[..., 0] = 1.0
        quats[rows] = quat.view(-1, n_types, 4)
        eligible = torch.zeros((n, n_types), dtype=torch.bool, device=x.device)
        eligible[rows] = True
        graspness = graspness.clone()
        graspness[rows] = graspness[rows] * cell_prob  # P(graspable) × P(the chosen cell), (S, T)
        return GraspField(affordance=affordance, graspness=graspness, depth_m=depth_m, quat=quats,
                          theta=out["theta"], eligible=eligible)

    def decode(self, points: np.ndarray, field: GraspField, cam_to_world: np.ndarray, *, mu: float = 0.1,
               top_k: int = 50, optimise: bool = False, candidates: int = 1024, steps: int = 10,
               local_points: int = 512, clear_approach: bool = False) -> list[PredictedGrasp]:
        """Grasps from per-point predictions ``field`` on ``points`` (N, 3) float32 m world (see ``predict``):
        scores s = μ·s_f + (1 − μ)·s_g, the best ``candidates`` eligible pairs' wrist poses, pose-NMS to
        ``top_k``, then the optional optimisation. A label artifact's targets go through here unchanged,
        so they are ranked and posed exactly as the network's outputs."""
        with self._timed("network"), torch.inference_mode():
            x = torch.from_numpy(np.asarray(points, dtype=np.float32)).to(self.device)
            score = mu * field.affordance[:, None] + (1 - mu) * field.graspness  # (N, T)
            order = score.flatten()
            limit = score.numel()
            if field.eligible is not None:  # ineligible pairs rank after every eligible one and are never taken
                eligible = field.eligible.flatten()
                limit = int(eligible.sum())
                order = torch.where(eligible, order, order - 2.0)
            count = min(candidates, limit)
            rows, types, quat, wrist, theta = self._candidates(x, field, order, count)
        pool = top_k * (APPROACH_POOL if clear_approach else 1)
        with self._timed("nms"):
            while count:
                keep = pose_nms(wrist.cpu().numpy(), quat.cpu().numpy(), types.cpu().numpy(), pool)
                if len(keep) >= pool or count == limit:
                    break
                count = min(4 * count, limit)
                rows, types, quat, wrist, theta = self._candidates(x, field, order, count)
            else:
                keep = np.zeros(0, dtype=np.int64)
        if clear_approach and len(keep):
            with self._timed("approach"):
                keep = keep[~self.approach_hits(points, types[keep], wrist[keep], quat[keep])]
        keep = keep[:top_k]
        with self._timed("nms"):
            rows, types, quat, wrist, theta = rows[keep], types[keep], quat[keep], wrist[keep], theta[keep]
            chosen_score = score[rows, types]
        with self._timed("optimise"), torch_threads(self.optimise_threads):
            if optimise and len(keep):
                wrist, quat, theta = self.optimise(points, np.asarray(cam_to_world, dtype=float)[:3, 3], rows,
                                                   types, wrist, quat, theta, steps, local_points)
        return [PredictedGrasp(point=points[r], wrist_pos=w, wrist_quat=q, theta=th, type_index=int(t),
                               score=float(s), point_row=int(r))
                for r, w, q, th, t, s in zip(rows.cpu().numpy(), wrist.cpu().numpy().astype(np.float64),
                                             quat.cpu().numpy().astype(np.float64),
                                             theta.cpu().numpy().astype(np.float64), types.cpu().numpy(),
                                             chosen_score.cpu().numpy())]

    def _candidates(self, x: torch.Tensor, field: GraspField, order: torch.Tensor, count: int
                    ) -> tuple[torch.Tensor, ...]:
        """The best ``count`` (point, type) pairs by ``order`` ((N·T,) ranking scores), best first, as (rows,
        types, quat (C, 4), wrist (C, 3), θ (C, J) clamped to the limits) from ``field`` on ``x`` (N, 3);
        computed under ``inference_mode``, returned as plain tensors."""
        with torch.inference_mode():
            n_types = field.graspness.shape[1]
            best = order.topk(count).indices
            rows, types = best // n_types, best % n_types
            quat = field.quat[rows, types]
            wrist = self.geometry.wrist_pos(x[rows], field.depth_m[rows, types], quat, types)
            theta = self.geometry.theta_rad(field.theta[rows, types], types)
            theta = torch.minimum(torch.maximum(theta, self.geometry.lower), self.geometry.upper)
        return tuple(t.clone() for t in (rows, types, quat, wrist, theta))

    def approach_hits(self, points: np.ndarray, types: torch.Tensor, wrist: torch.Tensor, quat: torch.Tensor
                      ) -> np.ndarray:
        """(M,) bool: which grasps' open hand runs into the observed ``points`` (N, 3) m or the table on its
        approach (``CloudCollider.approach_hits`` with ``APPROACH_M``, ``APPROACH_POSES``, ``APPROACH_DEPTH_M``).
        The table top is ``table_height``'s."""
        table_z = table_height(points[:, 2])
        collider = CloudCollider(self.geometry.hand, points, table_z)
        theta = self.geometry.theta_open[types].cpu().numpy().astype(np.float64)
        return collider.approach_hits(wrist.cpu().numpy().astype(np.float64), quat.cpu().numpy().astype(np.float64),
                                      theta, APPROACH_M, APPROACH_POSES, APPROACH_DEPTH_M)

    @contextmanager
    def _timed(self, stage: str) -> Iterator[None]:
        """Adds the wall and process CPU seconds of the block to ``self.timing[stage]`` (CUDA synchronised)."""
        wall, cpu = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            if self.device.type == "cuda":
                torch.cuda.synchronize(self.device)
            spent = self.timing.setdefault(stage, {"wall_s": 0.0, "cpu_s": 0.0})
            spent["wall_s"] += time.perf_counter() - wall
            spent["cpu_s"] += time.process_time() - cpu

    def optimisation_loss(self, wrist: torch.Tensor, quat: torch.Tensor, theta: torch.Tensor, types: torch.Tensor,
                          scene: torch.Tensor, normals: torch.Tensor, search: NearestSearch | None = None
                          ) -> torch.Tensor:
        """(M,) λ4·contact + λ5·collision of each grasp against its local observed points (M, P, 3);
        ``search``: how hand vertices find their nearest local point (default exhaustive; ``tree_search``)."""
        w = self.weights
        cont, coll = self.geometry.losses(wrist, quat, theta, types, scene, normals, w.contact_threshold_m,
                                          table_z=None, band_m=COLLISION_BAND_M, search=search)
        return w.contact * cont + w.collision * coll

    def local_scene(self, points: np.ndarray, viewpoint: np.ndarray, grasp_rows: torch.Tensor, size: int = 512
                    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Each grasp's ``size`` observed points nearest its grasp point (M, P, 3) and their normals, both found
        through one KD-tree over the cloud (float64: exact nearest first, ties to the lower row)."""
        cloud = points.astype(np.float64)
        tree = cKDTree(cloud)
        _, idx = tree.query(cloud[grasp_rows.cpu().numpy()], k=min(size, len(points)))
        idx = idx.reshape(len(grasp_rows), -1)
        used, inverse = np.unique(idx, return_inverse=True)
        normals = estimate_normals(cloud, viewpoint, used, tree=tree).astype(np.float32)
        scene = torch.from_numpy(points[idx]).to(self.device)
        return scene, torch.from_numpy(normals[inverse.reshape(idx.shape)]).to(self.device)

    def optimise(self, points: np.ndarray, viewpoint: np.ndarray, rows: torch.Tensor, types: torch.Tensor,
                 wrist: torch.Tensor, quat: torch.Tensor, theta: torch.Tensor, steps: int, local_points: int = 512,
                 lr: float = 2e-3, search: str = "tree") -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Adam on (wrist, quat, θ) of every grasp for ``steps`` steps; θ clamped to the joint limits after each
        step and the quaternion renormalised. Each grasp comes back at the pose of its lowest loss among the
        start and the ``steps`` steps (a fixed-rate step can overshoot and raise one grasp's loss while the
        others fall), so no grasp ends worse than it started. ``search``: "tree" (``tree_search``) or
        "exhaustive" (the reference it equals, for benchmarks). Returns the optimised (wrist, quat, θ)."""
        if search not in ("tree", "exhaustive"):
            raise ValueError(f"search must be tree or exhaustive, got {search!r}")
        scene, normals = self.local_scene(points, viewpoint, rows, local_points)
        nearest_search = tree_search(scene, COLLISION_BAND_M) if search == "tree" else None
        params = [wrist.clone().requires_grad_(), quat.clone().requires_grad_(), theta.clone().requires_grad_()]
        best = [p.detach().clone() for p in params]
        best_loss = torch.full((len(types),), float("inf"), device=wrist.device)
        opt = torch.optim.Adam(params, lr=lr)
        for step in range(steps + 1):
            with torch.set_grad_enabled(step < steps):  # the last pass only scores the last step
                loss = self.optimisation_loss(*params, types, scene, normals, nearest_search)
            with torch.no_grad():
                better = loss < best_loss
                best_loss = torch.where(better, loss, best_loss)
                for kept, p in zip(best, params):
                    kept[better] = p[better]
            if step == steps:
                break
            opt.zero_grad()
            loss.sum().backward()
            opt.step()
            with torch.no_grad():
                params[2].copy_(torch.minimum(torch.maximum(params[2], self.geometry.lower), self.geometry.upper))
                params[1].div_(params[1].norm(dim=-1, keepdim=True))
        return tuple(best)


def seed_rows(x: torch.Tensor, objectness: torch.Tensor, graspness: torch.Tensor, n_seeds: int) -> torch.Tensor:
    """(S ≤ ``n_seeds``,) rows of ``x`` (N, 3) to decode at: the object points (``objectness`` (N,) > ½; the
    most object-like point when none is) whose best ``graspness`` (N, T) is in the top ``SEED_FRACTION`` of
    theirs (at least ``n_seeds`` of them where there are as many), spread by farthest-point sampling."""
    on_object = torch.nonzero(objectness > 0.5)[:, 0]
    if not len(on_object):
        on_object = objectness.argmax()[None]
    best = graspness[on_object].max(-1).values
    keep = min(len(on_object), max(n_seeds, int(np.ceil(SEED_FRACTION * len(on_object)))))
    candidates = on_object[best.topk(keep).indices]  # most graspable first: FPS starts at the best point
    return candidates[farthest_point_sample(x[candidates][None], min(n_seeds, keep))[0]]


def tree_search(scene: torch.Tensor, band_m: float | None = None) -> NearestSearch:
    """The nearest-point search of ``signed_distance`` through one KD-tree per grasp, built once over its
    local points ``scene`` (M, P, 3): each query costs O(V log P) instead of the exhaustive O(V · P).
    ``band_m`` (the ``signed_distance`` band): the trees search only that far (plus 0.01 %); a vertex with
    no point within it gets row 0, which is at least as far, so ``signed_distance`` (same band) counts it as
    outside just as with its true nearest point: the same distances and losses as the exhaustive search, at
    about a fifth of the cost when most of the hand is away from the points."""
    local = scene.detach().cpu().numpy().astype(np.float64)
    trees = [cKDTree(s) for s in local]
    bound = np.inf if band_m is None else band_m * (1 + 1e-4)  # the slack covers float32 vs float64 distances

    def search(vertices: torch.Tensor) -> torch.Tensor:
        v = vertices.cpu().numpy().astype(np.float64)
        rows = np.stack([tree.query(v[i], distance_upper_bound=bound)[1] for i, tree in enumerate(trees)])
        rows[rows == local.shape[1]] = 0  # nothing within the band
        return torch.from_numpy(rows.astype(np.int64)).to(vertices.device)

    return search


def pose_nms(wrist_pos: np.ndarray, wrist_quat: np.ndarray, type_index: np.ndarray, top_k: int) -> np.ndarray:
    """Greedy pose-NMS over grasps sorted best first: indices of at most ``top_k`` kept grasps, in order. A
    grasp is dropped when a kept grasp of the same type has its wrist within ``NMS_DISTANCE_M`` and its
    rotation within ``NMS_ANGLE_RAD`` (angle = 2·acos|⟨q₁, q₂⟩|). Each kept grasp suppresses its
    duplicates among all later ones at once, so the cost is O(K · C) in vector operations for C grasps
    (the same result as checking each grasp against the kept ones in turn, tested)."""
    suppressed = np.zeros(len(wrist_pos), dtype=bool)
    kept: list[int] = []
    i = 0
    while len(kept) < top_k:
        alive = np.flatnonzero(~suppressed[i:])
        if not len(alive):
            break
        i += int(alive[0])
        kept.append(i)
        later = slice(i + 1, None)
        same = type_index[later] == type_index[i]
        near = np.linalg.norm(wrist_pos[later] - wrist_pos[i], axis=1) <= NMS_DISTANCE_M
        dot = np.clip(np.abs(wrist_quat[later] @ wrist_quat[i]), 0.0, 1.0)
        suppressed[later] |= same & near & (2 * np.arccos(dot) <= NMS_ANGLE_RAD)
        i += 1
    return np.asarray(kept, dtype=np.int64)

"""One test scene's evaluation: the scene in MuJoCo, what the methods see of it, every attempt's row.

``SceneRun.parallel`` gives each object its ``per_object`` best grasps, each executed from the restored
whole scene; ``SceneRun.sequential`` executes the best grasp, removes the lifted object, re-renders the
view without it and ranks again (docs/evaluate.md). Every failed oracle attempt is diagnosed by
re-running it with one difference from the labelling protocol removed at a time (``DIAGNOSES``).
"""

from __future__ import annotations

import dataclasses
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graspforge.artifacts.base import ArtifactReader
from graspforge.evaluation.methods import (
    Choice,
    Observation,
    best_per_object,
    oracle,
    oracle_grasps,
    random_at,
    random_grasps,
    ranked,
)
from graspforge.hand import HandSpec
from graspforge.sim import SimObject
from graspforge.sim.execute import Execution, PlacedObject, SceneExecutor

#: Why a failed oracle grasp failed (``SceneRun.diagnose``, re-run on the object alone on the table): it
#: succeeds alone (``neighbours``); alone with the hand placed at the wrist pose, no approach (``approach``);
#: so and the object held where it settled while the fingers close, as simulate holds it (``closing``: the
#: free object is pushed away); so and then let go as simulate lets it go, gravity off and damped (``release``:
#: the label needs simulate's release); fails even so, with no contact at closure (``table``: simulate has no
#: table) or dropped or slipped in the lift (``lift``: simulate holds and shakes, evaluate lifts), or unstable
#: physics.
DIAGNOSES = ("neighbours", "approach", "closing", "release", "table", "lift", "unstable_physics")
#: Why a sequential scene ended: every object lifted, ``max_failures`` consecutive failures, no grasp left.
STOPS = ("clear", "failures", "no_grasp")


@dataclass(frozen=True)
class Variant:
    """One evaluated variant: its ``label``, ``method`` (oracle, labels, random, model, model+go), the
    ``mu`` of its ranking (None for oracle and random), grasp optimisation ``go`` and the ``protocol``."""

    label: str
    method: str
    mu: float | None
    go: bool
    protocol: str


@dataclass(frozen=True)
class RunSettings:
    """What a scene run needs of the stage's config (``EvaluateConfig``)."""

    view: int
    device: str
    per_object: int
    top_k: int
    clear_approach: bool
    max_failures: int
    pictures: int
    execute_theta: bool
    execution: Execution
    protocol: Any


@dataclass
class SceneInputs:
    """One scene and its sources: the ``scene`` and its object ``records``, the collide artifact's
    ``grasps`` table of it, and optionally the render artifact's ``views`` reader, the label artifact's
    ``labels`` reader and a ``predictor`` (``graspforge.model.predict.Predictor``; without a network
    it only decodes labels)."""

    scene: Any
    records: list[Any]
    grasps: Any
    views: Any = None
    labels: ArtifactReader | None = None
    predictor: Any = None


class SceneRun:
    """One scene's evaluation: the scene (less its lifted objects) in MuJoCo, what the methods see of
    it, the rows of every attempt (``rows``), the measured times (``timings``, ``cpu_s``)."""

    def __init__(self, hand: HandSpec, source: SceneInputs, settings: RunSettings, seed: np.random.SeedSequence,
                 out: Path) -> None:
        self.hand, self.source, self.settings, self.seed, self.out = hand, source, settings, seed, out
        self.scene = scene = source.scene
        self.records = source.records
        self.placed = [PlacedObject(SimObject.from_record(r), p.position, p.quat)
                       for r, p in zip(self.records, scene.objects)]
        self.instances = np.array([p.instance for p in scene.objects], dtype=int)
        self._executors: dict[tuple[Any, ...], SceneExecutor] = {}
        self._seen: dict[tuple[int, ...], Observation] = {}
        self.rows: list[dict[str, Any]] = []  # ATTEMPTS_TABLE rows
        self.scene_runs: list[dict[str, Any]] = []  # SCENE_RUNS_TABLE rows
        self.timings: list[dict[str, Any]] = []  # TIMINGS_TABLE rows (measurements)
        self._cpu_s: list[float] = []  # per row: process CPU seconds of its simulation
        self.pictures = {"good": 0, "failed": 0}

    # --- the protocols -------------------------------------------------------------------------

    def rng(self, variant: Variant) -> np.random.Generator:
        """The variant's own random stream, from the scene's seed and the variant's protocol and label: one
        variant's draws never shift another's (the random baseline does not follow the oracle's pool)."""
        key = zlib.crc32(f"{variant.protocol}:{variant.label}".encode())
        return np.random.default_rng(np.random.SeedSequence(self.seed.entropy,
                                                            spawn_key=(*self.seed.spawn_key, key, 0)))

    def parallel(self, variant: Variant) -> None:
        """Each object's ``per_object`` best grasps, each executed from the restored whole scene."""
        rng = self.rng(variant)
        present = tuple(range(len(self.scene.objects)))
        seen = self.observation(present)
        start = time.perf_counter()
        choices = self._choices(variant, seen, rng)
        spent = time.perf_counter() - start
        ranks: dict[int, int] = {}
        for c in choices:
            ranks[c.object_index] = ranks.get(c.object_index, -1) + 1
            self.execute(variant, c, present, 0, ranks[c.object_index])
        self._timing(variant, [spent], "")

    def sequential(self, variant: Variant) -> None:
        """Round by round: rank the grasps on the objects still present, execute the best; a lifted
        object leaves the scene and the next round sees the view re-rendered without it; after a
        failure the scene is restored (unchanged, so is the view and the ranking) and the next-best
        grasp goes; the scene ends when clear, after ``max_failures`` consecutive failures, or when
        the ranking has no grasp left."""
        present, times, stop, n_round = tuple(range(len(self.scene.objects))), [], "clear", 0
        limit, rng = self.settings.max_failures, self.rng(variant)
        while present and stop == "clear":
            seen = self.observation(present)
            start = time.perf_counter()
            choices = self._ranked(variant, seen, present, rng)
            times.append(time.perf_counter() - start)
            for rank, c in enumerate(choices[:limit]):
                if self.execute(variant, c, present, n_round, rank).success:
                    present = tuple(k for k in present if k != c.object_index)
                    break
            else:
                stop = "failures" if len(choices) >= limit else "no_grasp"
            n_round += 1
        self._timing(variant, times, stop)

    def _choices(self, variant: Variant, seen: Observation, rng: np.random.Generator) -> list[Choice]:
        """The parallel protocol's grasps of ``variant``: ``per_object`` per object."""
        per_object = self.settings.per_object
        if variant.method == "oracle":
            return oracle(self.source.grasps, self.scene, per_object, rng)
        if variant.method == "random":
            return random_grasps(self.hand, seen, per_object, rng)
        grasps = self._predicted(variant, seen, rng)
        owner = seen.object_of(np.array([g.point_row for g in grasps], dtype=int)) if grasps else np.zeros(0, int)
        return best_per_object(grasps, owner, per_object, self.settings.execute_theta)

    def _ranked(self, variant: Variant, seen: Observation, present: tuple[int, ...],
                rng: np.random.Generator) -> list[Choice]:
        """The sequential protocol's grasps on the ``present`` objects, best first (oracle: in a random order)."""
        if variant.method == "oracle":
            choices = [c for k in present for c in oracle_grasps(self.source.grasps, self.scene, k)]
            return [choices[i] for i in rng.permutation(len(choices))]
        if variant.method == "random":
            rows = np.flatnonzero(np.isin(seen.object_of(np.arange(len(seen.points))), present))
            if not len(rows):
                return []
            n = self.settings.max_failures
            return random_at(self.hand, seen, rng.choice(rows, size=n, replace=len(rows) < n), rng)
        return ranked(self._predicted(variant, seen, rng), seen, present, self.settings.execute_theta)

    def _predicted(self, variant: Variant, seen: Observation, rng: np.random.Generator) -> list[Any]:
        """The model's grasps on ``seen`` (``labels``: the label artifact's targets through the same decoder)."""
        s, predictor = self.settings, self.source.predictor
        if variant.method != "labels":
            return predictor.predict(seen.points.astype(np.float32), seen.cam_to_world, mu=variant.mu,
                                     top_k=s.top_k, optimise=variant.go, clear_approach=s.clear_approach)
        from graspforge.model.predict import GraspField

        field = GraspField.from_labels(self.source.labels.view(self.scene.scene_id, s.view), rng)
        return predictor.decode(seen.points.astype(np.float32), field, seen.cam_to_world, mu=variant.mu,
                                top_k=s.top_k, clear_approach=s.clear_approach)

    # --- the scene -----------------------------------------------------------------------------

    def executor(self, present: tuple[int, ...]) -> SceneExecutor:
        """The scene with only the objects ``present`` (indices into its placements) in MuJoCo."""
        if present not in self._executors:
            self._executors[present] = SceneExecutor(self.hand, [self.placed[k] for k in present],
                                                     self.scene.table_size_m, self.settings.protocol,
                                                     self.settings.execution)
        return self._executors[present]

    def observation(self, present: tuple[int, ...]) -> Observation:
        """What the methods see of the scene with only the objects ``present``: the whole scene's view
        as rendered, or the view re-rendered without the others (without views: surface samples)."""
        if present not in self._seen:
            views = self.source.views
            if views is None:
                self._seen[present] = self._samples(present)
            elif len(present) == len(self.scene.objects):
                self._seen[present] = Observation.of_view(views, self.scene.scene_id, self.settings.view,
                                                          self.instances)
            else:
                self._seen[present] = self._recapture(present)
        return self._seen[present]

    def _samples(self, present: tuple[int, ...]) -> Observation:
        pts, nrm, lab = [], [], []
        for k in present:
            p, r = self.scene.objects[k], self.records[k]
            rot = p.matrix[:3, :3]
            pts.append(r.surface_points @ rot.T + p.position)
            nrm.append(r.surface_normals @ rot.T)
            lab.append(np.full(len(r.surface_points), p.instance))
        return Observation(np.concatenate(pts).astype(np.float32), np.concatenate(nrm), np.concatenate(lab), None,
                           self.instances)

    def _recapture(self, present: tuple[int, ...]) -> Observation:
        """The view re-rendered and re-captured (``graspforge.scene.capture``, the render artifact's
        settings) with only the objects ``present``; its random draws depend on the scene's seed and
        the set of objects present only."""
        from graspforge.scene.camera import Viewpoint
        from graspforge.scene.capture import CaptureSettings, capture
        from graspforge.scene.cloud import MeshSurface
        from graspforge.scene.rgbd import SceneRenderer, scene_model

        views = self.source.views
        row = views.view(self.scene.scene_id, self.settings.view)
        viewpoint = Viewpoint(np.array(row["eye_m"]), np.array(row["target_m"]), row["radius_m"],
                              row["elevation_deg"], row["azimuth_deg"], row["roll_deg"],
                              np.array(row["cam_to_world"]).reshape(4, 4))
        settings = CaptureSettings.from_render_params(views.artifact.params)
        scene = dataclasses.replace(self.scene, objects=tuple(self.scene.objects[k] for k in present))
        records = {self.scene.objects[k].object_id: self.records[k] for k in present}
        surfaces = {p.instance: (MeshSurface(records[p.object_id].vertices, records[p.object_id].faces), p)
                    for p in scene.objects}
        mask = sum(1 << k for k in present)
        sequence = np.random.SeedSequence(entropy=self.seed.entropy, spawn_key=(*self.seed.spawn_key, mask))
        sample_rng, noise_rng = (np.random.default_rng(s) for s in sequence.spawn(2))
        model = scene_model(scene, records, [viewpoint], settings.camera)
        with SceneRenderer(model, settings.camera) as renderer:
            shot = capture(renderer, model.cameras[0], viewpoint.cam_to_world, settings, scene, surfaces,
                           sample_rng, noise_rng)
        return Observation(shot.points.astype(np.float32), shot.normals.astype(np.float32),
                           shot.labels.astype(int), viewpoint.cam_to_world, self.instances)

    # --- attempts ------------------------------------------------------------------------------

    def execute(self, variant: Variant, c: Choice, present: tuple[int, ...], n_round: int, rank: int) -> Any:
        """Execute ``c`` in the scene with the objects ``present``; record its row (and maybe a picture)."""
        executor, target = self.executor(present), present.index(c.object_index)
        grasp_type = self.hand.grasp_types[c.type_index].name
        cpu = time.process_time()
        r = executor.attempt(target, grasp_type, c.wrist_pos, c.wrist_quat, theta=c.theta)
        self._cpu_s.append(time.process_time() - cpu)
        box = self.records[c.object_index].affordance
        inside = bool(box is not None and len(r.contacts_object)
                      and box.contains(r.contacts_object.mean(axis=0)[None])[0])
        placement = self.scene.objects[c.object_index]
        self.rows.append({
            "method": variant.method, "mu": variant.mu, "variant": variant.label, "protocol": variant.protocol,
            "scene_id": self.scene.scene_id, "round": n_round, "object_index": c.object_index,
            "instance": placement.instance, "object_id": placement.object_id, "rank": rank,
            "type_index": c.type_index, "grasp_type": grasp_type, "score": c.score, "point": c.point,
            "wrist_pos": c.wrist_pos, "wrist_quat": c.wrist_quat, "theta_executed": c.theta is not None,
            "success": r.success, "failure_reason": r.failure_reason, "lifted_m": r.lifted_m,
            "approach_error_m": r.approach_error_m, "moved_approach_m": r.moved_approach_m,
            "moved_closure_m": r.moved_closure_m, "n_contacts": r.n_contacts,
            "interpenetration_cm3": r.interpenetration_cm3, "peak_hand_acc_m_s2": r.peak_hand_acc_m_s2,
            "peak_object_acc_m_s2": r.peak_object_acc_m_s2, "has_affordance": box is not None,
            "in_affordance": inside, "steps": r.steps,
            "diagnosis": self.diagnose(c, present, grasp_type) if variant.method == "oracle" and not r.success
            else ""})
        self._picture(variant, c, executor, target, grasp_type, r)
        return r

    def _picture(self, variant: Variant, c: Choice, executor: SceneExecutor, target: int, grasp_type: str,
                 r: Any) -> None:
        """The first ``pictures`` good and failed attempts, rendered at closure into the report folder."""
        from graspforge.artifacts.evaluation import REPORT_DIR
        from graspforge.sim.snapshot import save_captioned_png

        kind = "good" if r.success else "failed"
        if self.pictures[kind] >= self.settings.pictures:
            return
        image = executor.picture(target, grasp_type, c.wrist_pos, c.wrist_quat, theta=c.theta)
        placement = self.scene.objects[c.object_index]
        caption = (f"{variant.label}: {placement.object_id} (orange), {grasp_type}, "
                   f"{'lifted' if r.success else r.failure_reason}")
        save_captioned_png(self.out / REPORT_DIR / f"{self.scene.scene_id}_{kind}{self.pictures[kind]}.png", image,
                           caption)
        self.pictures[kind] += 1

    def diagnose(self, c: Choice, present: tuple[int, ...], grasp_type: str) -> str:
        """Why a failed oracle grasp (a dataset grasp that simulate found robust on the object alone)
        failed here, by re-running it on the object alone (``DIAGNOSES``, docs/evaluate.md)."""
        k = c.object_index
        if present != (k,) and self.executor((k,)).attempt(0, grasp_type, c.wrist_pos, c.wrist_quat).success:
            return "neighbours"
        if ("direct", k) not in self._executors:
            self._executors[("direct", k)] = SceneExecutor(
                self.hand, [self.placed[k]], self.scene.table_size_m, self.settings.protocol,
                dataclasses.replace(self.settings.execution, pregrasp_m=0.0), welds=True)
        direct = self._executors[("direct", k)]
        if direct.attempt(0, grasp_type, c.wrist_pos, c.wrist_quat).success:
            return "approach"
        held = direct.attempt(0, grasp_type, c.wrist_pos, c.wrist_quat, hold_target=True)
        if held.success:
            return "closing"
        if held.n_contacts and direct.attempt(0, grasp_type, c.wrist_pos, c.wrist_quat, hold_target="release").success:
            return "release"
        return {"no_contact": "table", "dropped": "lift", "slipped": "lift"}.get(held.failure_reason,
                                                                                 held.failure_reason)

    def _timing(self, variant: Variant, times: list[float], stop: str) -> None:
        """The variant's scene-run row and its measured times (``times``: seconds per ranking)."""
        scene_id = self.scene.scene_id
        self.scene_runs.append({
            "variant": variant.label, "scene_id": scene_id, "n_objects": len(self.scene.objects),
            "n_affordance_objects": sum(r.affordance is not None for r in self.records),
            "predictions": len(times), "stop": stop})
        mine = [i for i, r in enumerate(self.rows) if r["variant"] == variant.label]
        self.timings.append({
            "variant": variant.label, "scene_id": scene_id, "inference_s": float(np.mean(times)) if times else 0.0,
            "device": self.settings.device if variant.method.startswith("model") else "cpu",
            "attempts": len(mine), "sim_cpu_s": float(sum(self._cpu_s[i] for i in mine))})

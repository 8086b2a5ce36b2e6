"""Stage ``evaluate``: the simulated clutter benchmark (paper §VI-B/C, Tables II–IV; docs/evaluate.md).

Inputs: a ``collide`` artifact (``grasps``: the scenes' surviving dataset grasps, the oracle), its
``scene-build`` scenes and their ``objects``, optionally a ``render`` artifact (``views``: the one
view the methods see) and a ``train`` artifact (``model``). Units are the test split's scenes. Per
scene and method variant, each object gets its ``per_object`` best-scored grasps (a grasp belongs
to the object its point lies on); every grasp is executed in the whole scene
(``graspforge.sim.execute``) from a restored scene. Methods:

- ``oracle``: the collide artifact's robust grasps of each object (its success ones where an object
  has no robust grasp), ``per_object`` of them drawn at random (they carry no score: 1.0);
- ``random``: a random candidate at a random observed point of each object (the view's points
  labelled with the object; without ``views`` its surface samples): a random grasp type, in-plane
  rotation and depth, approach along the inward normal; the score is a uniform draw;
- ``model`` / ``model+go``: ``graspforge.model.predict.Predictor`` without / with its grasp
  optimisation, for each ``mu`` (``model mu=0``: no affordance, no optimisation, HGC-Net-like).

Outputs: ``graspforge.artifacts.evaluation`` (attempts, timings, summary.json, report.md + PNGs).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from graspforge import metrics
from graspforge.artifacts.base import table_version, write_table
from graspforge.artifacts.evaluation import (
    ATTEMPTS_DIR,
    ATTEMPTS_TABLE,
    REPORT_DIR,
    REPORT_FILE,
    SUMMARY_FILE,
    TIMINGS_DIR,
    TIMINGS_TABLE,
    EvaluationReader,
)
from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scene_grasps import SceneGraspsReader
from graspforge.artifacts.scenes import Scene, ScenesReader
from graspforge.errors import InvalidInputError, RegressionError
from graspforge.evaluation_report import write_report
from graspforge.hand import HandSpec, load_hand
from graspforge.sampling import approach_frames, wrist_positions
from graspforge.sim import Protocol, SimObject
from graspforge.sim.execute import Execution, PlacedObject, SceneExecutor
from graspforge.stage import FinalizeResult, Inputs, Stage, inherit_inputs
from graspforge.store import UnitRecord, Workspace
from graspforge.transforms import matrix_to_quat

#: The paper's simulation results (Table II), printed beside ours: SR %, CR %, Int cm^3, TC s.
PAPER_TABLE_II = {"GraspIt!": (54.7, 51.8, 1.43, 40.0), "HGC-Net": (65.9, 73.8, 6.64, 0.25),
                  "paper (ours)": (71.2, 78.1, 9.26, 0.27)}
#: Random candidates' depth range (m): the sample stage's default span of grasp-centre depths.
RANDOM_DEPTH_M = (-0.035, 0.025)


@dataclass
class EvaluateConfig:
    """Parameters of the evaluate stage (execution constants in ``execution``, physics in ``protocol``)."""

    grasps: str = field(default="collide:latest", metadata={
        "identity": False, "help": "The collide artifact of the test scenes (the oracle's grasps)."})
    scenes: str = field(default="", metadata={
        "identity": False, "help": "The scene-build artifact; empty: the one the collide run read."})
    objects: str = field(default="", metadata={
        "identity": False, "help": "The objects artifact; empty: the one the scenes were built from."})
    views: str = field(default="", metadata={
        "identity": False, "help": "The render artifact of the scenes (the view the methods see); empty: none "
                                   "(random then draws on the objects' surface samples; the model needs it)."})
    model: str = field(default="", metadata={
        "identity": False, "help": "The train artifact of the model to evaluate; empty: baselines only."})
    hand: str = field(default="hit_dlr2", metadata={"help": "The hand (spec name or YAML path)."})
    split: str = field(default="test", metadata={"help": "Scenes of this split are evaluated."})
    view: int = field(default=0, metadata={"help": "The view of each scene the methods see."})
    methods: list[str] = field(default_factory=lambda: ["oracle", "random", "model"], metadata={
        "help": "Methods run on the same scenes: oracle, random, model (model only with --model)."})
    mu: list[float] = field(default_factory=lambda: [0.0, 0.1, 0.5], metadata={
        "help": "The model's affordance weights mu (score = mu s_affordance + (1 - mu) s_graspness); "
                "0 without optimisation is the HGC-Net-like baseline."})
    optimise: list[bool] = field(default_factory=lambda: [False, True], metadata={
        "help": "The model without (false) and/or with (true) grasp optimisation."})
    per_object: int = field(default=2, metadata={"help": "Grasps executed per object (its highest-scored)."})
    top_k: int = field(default=50, metadata={"help": "Grasps the model proposes per scene."})
    device: str = field(default="cpu", metadata={"identity": False, "help": "Torch device of the model."})
    seed: int = field(default=0, metadata={"help": "Seed of the random baseline, the oracle's draw, the bootstrap."})
    n_boot: int = field(default=1000, metadata={"help": "Bootstrap resamples of the scenes (95 % intervals)."})
    pictures: int = field(default=3, metadata={"help": "Rendered good and failed grasps in the report (each)."})
    compare: str = field(default="", metadata={
        "identity": False, "help": "Nightly gate: a reference evaluate artifact; exit 7 when SR or CR regressed."})
    max_drop: float = field(default=2.0, metadata={
        "identity": False, "help": "Gate: SR or CR more than this many points below the reference fails."})
    protocol: Protocol = field(default_factory=Protocol, metadata={
        "help": "Physics and closing-control constants (--set protocol.phases.close_ramp_s=0.3 ...)."})
    execution: Execution = field(default_factory=Execution, metadata={
        "help": "Pre-grasp, approach and lift constants (--set execution.lift_m=0.22 ...)."})

    def __post_init__(self) -> None:
        unknown = sorted(set(self.methods) - {"oracle", "random", "model"})
        if unknown or not self.methods:
            raise ValueError(f"methods: unknown {unknown} (oracle, random, model)")
        if self.per_object < 1 or self.top_k < 1 or self.n_boot < 1 or self.pictures < 0:
            raise ValueError("per_object, top_k and n_boot must be >= 1, pictures >= 0")
        if self.max_drop < 0:
            raise ValueError(f"max_drop must be >= 0, got {self.max_drop}")

    def variants(self) -> list[tuple[str, str, float | None, bool]]:
        """(label, method, mu, optimise) of every variant run, in report order."""
        out = [(m, m, None, False) for m in self.methods if m != "model"]
        if "model" in self.methods and self.model:
            out += [(f"{'model+go' if go else 'model'} mu={mu:g}", "model+go" if go else "model", mu, go)
                    for go in self.optimise for mu in self.mu]
        return out


@dataclass
class Choice:
    """One grasp to execute: ``object_index`` into the scene's placements, world-frame pose."""

    object_index: int
    type_index: int
    score: float
    point: np.ndarray
    wrist_pos: np.ndarray
    wrist_quat: np.ndarray


class EvaluateStage(Stage):
    name = "evaluate"
    schema_version = 1
    config_type = EvaluateConfig
    shardable = True
    #: 2: a pipeline's model input turns the model methods on (1 ran the baselines only)
    code_version = 2

    def bind(self, config: EvaluateConfig, workspace: Workspace, input_ids: dict[str, str]) -> EvaluateConfig:
        # a pipeline's optional inputs (views, model) name the config's references too: they switch methods on
        chosen = {name: f"{stage}:{input_ids[name]}" for name, stage in (("views", "render"), ("model", "train"))
                  if name in input_ids and not getattr(config, name)}
        config = dataclasses.replace(config, **chosen) if chosen else config
        return inherit_inputs(config, workspace, input_ids, (("scenes", "grasps", "scene-build"),
                                                             ("objects", "scenes", "objects")))

    def input_refs(self, config: EvaluateConfig) -> dict[str, str]:
        refs = {"grasps": config.grasps, "scenes": config.scenes, "objects": config.objects}
        refs.update({k: getattr(config, k) for k in ("views", "model") if getattr(config, k)})
        return refs

    def input_files(self, config: EvaluateConfig) -> list[Path]:
        return [Path(load_hand(config.hand).source)]

    def validate(self, config: EvaluateConfig, inputs: Inputs) -> None:
        scenes, grasps = ScenesReader(inputs["scenes"]), SceneGraspsReader(inputs["grasps"])
        if grasps.scenes_id != scenes.artifact.id:
            raise InvalidInputError(f"{grasps.ref}: collided in scene-build:{grasps.scenes_id[:12]}, "
                                    f"not in the given {scenes.ref}")
        if scenes.objects_id != inputs["objects"].id:
            raise InvalidInputError(f"{scenes.ref}: built from objects:{scenes.objects_id[:12]}, "
                                    f"not from the given {inputs['objects'].ref}")
        if "views" in inputs:
            from graspforge.artifacts.views import ViewsReader

            views = ViewsReader(inputs["views"])
            if views.scenes_id != scenes.artifact.id:
                raise InvalidInputError(f"{views.ref}: rendered from scene-build:{views.scenes_id[:12]}, "
                                        f"not from the given {scenes.ref}")
        if "model" in config.methods and config.model and "views" not in inputs:
            raise InvalidInputError("evaluate: the model needs the scenes' views (--views REF)")
        if not self.units(config, inputs):
            raise InvalidInputError(f"{scenes.ref}: no {config.split} scene that {grasps.ref} holds")

    def units(self, config: EvaluateConfig, inputs: Inputs) -> list[str]:
        collided = set(SceneGraspsReader(inputs["grasps"]).scene_ids())
        return [s for s in ScenesReader(inputs["scenes"]).scene_ids(config.split) if s in collided]

    def run_unit(self, config: EvaluateConfig, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> dict[str, Any]:
        hand = load_hand(config.hand)
        scene = ScenesReader(inputs["scenes"]).scene(unit)
        objects = ObjectsReader(inputs["objects"])
        records = [objects.object(p.object_id) for p in scene.objects]
        placed = [PlacedObject(SimObject.from_record(r), p.position, p.quat) for r, p in zip(records, scene.objects)]
        executor = SceneExecutor(hand, placed, scene.table_size_m, config.protocol, config.execution)
        observed = _Observation(config, inputs, scene, records)
        rng = np.random.default_rng(seed)
        rows: list[dict[str, Any]] = []
        timings: list[dict[str, Any]] = []
        predictor = _predictor(config, inputs)
        n_aff = sum(r.affordance is not None for r in records)
        pictures: dict[str, int] = {"good": 0, "failed": 0}
        for label, method, mu, go in config.variants():
            start = time.perf_counter()
            if method == "oracle":
                choices = _oracle(SceneGraspsReader(inputs["grasps"]).grasps(unit), scene, config.per_object, rng)
            elif method == "random":
                choices = _random(hand, observed, config.per_object, rng)
            else:
                choices = _model(predictor, observed, config, mu, go)
            elapsed = time.perf_counter() - start
            timings.append({"variant": label, "scene_id": unit, "n_objects": len(scene.objects),
                            "n_affordance_objects": n_aff, "inference_s": elapsed,
                            "device": config.device if method.startswith("model") else "cpu"})
            ranks: dict[int, int] = {}
            for c in choices:
                rank = ranks[c.object_index] = ranks.get(c.object_index, -1) + 1
                grasp_type = hand.grasp_types[c.type_index].name
                cpu = time.process_time()
                r = executor.attempt(c.object_index, grasp_type, c.wrist_pos, c.wrist_quat)
                cpu = time.process_time() - cpu
                box = records[c.object_index].affordance
                inside = bool(box is not None and len(r.contacts_object)
                              and box.contains(r.contacts_object.mean(axis=0)[None])[0])
                placement = scene.objects[c.object_index]
                rows.append({"method": method, "mu": mu, "variant": label, "scene_id": unit,
                             "object_index": c.object_index, "instance": placement.instance,
                             "object_id": placement.object_id, "rank": rank, "type_index": c.type_index,
                             "grasp_type": grasp_type, "score": c.score, "point": c.point, "wrist_pos": c.wrist_pos,
                             "wrist_quat": c.wrist_quat, "success": r.success, "failure_reason": r.failure_reason,
                             "lifted_m": r.lifted_m, "approach_error_m": r.approach_error_m,
                             "n_contacts": r.n_contacts, "interpenetration_cm3": r.interpenetration_cm3,
                             "has_affordance": box is not None, "in_affordance": inside, "steps": r.steps,
                             "sim_cpu_s": cpu})
                kind = "good" if r.success else "failed"
                if pictures[kind] < config.pictures:
                    image = executor.picture(c.object_index, grasp_type, c.wrist_pos, c.wrist_quat)
                    _save_png(out / REPORT_DIR / f"{unit}_{kind}{pictures[kind]}.png", image)
                    pictures[kind] += 1
        write_table(out / ATTEMPTS_DIR / f"{unit}.parquet", _columns(rows, ATTEMPTS_TABLE), ATTEMPTS_TABLE)
        write_table(out / TIMINGS_DIR / f"{unit}.parquet", _columns(timings, TIMINGS_TABLE), TIMINGS_TABLE)
        return {"scenes": 1, "attempts": len(rows), "successes": int(sum(r["success"] for r in rows))}

    def finalize(self, config: EvaluateConfig, inputs: Inputs, units: dict[str, UnitRecord],
                 out: Path) -> FinalizeResult:
        import pyarrow.parquet as pq

        attempts = pa.concat_tables([pq.read_table(out / ATTEMPTS_DIR / f"{u}.parquet") for u in sorted(units)])
        timings = pa.concat_tables([pq.read_table(out / TIMINGS_DIR / f"{u}.parquet") for u in sorted(units)])
        hand = load_hand(config.hand)
        summary: dict[str, Any] = {}
        for label, *_ in config.variants():
            a = attempts.filter(pa.compute.equal(attempts.column("variant"), label))
            t = timings.filter(pa.compute.equal(timings.column("variant"), label))
            m = metrics.summarise(a, t, n_boot=config.n_boot, seed=config.seed, type_names=hand.grasp_type_names)
            m["tc_s"] = float(np.mean(t.column("inference_s").to_numpy()))
            m["device"] = t.column("device")[0].as_py()
            summary[label] = m
        (out / SUMMARY_FILE).write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
        write_report(out / REPORT_FILE, out / REPORT_DIR, summary, attempts, hand.grasp_type_names, PAPER_TABLE_II)
        return FinalizeResult(counts={"scenes": len(units), "attempts": attempts.num_rows},
                              summary={"split": config.split, "types": hand.grasp_type_names,
                                       "order": list(summary), "variants": summary},
                              tables={"attempts": table_version(ATTEMPTS_TABLE),
                                      "timings": table_version(TIMINGS_TABLE)})

    def render_summary(self, manifest: dict[str, Any]) -> Any:
        from rich.console import Group
        from rich.table import Table

        stored = manifest.get("summary", {})
        variants = {label: stored["variants"][label] for label in stored.get("order", [])}
        t2 = Table("method", "Int (cm³)", "SR %", "CR %", "SR(FG) %", "CR(FG) %", "TC (s)",
                   title="Table II layout (95 % bootstrap interval over scenes)", title_justify="left", box=None)
        for label, m in variants.items():
            t2.add_row(label, _num(m["int_cm3"]), _pct(m["sr"]), _pct(m["cr"]), _pct(m["sr_fg"]), _pct(m["cr_fg"]),
                       f"{m['tc_s']:.3f} ({m['device']})")
        for label, (sr, cr, int_cm3, tc) in PAPER_TABLE_II.items():
            t2.add_row(f"[dim]{label} (published)[/dim]", f"{int_cm3:.2f}", f"{sr:.1f}", f"{cr:.1f}", "", "", f"{tc:g}")
        names = stored.get("types", [])
        t3 = Table("variant", "", *names, title="Table III layout (per grasp type)", title_justify="left", box=None)
        for label, m in variants.items():
            per = m["per_type"]
            t3.add_row(label, "Int (cm³)", *(_num(per[n]["int_cm3"]) for n in names))
            t3.add_row("", "SR %", *(_frac(per[n]["sr"]) for n in names))
            t3.add_row("", "CR %", *(_frac(per[n]["cr"]) for n in names))
        return Group(t2, t3)

    def verdict(self, config: EvaluateConfig, manifest: dict[str, Any], workspace: Workspace) -> None:
        """The nightly gate (``--compare``): RegressionError when SR or CR regressed (docs/evaluate.md)."""
        if not config.compare:
            return
        reference = EvaluationReader(workspace.resolve(config.compare)).artifact.manifest
        lines = gate(manifest["summary"]["variants"], reference["summary"]["variants"], config.max_drop)
        if lines:
            raise RegressionError(f"evaluate: regressed against {config.compare}: " + "; ".join(lines))


def gate(current: dict[str, Any], reference: dict[str, Any], max_drop: float) -> list[str]:
    """Regressions of ``current`` against ``reference`` (per-variant summaries): for each variant both
    hold, SR or CR (percentage points) more than ``max_drop`` below the reference's value, or below the
    lower end of the reference's 95 % interval while also below its value. Empty: the gate passes."""
    out = []
    for label in sorted(set(current) & set(reference)):
        for metric in ("sr", "cr"):
            now, ref = current[label][metric], reference[label][metric]
            if now["value"] is None or ref["value"] is None:
                continue
            drop = 100.0 * (ref["value"] - now["value"])
            below_ci = ref["ci95"] is not None and now["value"] < ref["ci95"][0]
            if drop > max_drop or (below_ci and drop > 0):
                out.append(f"{label} {metric.upper()} {100 * now['value']:.1f} % vs {100 * ref['value']:.1f} % "
                           f"(-{drop:.1f} points{', below its interval' if below_ci else ''})")
    return out


class _Observation:
    """What the methods see of a scene: the view's points (world frame) with their object, or, without
    views, each object's surface samples posed in the scene."""

    def __init__(self, config: EvaluateConfig, inputs: Inputs, scene: Scene, records: list[Any]) -> None:
        self.instances = np.array([p.instance for p in scene.objects], dtype=int)
        if "views" in inputs:
            from graspforge.artifacts.views import ViewsReader

            views = ViewsReader(inputs["views"])
            cloud = views.cloud(scene.scene_id, config.view)
            self.points, self.normals, self.labels = cloud.points, cloud.normals, cloud.labels.astype(int)
            self.cam_to_world = views.cam_to_world(scene.scene_id, config.view)
        else:
            pts, nrm, lab = [], [], []
            for p, r in zip(scene.objects, records):
                rot = p.matrix[:3, :3]
                pts.append(r.surface_points @ rot.T + p.position)
                nrm.append(r.surface_normals @ rot.T)
                lab.append(np.full(len(r.surface_points), p.instance))
            self.points = np.concatenate(pts).astype(np.float32)
            self.normals, self.labels = np.concatenate(nrm), np.concatenate(lab)
            self.cam_to_world = None

    def object_of(self, rows: np.ndarray) -> np.ndarray:
        """(n,) int: the object index of each point row, -1 for table and background."""
        lookup = {int(i): k for k, i in enumerate(self.instances)}
        return np.array([lookup.get(int(v), -1) for v in self.labels[rows]], dtype=int)


def _oracle(grasps: pa.Table, scene: Scene, per_object: int, rng: np.random.Generator) -> list[Choice]:
    """``per_object`` of each object's robust scene grasps (or its valid ones when none is robust), drawn at random."""
    instance = grasps.column("instance").to_numpy()
    robust = grasps.column("robust").to_numpy(zero_copy_only=False)
    out = []
    for k, p in enumerate(scene.objects):
        rows = np.flatnonzero((instance == p.instance) & robust)
        if not len(rows):
            rows = np.flatnonzero(instance == p.instance)
        for row in rng.permutation(rows)[:per_object]:
            g = grasps.slice(int(row), 1).to_pylist()[0]
            out.append(Choice(k, int(g["type_index"]), 1.0, np.array(g["point"]), np.array(g["wrist_pos"]),
                              np.array(g["wrist_quat"])))
    return out


def _random(hand: HandSpec, seen: _Observation, per_object: int, rng: np.random.Generator) -> list[Choice]:
    """Per object, ``per_object`` random candidates at random points of it (see the module docstring)."""
    owner = seen.object_of(np.arange(len(seen.points)))
    out = []
    for k in range(len(seen.instances)):
        rows = np.flatnonzero(owner == k)
        if not len(rows):
            continue
        picked = rng.choice(rows, size=per_object, replace=len(rows) < per_object)
        scores = rng.uniform(size=per_object)
        for row, score in sorted(zip(picked, scores), key=lambda x: -x[1]):
            t = int(rng.integers(len(hand.grasp_types)))
            rot = approach_frames(seen.normals[row][None], np.array([rng.uniform(0, 2 * math.pi)]))  # (1, 1, 3, 3)
            depth = np.array([rng.uniform(*RANDOM_DEPTH_M)])
            point = seen.points[row].astype(float)
            wrist = wrist_positions(point[None], rot, depth, hand.grasp_centre_of(hand.grasp_types[t].name))[0, 0, 0]
            out.append(Choice(k, t, float(score), point, wrist, matrix_to_quat(rot[0, 0])))
    return out


def _predictor(config: EvaluateConfig, inputs: Inputs) -> Any:
    if "model" not in inputs or "model" not in config.methods:
        return None
    from graspforge.model.predict import Predictor

    return Predictor.from_artifact(inputs["model"], device=config.device)


def _model(predictor: Any, seen: _Observation, config: EvaluateConfig, mu: float, optimise: bool) -> list[Choice]:
    """The model's ``per_object`` best-scored grasps of each object."""
    grasps = predictor.predict(seen.points.astype(np.float32), seen.cam_to_world, mu=mu, top_k=config.top_k,
                               optimise=optimise)
    owner = seen.object_of(np.array([g.point_row for g in grasps], dtype=int)) if grasps else np.zeros(0, int)
    return best_per_object(grasps, owner, config.per_object)


def best_per_object(grasps: list[Any], owner: np.ndarray, per_object: int) -> list[Choice]:
    """Each object's ``per_object`` highest-scored grasps, by object then score (a grasp belongs to the
    object its point lies on: ``owner`` (G,) object index per grasp, -1 for table/background, dropped)."""
    out, taken = [], {}
    for g, k in sorted(zip(grasps, owner), key=lambda x: -float(x[0].score)):
        if k < 0 or taken.get(k, 0) >= per_object:
            continue
        taken[k] = taken.get(k, 0) + 1
        out.append(Choice(int(k), int(g.type_index), float(g.score), np.asarray(g.point, dtype=float),
                          np.asarray(g.wrist_pos, dtype=float), np.asarray(g.wrist_quat, dtype=float)))
    return sorted(out, key=lambda c: c.object_index)


def _columns(rows: list[dict[str, Any]], schema: pa.Schema) -> dict[str, Any]:
    out = {}
    for f in schema:
        values = [r[f.name] for r in rows]
        if hasattr(f.type, "list_size"):
            flat = np.asarray(values, dtype=np.float32).reshape(-1)
            values = pa.FixedSizeListArray.from_arrays(pa.array(flat, type=pa.float32()), f.type.list_size)
        out[f.name] = values
    return out


def _save_png(path: Path, image: np.ndarray) -> None:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path, optimize=False)


def _pct(m: dict[str, Any]) -> str:
    if m["value"] is None:
        return "–"
    ci = m["ci95"]
    return f"{100 * m['value']:.1f} [{100 * ci[0]:.0f}–{100 * ci[1]:.0f}]" if ci else f"{100 * m['value']:.1f}"


def _frac(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.1f}"


def _num(v: float | None) -> str:
    return "–" if v is None else f"{v:.2f}"

"""Stage ``evaluate``: the simulated clutter benchmark (paper §VI-B/C, Tables II–IV; docs/evaluate.md).

Inputs: a ``collide`` artifact (``grasps``: the scenes' surviving dataset grasps, the oracle), its
``scene-build`` scenes and their ``objects``, optionally a ``render`` artifact (``views``: the one
view the methods see) and a ``train`` artifact (``model``). Units are the test split's scenes. Per
scene and method variant, the ``parallel`` protocol gives each object its ``per_object``
best-scored grasps (a grasp belongs to the object its point lies on) and executes every grasp in
the whole scene (``graspforge.sim.execute``) from a restored scene; the ``sequential`` protocol
executes the best grasp, removes the lifted object, re-renders the view without it
(``graspforge.scene.capture``) and ranks again, until the scene is clear or ``max_failures``
consecutive failures. Methods:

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

from graspforge import metrics, tracking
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
from graspforge.config import identity_dict
from graspforge.errors import InvalidInputError, RegressionError
from graspforge.evaluation_report import delta_text, interval_text, p_text, write_report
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
#: The paper's Table III (simulation, per grasp type in the hand's order: parallel extension, pen
#: pinch, palmar pinch, precision sphere, medium wrap): (Int cm^3, SR %, CR %) per variant.
PAPER_TABLE_III = {
    "w/o G.O. mu=0.1": ((6.40, 5.44, 5.52, 7.06, 6.85), (68.1, 29.2, 45.7, 79.6, 69.7),
                        (78.7, 31.6, 57.8, 89.5, 82.6)),
    "with G.O. mu=0.1": ((10.0, 8.28, 9.74, 9.81, 7.99), (79.1, 49.8, 58.3, 85.5, 78.4),
                         (85.3, 57.8, 67.6, 91.3, 86.7)),
    "with G.O. mu=0.5": ((11.1, 8.49, 9.08, 8.33, 7.44), (74.4, 43.6, 52.8, 80.3, 72.9),
                         (78.2, 49.5, 58.7, 84.7, 79.4)),
}
#: The paper's Table IV (the real robot, sequential protocol): SR %, CR %, SR(FG) %, CR(FG) %.
PAPER_TABLE_IV = {"HGC-Net": (57.8, 63.2, 21.9, 24.8), "ours mu=0.1": (70.1, 79.2, 29.6, 32.3),
                  "ours mu=0.5": (61.5, 65.3, 49.2, 56.3)}
#: The execution protocols (docs/evaluate.md): every object's grasps from the restored scene, or one at a time.
PROTOCOLS = ("parallel", "sequential")
#: Why a sequential scene ended: every object lifted, ``max_failures`` consecutive failures, no grasp left.
STOPS = ("clear", "failures", "no_grasp")
#: Why a failed oracle grasp failed (``_SceneRun.diagnose``, re-run on the object alone on the table): it
#: succeeds alone (``neighbours``); alone with the hand placed at the wrist pose, no approach (``approach``);
#: so and the object held where it settled while the fingers close, as simulate holds it (``closing``: the
#: free object is pushed away); fails even so, with no contact at closure (``table``: simulate has no table)
#: or dropped or slipped in the lift (``lift``: simulate holds and shakes, evaluate lifts), or unstable physics.
DIAGNOSES = ("neighbours", "approach", "closing", "table", "lift", "unstable_physics")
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
    protocols: list[str] = field(default_factory=lambda: ["parallel"], metadata={
        "help": "Execution protocols: parallel (each object's per_object best grasps, each from the restored "
                "scene: Tables II, III) and/or sequential (the real-robot protocol, Table IV: the best grasp, the "
                "lifted object removed, the view re-rendered, predict again until the scene is clear or "
                "max_failures consecutive failures; variants labelled 'seq ...')."})
    max_failures: int = field(default=3, metadata={
        "help": "Sequential protocol: a scene ends after this many consecutive failed attempts (paper: 3)."})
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
    mlflow: str = field(default="", metadata={
        "identity": False, "help": "MLflow tracking URI (e.g. http://host:5000): log every summary metric and the git "
                                   "commit (needs the mlflow extra)."})
    protocol: Protocol = field(default_factory=Protocol, metadata={
        "help": "Physics and closing-control constants (--set protocol.phases.close_ramp_s=0.3 ...)."})
    execution: Execution = field(default_factory=Execution, metadata={
        "help": "Pre-grasp, approach and lift constants (--set execution.lift_m=0.22 ...)."})

    def __post_init__(self) -> None:
        unknown = sorted(set(self.methods) - {"oracle", "random", "model"})
        if unknown or not self.methods:
            raise ValueError(f"methods: unknown {unknown} (oracle, random, model)")
        bad = sorted(set(self.protocols) - set(PROTOCOLS))
        if bad or not self.protocols or len(set(self.protocols)) < len(self.protocols):
            raise ValueError(f"protocols: {self.protocols} (distinct, of {', '.join(PROTOCOLS)})")
        if min(self.per_object, self.top_k, self.n_boot, self.max_failures) < 1 or self.pictures < 0:
            raise ValueError("per_object, top_k, n_boot and max_failures must be >= 1, pictures >= 0")
        if self.max_drop < 0:
            raise ValueError(f"max_drop must be >= 0, got {self.max_drop}")

    def variants(self) -> list[Variant]:
        """Every variant run, in report order: the parallel protocol's, then the sequential one's."""
        out = [(m, m, None, False) for m in self.methods if m != "model"]
        if "model" in self.methods and self.model:
            out += [(f"{'model+go' if go else 'model'} mu={mu:g}", "model+go" if go else "model", mu, go)
                    for go in self.optimise for mu in self.mu]
        return [Variant(label if p == "parallel" else f"seq {label}", method, mu, go, p)
                for p in PROTOCOLS if p in self.protocols for label, method, mu, go in out]


@dataclass(frozen=True)
class Variant:
    """One evaluated variant: its ``label``, ``method`` (oracle, random, model, model+go), the model's
    ``mu`` (None for the baselines), grasp optimisation ``go`` and the execution ``protocol``."""

    label: str
    method: str
    mu: float | None
    go: bool
    protocol: str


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
    #: 2: a pipeline's model input turns the model methods on (1 ran the baselines only);
    #: 3: the sequential protocol, attempts and timings tables version 2;
    #: 4: the oracle's failures diagnosed, the object's displacement recorded (attempts version 3);
    #: 5: 95 % intervals of the per-type SR and CR; 6: the failure reason ``slipped``; 7: the score-vs-success
    #: plot draws a variant of one score as one point; 8: every variant against random, paired over scenes
    #: (``vs_random``); 9: the model's predict keeps K grasps after pose-NMS (candidate growth) and its
    #: optimisation returns each grasp's lowest-loss pose (the model rows change); 10: the protocol's
    #: physics (simulate code_version 4): no-slip solver and rolling friction in the executed grasps too.
    code_version = 10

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
        tracking.require(config.mlflow)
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
        run = _SceneRun(config, inputs, unit, seed, out)
        rng = np.random.default_rng(seed)
        for variant in config.variants():
            if variant.protocol == "parallel":
                run.parallel(variant, rng)
            else:
                run.sequential(variant, rng)
        write_table(out / ATTEMPTS_DIR / f"{unit}.parquet", _columns(run.rows, ATTEMPTS_TABLE), ATTEMPTS_TABLE)
        write_table(out / TIMINGS_DIR / f"{unit}.parquet", _columns(run.timings, TIMINGS_TABLE), TIMINGS_TABLE)
        return {"scenes": 1, "attempts": len(run.rows), "successes": int(sum(r["success"] for r in run.rows))}

    def finalize(self, config: EvaluateConfig, inputs: Inputs, units: dict[str, UnitRecord],
                 out: Path) -> FinalizeResult:
        import pyarrow.parquet as pq

        attempts = pa.concat_tables([pq.read_table(out / ATTEMPTS_DIR / f"{u}.parquet") for u in sorted(units)])
        timings = pa.concat_tables([pq.read_table(out / TIMINGS_DIR / f"{u}.parquet") for u in sorted(units)])
        hand = load_hand(config.hand)
        summary: dict[str, Any] = {}
        variants = config.variants()

        def rows(table: pa.Table, label: str) -> pa.Table:
            return table.filter(pa.compute.equal(table.column("variant"), label))

        for v in variants:
            a, t = rows(attempts, v.label), rows(timings, v.label)
            m = metrics.summarise(a, t, n_boot=config.n_boot, seed=config.seed, type_names=hand.grasp_type_names)
            m["tc_s"] = float(np.mean(t.column("inference_s").to_numpy()))
            m["device"] = t.column("device")[0].as_py()
            m["protocol"] = v.protocol
            if v.method == "oracle":
                causes = a.filter(pa.compute.invert(a.column("success"))).column("diagnosis").to_pylist()
                m["diagnoses"] = {cause: causes.count(cause) for cause in DIAGNOSES}
            if v.protocol == "sequential":
                stops = t.column("stop").to_pylist()
                m["stops"] = {stop: stops.count(stop) for stop in STOPS}
                m["predictions"] = int(sum(t.column("predictions").to_pylist()))
            baseline = next((b for b in variants if b.method == "random" and b.protocol == v.protocol), None)
            if baseline is not None and v.method != "random":
                m["vs_random"] = metrics.difference(a, rows(attempts, baseline.label), t, n_boot=config.n_boot,
                                                    seed=config.seed)
            summary[v.label] = m
        (out / SUMMARY_FILE).write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
        if config.mlflow:
            tracking.log_run(config.mlflow, self.name, out.name, identity_dict(config),
                             tracking.flatten(summary, expand_lists=True))
        write_report(out / REPORT_FILE, out / REPORT_DIR, summary, attempts, hand.grasp_type_names,
                     {"II": PAPER_TABLE_II, "III": PAPER_TABLE_III, "IV": PAPER_TABLE_IV})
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
        parallel = {k: m for k, m in variants.items() if m.get("protocol", "parallel") == "parallel"}
        sequential = {k: m for k, m in variants.items() if m.get("protocol") == "sequential"}
        out = []
        if parallel:
            t2 = Table("method", "Int (cm³)", "SR %", "CR %", "SR(FG) %", "CR(FG) %", "TC (s)", "failures",
                       title="Table II layout, parallel protocol (95 % bootstrap interval over scenes)",
                       title_justify="left", box=None)
            for label, m in parallel.items():
                t2.add_row(label, _num(m["int_cm3"]), _pct(m["sr"]), _pct(m["cr"]), _pct(m["sr_fg"]),
                           _pct(m["cr_fg"]), f"{m['tc_s']:.3f} ({m['device']})", _failures(m["failures"]))
            for label, (sr, cr, int_cm3, tc) in PAPER_TABLE_II.items():
                t2.add_row(f"[dim]{label} (published)[/dim]", f"{int_cm3:.2f}", f"{sr:.1f}", f"{cr:.1f}", "", "",
                           f"{tc:g}", "")
            names = stored.get("types", [])
            t3 = Table("variant", "", *names, title="Table III layout (per grasp type, 95 % bootstrap interval "
                       "over scenes)", title_justify="left", box=None)
            for label, m in parallel.items():
                per = m["per_type"]
                t3.add_row(label, "Int (cm³)", *(_num(per[n]["int_cm3"]) for n in names))
                t3.add_row("", "SR %", *(_pct({"value": per[n]["sr"], "ci95": per[n].get("sr_ci95")}) for n in names))
                t3.add_row("", "CR %", *(_pct({"value": per[n]["cr"], "ci95": per[n].get("cr_ci95")}) for n in names))
            if len(names) == len(next(iter(PAPER_TABLE_III.values()))[0]):
                for label, rows in PAPER_TABLE_III.items():
                    for metric, values in zip(("Int (cm³)", "SR %", "CR %"), rows):
                        t3.add_row(f"[dim]{label} (published)[/dim]" if metric.startswith("Int") else "",
                                   f"[dim]{metric}[/dim]", *(f"[dim]{x:g}[/dim]" for x in values))
            out += [t2, t3]
        compared = {k: m for k, m in variants.items() if "vs_random" in m}
        if compared:
            t6 = Table("variant", "protocol", "ΔSR (points)", "P(not better)", "ΔCR (points)", "P(not better)",
                       title="Against the random baseline, paired over the same resampled scenes (95 % interval)",
                       title_justify="left", box=None)
            for label, m in compared.items():
                d = m["vs_random"]
                t6.add_row(label, m["protocol"], delta_text(d["sr"]), p_text(d["sr"]), delta_text(d["cr"]),
                           p_text(d["cr"]))
            out.append(t6)
        oracles = {k: m for k, m in variants.items() if "diagnoses" in m}
        if oracles:
            t5 = Table("oracle variant", "failures", *DIAGNOSES, title="The oracle's failures by cause (re-run on "
                       "the object alone; docs/evaluate.md)", title_justify="left", box=None)
            for label, m in oracles.items():
                t5.add_row(label, str(sum(m["diagnoses"].values())), *(str(m["diagnoses"][d]) for d in DIAGNOSES))
            out.append(t5)
        if sequential:
            t4 = Table("method", "SR %", "CR %", "SR(FG) %", "CR(FG) %", "attempts", "scenes ended: clear / "
                       "failures / no grasp", "TC (s)", title="Table IV layout, sequential protocol (95 % bootstrap "
                       "interval over scenes)", title_justify="left", box=None)
            for label, m in sequential.items():
                stops = m["stops"]
                t4.add_row(label, _pct(m["sr"]), _pct(m["cr"]), _pct(m["sr_fg"]), _pct(m["cr_fg"]),
                           str(m["attempts"]), f"{stops['clear']} / {stops['failures']} / {stops['no_grasp']}",
                           f"{m['tc_s']:.3f} ({m['device']})")
            for label, (sr, cr, sr_fg, cr_fg) in PAPER_TABLE_IV.items():
                t4.add_row(f"[dim]{label} (published, real robot)[/dim]", f"{sr:.1f}", f"{cr:.1f}", f"{sr_fg:.1f}",
                           f"{cr_fg:.1f}", "", "", "")
            out.append(t4)
        return Group(*out)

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


@dataclass(frozen=True)
class _Observation:
    """What the methods see of a scene: ``points`` (N, 3) float32 m and ``normals`` (N, 3) world frame,
    ``labels`` (N,) segmentation labels, ``cam_to_world`` (4, 4) of the view (None: the objects'
    surface samples posed in the scene, without views), ``instances`` (O,) each object's label."""

    points: np.ndarray
    normals: np.ndarray
    labels: np.ndarray
    cam_to_world: np.ndarray | None
    instances: np.ndarray

    def object_of(self, rows: np.ndarray) -> np.ndarray:
        """(n,) int: the object index of each point row, -1 for table and background."""
        lookup = {int(i): k for k, i in enumerate(self.instances)}
        return np.array([lookup.get(int(v), -1) for v in self.labels[rows]], dtype=int)


class _SceneRun:
    """One scene's evaluation: the scene (less its lifted objects) in MuJoCo, what the methods see of
    it, and the rows of every attempt and inference time."""

    def __init__(self, config: EvaluateConfig, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> None:
        self.config, self.seed, self.out = config, seed, out
        self.hand = load_hand(config.hand)
        self.scene = scene = ScenesReader(inputs["scenes"]).scene(unit)
        objects = ObjectsReader(inputs["objects"])
        self.records = [objects.object(p.object_id) for p in scene.objects]
        self.placed = [PlacedObject(SimObject.from_record(r), p.position, p.quat)
                       for r, p in zip(self.records, scene.objects)]
        self.grasps = SceneGraspsReader(inputs["grasps"]).grasps(unit)
        self.predictor = _predictor(config, inputs)
        self.instances = np.array([p.instance for p in scene.objects], dtype=int)
        self.views = None
        if "views" in inputs:
            from graspforge.artifacts.views import ViewsReader

            self.views = ViewsReader(inputs["views"])
        self._executors: dict[tuple[Any, ...], SceneExecutor] = {}
        self._seen: dict[tuple[int, ...], _Observation] = {}
        self.rows: list[dict[str, Any]] = []
        self.timings: list[dict[str, Any]] = []
        self.pictures = {"good": 0, "failed": 0}

    # --- the protocols -------------------------------------------------------------------------

    def parallel(self, variant: Variant, rng: np.random.Generator) -> None:
        """Each object's ``per_object`` best grasps, each executed from the restored whole scene."""
        present = tuple(range(len(self.scene.objects)))
        seen = self.observation(present)
        start = time.perf_counter()
        if variant.method == "oracle":
            choices = _oracle(self.grasps, self.scene, self.config.per_object, rng)
        elif variant.method == "random":
            choices = _random(self.hand, seen, self.config.per_object, rng)
        else:
            choices = _model(self.predictor, seen, self.config, variant.mu, variant.go)
        self._timing(variant, [time.perf_counter() - start], "")
        ranks: dict[int, int] = {}
        for c in choices:
            ranks[c.object_index] = ranks.get(c.object_index, -1) + 1
            self.execute(variant, c, present, 0, ranks[c.object_index])

    def sequential(self, variant: Variant, rng: np.random.Generator) -> None:
        """Round by round: rank the grasps on the objects still present, execute the best; a lifted
        object leaves the scene and the next round sees the view re-rendered without it; after a
        failure the scene is restored (unchanged, so is the view and the ranking) and the next-best
        grasp goes; the scene ends when clear, after ``max_failures`` consecutive failures, or when
        the ranking has no grasp left."""
        present, times, stop, n_round = tuple(range(len(self.scene.objects))), [], "clear", 0
        while present and stop == "clear":
            seen = self.observation(present)
            start = time.perf_counter()
            ranked = self._ranked(variant, seen, present, rng)
            times.append(time.perf_counter() - start)
            for rank, choice in enumerate(ranked[:self.config.max_failures]):
                if self.execute(variant, choice, present, n_round, rank).success:
                    present = tuple(k for k in present if k != choice.object_index)
                    break
            else:
                stop = "failures" if len(ranked) >= self.config.max_failures else "no_grasp"
            n_round += 1
        self._timing(variant, times, stop)

    def _ranked(self, variant: Variant, seen: _Observation, present: tuple[int, ...],
                rng: np.random.Generator) -> list[Choice]:
        """The grasps on the ``present`` objects, best first (oracle: in a random order)."""
        if variant.method == "oracle":
            choices = [c for k in present for c in _oracle_grasps(self.grasps, self.scene, k)]
            return [choices[i] for i in rng.permutation(len(choices))]
        if variant.method == "random":
            rows = np.flatnonzero(np.isin(seen.object_of(np.arange(len(seen.points))), present))
            if not len(rows):
                return []
            n = self.config.max_failures
            return _random_at(self.hand, seen, rng.choice(rows, size=n, replace=len(rows) < n), rng)
        grasps = self.predictor.predict(seen.points, seen.cam_to_world, mu=variant.mu, top_k=self.config.top_k,
                                        optimise=variant.go)
        owner = seen.object_of(np.array([g.point_row for g in grasps], dtype=int)) if grasps else np.zeros(0, int)
        return [_choice(g, k) for g, k in sorted(zip(grasps, owner), key=lambda x: -float(x[0].score))
                if k in present]

    # --- the scene -----------------------------------------------------------------------------

    def executor(self, present: tuple[int, ...]) -> SceneExecutor:
        """The scene with only the objects ``present`` (indices into its placements) in MuJoCo."""
        if present not in self._executors:
            self._executors[present] = SceneExecutor(self.hand, [self.placed[k] for k in present],
                                                     self.scene.table_size_m, self.config.protocol,
                                                     self.config.execution)
        return self._executors[present]

    def observation(self, present: tuple[int, ...]) -> _Observation:
        """What the methods see of the scene with only the objects ``present``: the whole scene's view
        as rendered, or the view re-rendered without the others (without views: surface samples)."""
        if present not in self._seen:
            if self.views is None:
                self._seen[present] = self._samples(present)
            elif len(present) == len(self.scene.objects):
                cloud = self.views.cloud(self.scene.scene_id, self.config.view)
                self._seen[present] = _Observation(cloud.points, cloud.normals, cloud.labels.astype(int),
                                                   self.views.cam_to_world(self.scene.scene_id, self.config.view),
                                                   self.instances)
            else:
                self._seen[present] = self._recapture(present)
        return self._seen[present]

    def _samples(self, present: tuple[int, ...]) -> _Observation:
        pts, nrm, lab = [], [], []
        for k in present:
            p, r = self.scene.objects[k], self.records[k]
            rot = p.matrix[:3, :3]
            pts.append(r.surface_points @ rot.T + p.position)
            nrm.append(r.surface_normals @ rot.T)
            lab.append(np.full(len(r.surface_points), p.instance))
        return _Observation(np.concatenate(pts).astype(np.float32), np.concatenate(nrm), np.concatenate(lab), None,
                            self.instances)

    def _recapture(self, present: tuple[int, ...]) -> _Observation:
        """The view re-rendered and re-captured (``graspforge.scene.capture``, the render artifact's
        settings) with only the objects ``present``; its random draws depend on the scene's seed and
        the set of objects present only."""
        from graspforge.scene.camera import Viewpoint
        from graspforge.scene.capture import CaptureSettings, capture
        from graspforge.scene.cloud import MeshSurface
        from graspforge.scene.rgbd import SceneRenderer, scene_model

        row = self.views.view(self.scene.scene_id, self.config.view)
        viewpoint = Viewpoint(np.array(row["eye_m"]), np.array(row["target_m"]), row["radius_m"],
                              row["elevation_deg"], row["azimuth_deg"], row["roll_deg"],
                              np.array(row["cam_to_world"]).reshape(4, 4))
        settings = CaptureSettings.from_render_params(self.views.artifact.params)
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
        return _Observation(shot.points.astype(np.float32), shot.normals.astype(np.float32),
                            shot.labels.astype(int), viewpoint.cam_to_world, self.instances)

    # --- attempts ------------------------------------------------------------------------------

    def execute(self, variant: Variant, c: Choice, present: tuple[int, ...], n_round: int, rank: int) -> Any:
        """Execute ``c`` in the scene with the objects ``present``; record its row (and maybe a picture)."""
        executor, target = self.executor(present), present.index(c.object_index)
        grasp_type = self.hand.grasp_types[c.type_index].name
        cpu = time.process_time()
        r = executor.attempt(target, grasp_type, c.wrist_pos, c.wrist_quat)
        cpu = time.process_time() - cpu
        box = self.records[c.object_index].affordance
        inside = bool(box is not None and len(r.contacts_object)
                      and box.contains(r.contacts_object.mean(axis=0)[None])[0])
        placement = self.scene.objects[c.object_index]
        self.rows.append({
            "method": variant.method, "mu": variant.mu, "variant": variant.label, "protocol": variant.protocol,
            "scene_id": self.scene.scene_id, "round": n_round, "object_index": c.object_index,
            "instance": placement.instance, "object_id": placement.object_id, "rank": rank,
            "type_index": c.type_index, "grasp_type": grasp_type, "score": c.score, "point": c.point,
            "wrist_pos": c.wrist_pos, "wrist_quat": c.wrist_quat, "success": r.success,
            "failure_reason": r.failure_reason, "lifted_m": r.lifted_m, "approach_error_m": r.approach_error_m,
            "moved_approach_m": r.moved_approach_m, "moved_closure_m": r.moved_closure_m,
            "n_contacts": r.n_contacts, "interpenetration_cm3": r.interpenetration_cm3,
            "has_affordance": box is not None, "in_affordance": inside, "steps": r.steps, "sim_cpu_s": cpu})
        self.rows[-1]["diagnosis"] = self.diagnose(c, present, grasp_type) if variant.method == "oracle" and \
            not r.success else ""
        kind = "good" if r.success else "failed"
        if self.pictures[kind] < self.config.pictures:
            image = executor.picture(target, grasp_type, c.wrist_pos, c.wrist_quat)
            caption = (f"{variant.label}: {placement.object_id} (orange), {grasp_type}, "
                       f"{'lifted' if r.success else r.failure_reason}")
            _save_png(self.out / REPORT_DIR / f"{self.scene.scene_id}_{kind}{self.pictures[kind]}.png", image,
                      caption)
            self.pictures[kind] += 1
        return r

    def diagnose(self, c: Choice, present: tuple[int, ...], grasp_type: str) -> str:
        """Why a failed oracle grasp (a dataset grasp that simulate found robust on the object alone)
        failed here, by re-running it on the object alone (``DIAGNOSES``, docs/evaluate.md)."""
        k = c.object_index
        if present != (k,) and self.executor((k,)).attempt(0, grasp_type, c.wrist_pos, c.wrist_quat).success:
            return "neighbours"
        if ("direct", k) not in self._executors:
            self._executors[("direct", k)] = SceneExecutor(
                self.hand, [self.placed[k]], self.scene.table_size_m, self.config.protocol,
                dataclasses.replace(self.config.execution, pregrasp_m=0.0), welds=True)
        direct = self._executors[("direct", k)]
        if direct.attempt(0, grasp_type, c.wrist_pos, c.wrist_quat).success:
            return "approach"
        held = direct.attempt(0, grasp_type, c.wrist_pos, c.wrist_quat, hold_target=True)
        if held.success:
            return "closing"
        return {"no_contact": "table", "dropped": "lift", "slipped": "lift"}.get(held.failure_reason,
                                                                                 held.failure_reason)

    def _timing(self, variant: Variant, times: list[float], stop: str) -> None:
        self.timings.append({
            "variant": variant.label, "scene_id": self.scene.scene_id, "n_objects": len(self.scene.objects),
            "n_affordance_objects": sum(r.affordance is not None for r in self.records),
            "inference_s": float(np.mean(times)) if times else 0.0, "predictions": len(times), "stop": stop,
            "device": self.config.device if variant.method.startswith("model") else "cpu"})


def _oracle_grasps(grasps: pa.Table, scene: Scene, k: int) -> list[Choice]:
    """Object ``k``'s robust scene grasps (its valid ones when none is robust), in the table's order."""
    instance = grasps.column("instance").to_numpy()
    robust = grasps.column("robust").to_numpy(zero_copy_only=False)
    rows = np.flatnonzero((instance == scene.objects[k].instance) & robust)
    if not len(rows):
        rows = np.flatnonzero(instance == scene.objects[k].instance)
    out = []
    for g in grasps.take(rows).to_pylist():
        out.append(Choice(k, int(g["type_index"]), 1.0, np.array(g["point"]), np.array(g["wrist_pos"]),
                          np.array(g["wrist_quat"])))
    return out


def _oracle(grasps: pa.Table, scene: Scene, per_object: int, rng: np.random.Generator) -> list[Choice]:
    """``per_object`` of each object's robust scene grasps (or its valid ones when none is robust), drawn at random."""
    out = []
    for k in range(len(scene.objects)):
        choices = _oracle_grasps(grasps, scene, k)
        out += [choices[i] for i in rng.permutation(len(choices))[:per_object]]
    return out


def _random(hand: HandSpec, seen: _Observation, per_object: int, rng: np.random.Generator) -> list[Choice]:
    """Per object, ``per_object`` random candidates at random points of it (see the module docstring)."""
    owner = seen.object_of(np.arange(len(seen.points)))
    out = []
    for k in range(len(seen.instances)):
        rows = np.flatnonzero(owner == k)
        if len(rows):
            out += _random_at(hand, seen, rng.choice(rows, size=per_object, replace=len(rows) < per_object), rng)
    return out


def _random_at(hand: HandSpec, seen: _Observation, rows: np.ndarray, rng: np.random.Generator) -> list[Choice]:
    """A random candidate at each observed point ``rows`` (see the module docstring), best (uniform) score first."""
    owner = seen.object_of(rows)
    scores = rng.uniform(size=len(rows))
    out = []
    for i in sorted(range(len(rows)), key=lambda i: -scores[i]):
        row = rows[i]
        t = int(rng.integers(len(hand.grasp_types)))
        rot = approach_frames(seen.normals[row][None], np.array([rng.uniform(0, 2 * math.pi)]))  # (1, 1, 3, 3)
        depth = np.array([rng.uniform(*RANDOM_DEPTH_M)])
        point = seen.points[row].astype(float)
        wrist = wrist_positions(point[None], rot, depth, hand.grasp_centre_of(hand.grasp_types[t].name))[0, 0, 0]
        out.append(Choice(int(owner[i]), t, float(scores[i]), point, wrist, matrix_to_quat(rot[0, 0])))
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
        out.append(_choice(g, k))
    return sorted(out, key=lambda c: c.object_index)


def _choice(g: Any, k: int) -> Choice:
    """A predicted grasp ``g`` of object ``k`` as a Choice."""
    return Choice(int(k), int(g.type_index), float(g.score), np.asarray(g.point, dtype=float),
                  np.asarray(g.wrist_pos, dtype=float), np.asarray(g.wrist_quat, dtype=float))


def _columns(rows: list[dict[str, Any]], schema: pa.Schema) -> dict[str, Any]:
    out = {}
    for f in schema:
        values = [r[f.name] for r in rows]
        if hasattr(f.type, "list_size"):
            flat = np.asarray(values, dtype=np.float32).reshape(-1)
            values = pa.FixedSizeListArray.from_arrays(pa.array(flat, type=pa.float32()), f.type.list_size)
        out[f.name] = values
    return out


def _save_png(path: Path, image: np.ndarray, caption: str) -> None:
    """``image`` (H, W, 3) uint8 with ``caption`` written on a white band over its top."""
    from PIL import Image, ImageDraw

    path.parent.mkdir(parents=True, exist_ok=True)
    picture = Image.fromarray(image)
    draw = ImageDraw.Draw(picture)
    draw.rectangle([0, 0, picture.width, 16], fill="white")
    draw.text((4, 2), caption, fill="black")
    picture.save(path, optimize=False)


def _pct(m: dict[str, Any]) -> str:
    return interval_text(m, ".1f", ".0f", "–")


def _failures(failures: dict[str, int]) -> str:
    return ", ".join(f"{reason} {n}" for reason, n in sorted(failures.items())) or "–"


def _num(v: float | None) -> str:
    return "–" if v is None else f"{v:.2f}"

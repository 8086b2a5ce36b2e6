"""Stage ``evaluate``: the simulated clutter benchmark (paper §VI-B/C, Tables II–IV; docs/evaluate.md).

Inputs: a ``collide`` artifact (``grasps``: the scenes' surviving dataset grasps, the oracle), its
``scene-build`` scenes and their ``objects``, optionally a ``render`` artifact (``views``: the view the
methods see), a ``label`` artifact of those views (``labels``: the learning ceiling) and a ``train``
artifact (``model``). Units are the test split's scenes; each runs ``graspforge.evaluation.scene_run``.
Outputs: ``graspforge.artifacts.evaluation`` (attempts, scene runs, summary.json, report.md + PNGs, and
the timings under ``measurements/``).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from graspforge.artifacts.base import table_version, write_table
from graspforge.artifacts.evaluation import (
    ATTEMPTS_DIR,
    ATTEMPTS_TABLE,
    REPORT_DIR,
    REPORT_FILE,
    SCENE_RUNS_DIR,
    SCENE_RUNS_TABLE,
    SUMMARY_FILE,
    TIMINGS_DIR,
    TIMINGS_FILE,
    TIMINGS_TABLE,
    EvaluationReader,
    columns,
)
from graspforge.artifacts.scene_grasps import SceneGraspsReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.core.config import identity_dict
from graspforge.core.errors import InvalidInputError, RegressionError
from graspforge.evaluation.inputs import planned_attempt_slots, scene_attempt_slots
from graspforge.evaluation.methods import METHODS
from graspforge.evaluation.report import write_report
from graspforge.evaluation.scene_run import RunSettings, Variant
from graspforge.evaluation.summary import PAPER_TABLES, gate, summarise, timing_summary
from graspforge.evaluation.tables import headline_table, summary_tables
from graspforge.hand import load_hand
from graspforge.sim import Protocol
from graspforge.sim.execute import Execution
from graspforge.stages.base import FinalizeResult, Inputs, Stage, Upstream, inherit_inputs
from graspforge.store import tracking
from graspforge.store.workspace import UnitRecord, Workspace

#: The execution protocols (docs/evaluate.md): every object's grasps from the restored scene, or one at a time.
PROTOCOLS = ("parallel", "sequential")
#: Optional inputs a pipeline names, with the stage that makes them: each switches a method on.
OPTIONAL_INPUTS = (("views", "render"), ("labels", "label"), ("model", "train"))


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
                                   "(random then draws on the objects' surface samples; labels and model need it)."})
    labels: str = field(default="", metadata={
        "identity": False, "help": "The label artifact of those views: the labels method (the learning ceiling)."})
    model: str = field(default="", metadata={
        "identity": False, "help": "The train artifact of the model to evaluate; empty: no model."})
    hand: str = field(default="hit_dlr2", metadata={"help": "The hand (spec name or YAML path)."})
    split: str = field(default="test", metadata={"help": "Scenes of this split are evaluated."})
    view: int = field(default=0, metadata={"help": "The view of each scene the methods see."})
    methods: list[str] = field(default_factory=lambda: list(METHODS), metadata={
        "help": "Methods run on the same scenes: oracle, labels (with --labels), random, model (with --model)."})
    mu: list[float] = field(default_factory=lambda: [0.0, 0.1, 0.5], metadata={
        "help": "The model's affordance weights mu (score = mu s_affordance + (1 - mu) s_graspness); "
                "0 without optimisation is the HGC-Net-like baseline. The labels rank with mu 0."})
    optimise: list[bool] = field(default_factory=lambda: [False, True], metadata={
        "help": "The model without (false) and/or with (true) grasp optimisation."})
    execute_theta: bool = field(default=False, metadata={
        "help": "Close the fingers toward the predicted joint angles (labels, model), then press toward the "
                "type's close pose; false: every method closes from the open toward the close pose."})
    protocols: list[str] = field(default_factory=lambda: ["parallel"], metadata={
        "help": "Execution protocols: parallel (each object's per_object best grasps, each from the restored "
                "scene: Tables II, III) and/or sequential (Table IV: the best grasp, the lifted object removed, "
                "the view re-rendered, until the scene is clear or max_failures consecutive failures)."})
    max_failures: int = field(default=3, metadata={
        "help": "Sequential protocol: a scene ends after this many consecutive failed attempts (paper: 3)."})
    per_object: int = field(default=2, metadata={"help": "Grasps executed per object (its highest-scored)."})
    top_k: int = field(default=50, metadata={"help": "Grasps the model proposes per scene."})
    clear_approach: bool = field(default=True, metadata={"help": "Model, labels: drop proposed grasps whose open "
                                 "hand's approach runs into the observed points or the table (docs/train.md)."})
    device: str = field(default="cpu", metadata={"identity": False, "help": "Torch device of the model."})
    seed: int = field(default=0, metadata={"help": "Seed of the random baseline, the oracle's draw, the bootstrap."})
    n_boot: int = field(default=1000, metadata={"help": "Bootstrap resamples of the scenes (95 % intervals)."})
    pictures: int = field(default=3, metadata={"help": "Rendered good and failed grasps in the report (each)."})
    compare: str = field(default="", metadata={
        "identity": False, "help": "Nightly gate: a reference evaluate artifact; exit 7 when SR or CR regressed."})
    max_drop: float = field(default=2.0, metadata={
        "identity": False, "help": "Gate: SR or CR more than this many points below the reference fails."})
    mlflow: str = field(default="", metadata={"identity": False, "help": "MLflow tracking URI (e.g. "
                        "http://host:5000): log every summary metric and the git commit (needs the mlflow extra)."})
    protocol: Protocol = field(default_factory=Protocol, metadata={
        "help": "Physics and closing-control constants (--set protocol.phases.close_settle_s=0.15 ...)."})
    execution: Execution = field(default_factory=Execution, metadata={
        "help": "Pre-grasp, approach, closing and lift constants (--set execution.lift_s=1.5 ...)."})

    def __post_init__(self) -> None:
        unknown = sorted(set(self.methods) - set(METHODS))
        if unknown or not self.methods:
            raise ValueError(f"methods: unknown {unknown} ({', '.join(METHODS)})")
        bad = sorted(set(self.protocols) - set(PROTOCOLS))
        if bad or not self.protocols or len(set(self.protocols)) < len(self.protocols):
            raise ValueError(f"protocols: {self.protocols} (distinct, of {', '.join(PROTOCOLS)})")
        if min(self.per_object, self.top_k, self.n_boot, self.max_failures) < 1 or self.pictures < 0:
            raise ValueError("per_object, top_k, n_boot and max_failures must be >= 1, pictures >= 0")
        if self.max_drop < 0:
            raise ValueError(f"max_drop must be >= 0, got {self.max_drop}")
        if any(not 0.0 <= mu <= 1.0 for mu in self.mu):
            raise ValueError(f"mu must be in [0, 1], got {self.mu}")

    def variants(self) -> list[Variant]:
        """Every variant run, in report order: the parallel protocol's, then the sequential one's."""
        out = [(m, m, None, False) for m in self.methods if m in ("oracle", "random")]
        if "labels" in self.methods and self.labels:
            out.insert(1 if "oracle" in self.methods else 0, ("labels", "labels", 0.0, False))
        if "model" in self.methods and self.model:
            out += [(f"{'model+go' if go else 'model'} mu={mu:g}", "model+go" if go else "model", mu, go)
                    for go in self.optimise for mu in self.mu]
        # the labels are the rendered view's: a sequential round's re-rendered view has none
        return [Variant(label if p == "parallel" else f"seq {label}", method, mu, go, p)
                for p in PROTOCOLS if p in self.protocols for label, method, mu, go in out
                if p == "parallel" or method != "labels"]

    def run_settings(self) -> RunSettings:
        return RunSettings(view=self.view, device=self.device, per_object=self.per_object, top_k=self.top_k,
                           clear_approach=self.clear_approach, max_failures=self.max_failures, pictures=self.pictures,
                           execute_theta=self.execute_theta, execution=self.execution, protocol=self.protocol)


class EvaluateStage(Stage):
    """Evaluate oracle, labels, random and the model on the test scenes in MuJoCo: SR, CR, Int, TC."""

    name = "evaluate"
    work_item = "attempt slot"
    schema_version = EvaluationReader.schema_version
    config_type = EvaluateConfig
    shardable = True
    #: 14: the wrist weld as stiff as a hand contact (``graspforge.hand.mjspec.WELD_SOLREF``); see CHANGELOG.md.
    code_version = 20

    def bind(self, config: EvaluateConfig, workspace: Workspace, input_ids: dict[str, str]) -> EvaluateConfig:
        # a pipeline's optional inputs (views, labels, model) name the config's references too: they switch methods on
        chosen = {name: f"{stage}:{input_ids[name]}" for name, stage in OPTIONAL_INPUTS
                  if name in input_ids and not getattr(config, name)}
        config = dataclasses.replace(config, **chosen) if chosen else config
        return inherit_inputs(config, workspace, input_ids, (("scenes", "grasps", "scene-build"),
                                                             ("objects", "scenes", "objects")))

    def references(self, config: EvaluateConfig) -> list[str]:
        return [config.compare] if config.compare else []

    def input_refs(self, config: EvaluateConfig) -> dict[str, str]:
        refs = {"grasps": config.grasps, "scenes": config.scenes, "objects": config.objects}
        refs.update({k: getattr(config, k) for k, _ in OPTIONAL_INPUTS if getattr(config, k)})
        return refs

    def input_files(self, config: EvaluateConfig) -> list[Path]:
        return [Path(load_hand(config.hand).source)]

    def validate(self, config: EvaluateConfig, inputs: Inputs) -> None:
        from graspforge.evaluation.inputs import check_inputs

        tracking.require(config.mlflow)
        check_inputs(config, inputs)
        if not self.units(config, inputs):
            raise InvalidInputError(f"{inputs['scenes'].ref}: no {config.split} scene that {inputs['grasps'].ref} "
                                    "holds")

    def work_items(self, config: EvaluateConfig, inputs: Inputs, units: list[str]) -> int:
        """Attempt slots of the scenes ``units`` (fewer attempts run where a method proposes fewer grasps)."""
        return scene_attempt_slots(config, inputs, units)

    def estimate_work(self, config: EvaluateConfig, upstream: Upstream) -> tuple[int, int] | None:
        """The ``split``'s scenes upstream and their attempt slots; the pipeline's inputs switch methods on."""
        named = dataclasses.replace(config, **{name: name for name, _ in OPTIONAL_INPUTS if name in upstream})
        scenes = next((e.scenes for e in upstream.values() if e.scenes is not None), None)
        return None if scenes is None else planned_attempt_slots(named, scenes)

    def units(self, config: EvaluateConfig, inputs: Inputs) -> list[str]:
        collided = set(SceneGraspsReader(inputs["grasps"]).scene_ids())
        return [s for s in ScenesReader(inputs["scenes"]).scene_ids(config.split) if s in collided]

    def run_unit(self, config: EvaluateConfig, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> dict[str, Any]:
        from graspforge.evaluation.inputs import open_scene_run

        run = open_scene_run(config, inputs, unit, seed, out)
        for variant in config.variants():
            (run.parallel if variant.protocol == "parallel" else run.sequential)(variant)
        for folder, rows, schema in ((ATTEMPTS_DIR, run.rows, ATTEMPTS_TABLE),
                                     (SCENE_RUNS_DIR, run.scene_runs, SCENE_RUNS_TABLE),
                                     (TIMINGS_DIR, run.timings, TIMINGS_TABLE)):
            write_table(out / folder / f"{unit}.parquet", columns(rows, schema), schema)
        return {"scenes": 1, "attempts": len(run.rows), "successes": int(sum(r["success"] for r in run.rows))}

    def finalize(self, config: EvaluateConfig, inputs: Inputs, units: dict[str, UnitRecord],
                 out: Path) -> FinalizeResult:
        def table(folder: str) -> pa.Table:
            return pa.concat_tables([pq.read_table(out / folder / f"{u}.parquet") for u in sorted(units)])

        attempts, variants, hand = table(ATTEMPTS_DIR), config.variants(), load_hand(config.hand)
        summary = summarise(variants, attempts, table(SCENE_RUNS_DIR), n_boot=config.n_boot, seed=config.seed,
                            type_names=hand.grasp_type_names)
        timing = timing_summary(variants, table(TIMINGS_DIR))
        (out / SUMMARY_FILE).write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
        (out / TIMINGS_FILE).write_text(json.dumps(timing, indent=2, sort_keys=True) + "\n")
        if config.mlflow:
            tracking.log_run(config.mlflow, self.name, out.name, identity_dict(config),
                             tracking.flatten({k: {**m, **timing[k]} for k, m in summary.items()}, expand_lists=True))
        write_report(out / REPORT_FILE, out / REPORT_DIR, summary, attempts, hand.grasp_type_names, PAPER_TABLES)
        return FinalizeResult(counts={"scenes": len(units), "attempts": attempts.num_rows},
                              summary={"split": config.split, "types": hand.grasp_type_names,
                                       "order": list(summary), "variants": summary, "timings": timing,
                                       "report": REPORT_FILE},
                              tables={t.metadata[b"graspforge.table"].decode(): table_version(t)
                                      for t in (ATTEMPTS_TABLE, SCENE_RUNS_TABLE, TIMINGS_TABLE)})

    def render_summary(self, manifest: dict[str, Any]) -> Any:
        return summary_tables(manifest.get("summary", {}))

    def headline(self, manifest: dict[str, Any], path: Path) -> Any:
        return headline_table(manifest.get("summary", {}), path / REPORT_FILE)

    def verdict(self, config: EvaluateConfig, manifest: dict[str, Any], workspace: Workspace) -> None:
        """The nightly gate (``--compare``): RegressionError when SR or CR regressed (docs/evaluate.md)."""
        if not config.compare:
            return
        reference = EvaluationReader(workspace.resolve(config.compare)).artifact.manifest
        lines = gate(manifest["summary"]["variants"], reference["summary"]["variants"], config.max_drop)
        if lines:
            raise RegressionError(f"evaluate: regressed against {config.compare}: " + "; ".join(lines))

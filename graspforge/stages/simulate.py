"""Stage ``simulate``: label every grasp candidate in MuJoCo (paper §IV-A, "Grasp Simulation").

Input ``candidates`` (a ``sample`` artifact: ``candidates/<object_id>.parquet``) and its
``objects`` artifact (by default the one the candidates were sampled from, named in their
manifest; ``bind`` fills it in). Units are chunks of one object's candidates, keyed
``<object_id>.<chunk:05d>``; each writes ``grasps/<object_id>/<chunk:05d>.parquet`` with one
row per candidate (``GRASPS_TABLE``), pruned ones included, labelled ``success`` (the paper's
test and the physical-validity gates) and ``robust`` (a success that also holds under gravity
along +-x, +-y, +-z). Protocol: ``graspforge.sim`` and docs/simulate.md.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graspforge.artifacts.base import table_version, write_table
from graspforge.artifacts.candidates import CandidatesReader
from graspforge.artifacts.grasps import GRASPS_TABLE, GRAVITY_COLUMNS, Criterion, GraspsReader, grasps_file
from graspforge.artifacts.objects import ObjectsReader
from graspforge.core.errors import InvalidInputError
from graspforge.hand import HandSpec, load_hand
from graspforge.sim import GraspResult, GraspSimulator, Protocol, SimObject
from graspforge.sim.summary import summarise, summary_table, unit_counts
from graspforge.stages.base import FinalizeResult, Inputs, Stage, Upstream, inherit_inputs
from graspforge.store.workspace import UnitRecord, Workspace, sha256_file

CANDIDATE_COLUMNS = ["object_id", "candidate", "type_index", "grasp_type", "wrist_pos", "wrist_quat", "pruned"]


@dataclass
class SimulateConfig:
    """Parameters of the simulate stage (every protocol constant is in ``protocol``)."""

    candidates: str = field(default="sample:latest", metadata={
        "identity": False, "help": "Sample artifact whose candidates are simulated."})
    objects: str = field(default="", metadata={
        "identity": False, "help": "Objects artifact (default: the one the candidates were sampled from)."})
    hand: str = field(default="hit_dlr2", metadata={
        "help": "The hand: a spec name under graspforge/hand/specs or a YAML path (the sample's own)."})
    chunk_size: int = field(default=2048, metadata={
        "help": "Candidates per unit of work (one object's candidates are split into chunks of this size)."})
    valid_criterion: Criterion = field(default=Criterion.ROBUST, metadata={
        "help": "The label downstream stages count as a valid grasp (manifest summary.valid_criterion): "
                "robust (also held under gravity along +-x, +-y, +-z) or success (the paper's test and the gates)."})
    protocol: Protocol = field(default_factory=Protocol, metadata={
        "help": "Every protocol constant (set with --set protocol.phases.hold_max_s=1.0 ...)."})

    def __post_init__(self) -> None:
        if self.chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {self.chunk_size}")


class SimulateStage(Stage):
    """Close, hold and shake every candidate in MuJoCo and print the Table-I summary (protocol constants:
    --set protocol.phases.hold_max_s=1.0 ...)."""

    name = "simulate"
    work_item = "candidate"
    schema_version = GraspsReader.schema_version
    config_type = SimulateConfig
    shardable = True
    #: Bumped whenever a label can change; CHANGELOG.md says what each version changed.
    code_version = 14

    def bind(self, config: SimulateConfig, workspace: Workspace, input_ids: dict[str, str]) -> SimulateConfig:
        return inherit_inputs(config, workspace, input_ids, (("objects", "candidates", "objects"),))

    def input_refs(self, config: SimulateConfig) -> dict[str, str]:
        return {"candidates": config.candidates, "objects": config.objects}

    def input_files(self, config: SimulateConfig) -> list[Path]:
        return [Path(load_hand(config.hand).source)]

    def validate(self, config: SimulateConfig, inputs: Inputs) -> None:
        candidates, objects = CandidatesReader(inputs["candidates"]), ObjectsReader(inputs["objects"])
        sampled_from = candidates.objects_id
        if sampled_from and sampled_from != objects.artifact.id:
            raise InvalidInputError(f"{candidates.ref}: sampled from objects:{sampled_from[:12]}, "
                                    f"not from the given {objects.ref}")
        hand = load_hand(config.hand)
        spec = Path(hand.source)
        sampled_spec = candidates.hand_spec_sha256(spec.name)
        if sampled_spec is None or sampled_spec != sha256_file(spec):
            raise InvalidInputError(f"{candidates.ref}: sampled with another hand spec than {spec.name} "
                                    f"(hand {config.hand!r}); resample or pass the same hand")
        unknown = set(candidates.grasp_types) - set(hand.grasp_type_names)
        if unknown:
            raise InvalidInputError(f"{candidates.ref}: unknown grasp type {min(unknown)!r} for hand {hand.name}")

    def units(self, config: SimulateConfig, inputs: Inputs) -> list[str]:
        out = []
        for object_id, rows in CandidatesReader(inputs["candidates"]).counts().items():
            out.extend(f"{object_id}.{k:05d}" for k in range(math.ceil(rows / config.chunk_size)))
        return out

    def work_items(self, config: SimulateConfig, inputs: Inputs, units: list[str]) -> int:
        """Candidates (pruned ones included) in ``units``."""
        counts = CandidatesReader(inputs["candidates"]).counts()
        total = 0
        for unit in units:
            object_id, chunk = unit.rsplit(".", 1)
            total += min(config.chunk_size, counts[object_id] - int(chunk) * config.chunk_size)
        return total

    def estimate_work(self, config: SimulateConfig, upstream: Upstream) -> tuple[int, int] | None:
        if "candidates" not in upstream:
            return None
        objects, candidates = upstream["candidates"].units, upstream["candidates"].items
        return objects * math.ceil(candidates / max(objects, 1) / config.chunk_size), candidates

    def load_object(self, inputs: Inputs, object_id: str) -> SimObject:
        """The object to simulate, from the objects artifact."""
        return SimObject.from_record(ObjectsReader(inputs["objects"]).object(object_id))

    def run_unit(self, config: SimulateConfig, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> dict[str, Any]:
        object_id, chunk_text = unit.rsplit(".", 1)
        chunk = int(chunk_text)
        rows = _chunk(_candidate_arrays(CandidatesReader(inputs["candidates"]), object_id),
                      chunk * config.chunk_size, config.chunk_size)
        hand = load_hand(config.hand)
        simulator = None
        results: list[GraspResult] = []
        for i in range(len(rows["candidate"])):
            gtype = str(rows["grasp_type"][i])
            if rows["pruned"][i]:
                results.append(GraspResult.pruned(hand.couple(hand.grasp_type(gtype).open)))
                continue
            if simulator is None:
                simulator = _simulator(self, config, inputs, hand, object_id)
            results.append(simulator.simulate(gtype, rows["wrist_pos"][i], rows["wrist_quat"][i]))
        write_table(out / grasps_file(object_id, chunk), _columns(rows, results), GRASPS_TABLE)
        return unit_counts(object_id, rows["grasp_type"], results)

    def finalize(self, config: SimulateConfig, inputs: Inputs, units: dict[str, UnitRecord],
                 out: Path) -> FinalizeResult:
        counts, summary = summarise([units[key].result for key in sorted(units)], load_hand(config.hand),
                                    config.protocol)
        counts = {"objects": len({k.rsplit(".", 1)[0] for k in units}), **counts}
        summary = {"valid_criterion": Criterion(config.valid_criterion).value, **summary}
        return FinalizeResult(counts=counts, summary=summary, tables={"grasps": table_version(GRASPS_TABLE)})

    def render_summary(self, manifest: dict[str, Any]) -> Any:
        return summary_table(manifest.get("summary", {}))


_ROWS: dict[tuple[str, str], dict[str, np.ndarray]] = {}


def _candidate_arrays(candidates: CandidatesReader, object_id: str) -> dict[str, np.ndarray]:
    """The simulated columns of one object's candidates as numpy arrays (the last object read is
    kept per process: consecutive units of one object reuse it)."""
    key = (candidates.artifact.id, object_id)
    if key not in _ROWS:
        table = candidates.candidates(object_id, CANDIDATE_COLUMNS)
        out: dict[str, np.ndarray] = {}
        for name in CANDIDATE_COLUMNS:
            col = table.column(name)
            if name in ("wrist_pos", "wrist_quat"):
                flat = col.combine_chunks().flatten().to_numpy(zero_copy_only=False)
                out[name] = np.asarray(flat, dtype=np.float64).reshape(-1, 3 if name == "wrist_pos" else 4)
            else:
                out[name] = col.to_numpy(zero_copy_only=False)
        _ROWS.clear()
        _ROWS[key] = out
    return _ROWS[key]


def _chunk(rows: dict[str, np.ndarray], start: int, length: int) -> dict[str, np.ndarray]:
    """Rows ``start:start+length`` of every column."""
    return {name: col[start:start + length] for name, col in rows.items()}


_CACHE: dict[str, GraspSimulator] = {}


def _simulator(stage: SimulateStage, config: SimulateConfig, inputs: Inputs, hand: HandSpec,
               object_id: str) -> GraspSimulator:
    """This process's simulator for ``object_id`` (the last one is kept: units of one object reuse it)."""
    key = json.dumps([inputs["objects"].id, object_id, config.hand, dataclasses.asdict(config.protocol)],
                     sort_keys=True)
    if key not in _CACHE:
        _CACHE.clear()
        _CACHE[key] = GraspSimulator(hand, stage.load_object(inputs, object_id), config.protocol)
    return _CACHE[key]


def _columns(rows: dict[str, Any], results: list[GraspResult]) -> dict[str, Any]:
    return {
        "object_id": rows["object_id"].tolist(),
        "candidate": rows["candidate"].tolist(),
        "type_index": rows["type_index"].tolist(),
        "grasp_type": rows["grasp_type"].tolist(),
        "success": [r.success for r in results],
        "robust": [r.robust for r in results],
        "failure_reason": [r.failure_reason for r in results],
        **{f"held_{name}": [r.held[i] for r in results] for i, name in enumerate(GRAVITY_COLUMNS)},
        "theta": [r.theta.astype(np.float32).tolist() for r in results],
        "wrist_pos": (rows["wrist_pos"] + np.array([r.wrist_shift for r in results]).reshape(-1, 3)
                      ).astype(np.float32).tolist(),
        "wrist_quat": rows["wrist_quat"].astype(np.float32).tolist(),
        "n_contacts": [r.n_contacts for r in results],
        "touched_links": [r.touched_links for r in results],
        "contact_coverage": [r.contact_coverage for r in results],
        "displacement_m": [r.displacement_m for r in results],
        "rotation_rad": [r.rotation_rad for r in results],
        "penetration_m": [r.penetration_m for r in results],
        "self_penetration_m": [r.self_penetration_m for r in results],
        "steps": [r.steps for r in results],
        "robust_steps": [r.robust_steps for r in results],
        "wrist_shift": [r.wrist_shift.astype(np.float32).tolist() for r in results],
    }

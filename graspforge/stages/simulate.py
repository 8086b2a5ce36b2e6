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
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graspforge.artifacts.base import table_version, write_table
from graspforge.artifacts.candidates import CandidatesReader
from graspforge.artifacts.grasps import GRASPS_TABLE, GRAVITY_COLUMNS, Criterion, GraspsReader, grasps_file
from graspforge.artifacts.objects import ObjectsReader
from graspforge.errors import InvalidInputError
from graspforge.hand import HandSpec, load_hand
from graspforge.sim import (
    FAILURE_REASONS,
    GATE_REASONS,
    ROBUST_DIRECTIONS,
    GraspResult,
    GraspSimulator,
    Protocol,
    SimObject,
    actuator_table,
)
from graspforge.stage import FinalizeResult, Inputs, Stage, inherit_inputs
from graspforge.store import UnitRecord, Workspace, sha256_file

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
    schema_version = GraspsReader.schema_version
    config_type = SimulateConfig
    shardable = True
    #: 2: models composed with MjSpec at full float precision (MJCF strings rounded to 9 digits);
    #: 99.94 % of the smoke pipeline's 5,150 simulated labels are unchanged.
    #: 3: physical-validity gates in ``success``; the ``robust`` label (grasps table version 2).
    #: 4: the release damped, then the object settles in the hand (motion measured from the settled pose);
    #: MuJoCo's no-slip solver and rolling friction (condim 6) on. 5: the no-slip solver from the release on
    #: only (the closing is against the welded object): +20 % candidates/s. 6: re-centring
    #: (``protocol.recentre``): a closing that missed a key link runs again with the wrist moved toward
    #: the object (grasps table version 3: ``wrist_shift``, ``wrist_pos`` the moved pose). 7: the kinematic
    #: closing (``phases.closing``): the fingers close to the object without dynamics, then press; the
    #: re-centring's moves are refined by kinematic closings (``recentre.kinematic_trials``). 8: the shake's
    #: thresholds bound its motion per pulse set, measured from the pose it starts in (``shake.per_cycle``).
    #: 9: the release and settle bound the object's rotation by ``success.settle_max_rotation_deg`` (30 deg).
    #: 10: the robust re-test checks each direction for rest from its first check (``robust.hold_min_s``
    #: 0.02 s, was 0.1 s): the same ``success`` labels, and ``robust`` ones, in 2.7x fewer re-test steps.
    #: 11: a rigid wrist (``protocol.wrist``): the palm is the mocap body's child, not a free body welded to
    #: it, and the shake accelerates the object's frame (gravity minus the hand's acceleration) instead of
    #: moving the hand: 6 fewer dofs and constraint rows, each step after the release 0.6-0.8x the time.
    code_version = 11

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

    def estimate_work(self, config: SimulateConfig, upstream: dict[str, tuple[int, int]]) -> tuple[int, int] | None:
        if "candidates" not in upstream:
            return None
        objects, candidates = upstream["candidates"]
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
        return _unit_counts(object_id, rows["grasp_type"], results)

    def finalize(self, config: SimulateConfig, inputs: Inputs, units: dict[str, UnitRecord],
                 out: Path) -> FinalizeResult:
        hand = load_hand(config.hand)
        per_type = {t: Counter() for t in hand.grasp_type_names}
        failures: Counter = Counter()
        first_failure: Counter = Counter()
        for key in sorted(units):
            r = units[key].result
            for t, c in r["by_type"].items():
                per_type[t].update(c)
            failures.update(r["failures"])
            first_failure.update(r["robust_first_failure"])
        totals = Counter()
        for c in per_type.values():
            totals.update(c)
        valid, robust, simulated = totals["success"], totals["robust"], totals["simulated"]
        counts = {
            "objects": len({k.rsplit(".", 1)[0] for k in units}),
            "candidates": totals["candidates"],
            "pruned": totals["candidates"] - simulated,
            "simulated": simulated,
            "valid": valid,
            "robust": robust,
            "steps": totals["steps"],
            "robust_steps": totals["robust_steps"],
        }
        table = []
        for t, c in per_type.items():
            table.append({
                "grasp_type": t, "candidates": c["candidates"], "simulated": c["simulated"], "valid": c["success"],
                "robust": c["robust"],
                "proportion": c["success"] / valid if valid else 0.0,
                "robust_proportion": c["robust"] / robust if robust else 0.0,
                "success_rate": c["success"] / c["simulated"] if c["simulated"] else 0.0,
                "robust_rate": c["robust"] / c["simulated"] if c["simulated"] else 0.0,
                "gates": {g: c[g] for g in GATE_REASONS},
                "recentred": {"moved": c["moved"], "valid": c["moved_success"], "robust": c["moved_robust"]},
            })
        summary = {
            "valid_criterion": Criterion(config.valid_criterion).value,
            "table_i": table,
            "failures": {r: failures.get(r, 0) for r in FAILURE_REASONS},
            "gates": {g: failures.get(g, 0) for g in GATE_REASONS},
            "robust": {
                "tested": valid if config.protocol.robust.enabled else 0,
                "held_all": robust,
                "first_failure": {d: first_failure.get(d, 0) for d in config.protocol.robust.order},
            },
            "recentred": {"moved": totals["moved"], "valid": totals["moved_success"], "robust": totals["moved_robust"]},
            "valid_fraction": valid / totals["candidates"] if totals["candidates"] else 0.0,
            "robust_fraction": robust / totals["candidates"] if totals["candidates"] else 0.0,
            "mean_steps_per_simulated": totals["steps"] / simulated if simulated else 0.0,
            "actuators": actuator_table(hand, config.protocol),
        }
        return FinalizeResult(counts=counts, summary=summary, tables={"grasps": table_version(GRASPS_TABLE)})

    def render_summary(self, manifest: dict[str, Any]) -> Any:
        return summary_table(manifest.get("summary", {}))


def summary_table(summary: dict[str, Any]) -> Any:
    """A rich Table in the style of the paper's Table I (valid grasps, proportion, success rate per type)."""
    from rich.table import Table

    gates = [g.replace("_", " ") for g in GATE_REASONS]
    table = Table("grasp type", "valid grasps", "proportion (%)", "success rate (%)", "robust", "robust rate (%)",
                  *(f"gate: {g}" for g in gates), "simulated", "candidates",
                  title="valid grasps per type (paper Table I)", title_justify="left", box=None)
    rows = summary.get("table_i", [])
    for r in rows:
        table.add_row(r["grasp_type"].replace("_", " "), f"{r['valid']:,}", f"{100 * r['proportion']:.1f}",
                      f"{100 * r['success_rate']:.1f}", f"{r['robust']:,}", f"{100 * r['robust_rate']:.1f}",
                      *(f"{r['gates'][g]:,}" for g in GATE_REASONS), f"{r['simulated']:,}", f"{r['candidates']:,}")
    if rows:
        valid = sum(r["valid"] for r in rows)
        robust = sum(r["robust"] for r in rows)
        simulated = sum(r["simulated"] for r in rows)
        table.add_row("total", f"{valid:,}", "100.0" if valid else "0.0",
                      f"{100 * valid / simulated if simulated else 0.0:.1f}", f"{robust:,}",
                      f"{100 * robust / simulated if simulated else 0.0:.1f}",
                      *(f"{sum(r['gates'][g] for r in rows):,}" for g in GATE_REASONS), f"{simulated:,}",
                      f"{sum(r['candidates'] for r in rows):,}", style="bold")
    failures = summary.get("failures", {})
    caption = []
    if failures:
        caption.append("failures: " + ", ".join(f"{k} {v:,}" for k, v in failures.items()))
    if "valid_criterion" in summary:
        caption.append(f"downstream stages use: {summary['valid_criterion']}")
    table.caption = "; ".join(caption) or None
    return table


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


def _unit_counts(object_id: str, types: np.ndarray, results: list[GraspResult]) -> dict[str, Any]:
    """The unit's JSON result: per-type counts (candidates, simulated, success, robust, gate rejections,
    steps), failures, and the first failing direction of each success that is not robust."""
    keys = ("candidates", "simulated", "success", "robust", *GATE_REASONS, "steps", "robust_steps",
            "moved", "moved_success", "moved_robust")
    names = list(ROBUST_DIRECTIONS)
    by_type: dict[str, Counter] = {}
    first_failure: Counter = Counter()
    for t, r in zip(types.tolist(), results):
        c = by_type.setdefault(t, Counter())
        c["candidates"] += 1
        c["simulated"] += r.failure_reason != "pruned"
        c["success"] += r.success
        c["robust"] += r.robust
        c["steps"] += r.steps
        c["robust_steps"] += r.robust_steps
        if r.wrist_shift.any():  # re-centred (protocol.recentre)
            c["moved"] += 1
            c["moved_success"] += r.success
            c["moved_robust"] += r.robust
        if r.failure_reason in GATE_REASONS:
            c[r.failure_reason] += 1
        if False in r.held:
            first_failure[names[r.held.index(False)]] += 1
    return {
        "object_id": object_id,
        "rows": len(results),
        "by_type": {t: {k: int(c[k]) for k in keys} for t, c in sorted(by_type.items())},
        "failures": dict(sorted(Counter(r.failure_reason for r in results if r.failure_reason).items())),
        "robust_first_failure": dict(sorted(first_failure.items())),
    }

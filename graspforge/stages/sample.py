"""Stage ``sample``: dense approach-based grasp candidates per object, pre-filtered with FCL (paper §IV-A).

One unit per object: farthest-point-sample ``num_points`` grasp points from the object's
stored surface samples; for each, ``depths`` x ``rotations`` wrist poses approaching along
the inward normal, for each grasp type; drop (mark ``pruned``) candidates whose hand, in the
type's open pose, already penetrates the object. Output ``candidates/<object_id>.parquet``
(``CANDIDATES_TABLE``). Definitions of depth, rotation and ids: docs/sample.md.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graspforge.artifacts.base import table_version, write_table
from graspforge.artifacts.candidates import CANDIDATES_TABLE, CandidatesReader, candidate_columns, candidates_file
from graspforge.artifacts.objects import ObjectsReader
from graspforge.core.errors import InvalidInputError
from graspforge.hand import load_hand
from graspforge.hand.sampling import PRUNE_OPEN_HAND, SampleGrid, depth_values, sample_object
from graspforge.objectlib.manifest import SPLITS
from graspforge.stages.base import FinalizeResult, Inputs, Stage, Upstream
from graspforge.store.workspace import UnitRecord

GRASP_TYPES = ("parallel_extension", "pen_pinch", "palmar_pinch", "precision_sphere", "medium_wrap")
ROTATION_REFERENCES = ("object", "curvature")


@dataclass
class SampleConfig:
    """Parameters of the sample stage (defaults: the paper's 512 x 15 x 24 x 5 grid)."""

    objects: str = field(
        default="objects:latest",
        metadata={
            "identity": False,
            "help": "Objects artifact to sample (its id, not this reference, is part of the artifact id).",
        },
    )
    hand: str = field(default="hit_dlr2", metadata={
        "help": "The hand: a spec name under graspforge/hand/specs or a YAML path (its file is hashed into the id)."})
    num_points: int = field(default=512, metadata={
        "short": "-p", "help": "Grasp points per object, farthest-point sampled from its stored surface samples."})
    depths: int = field(default=15, metadata={
        "help": "Depths per point and rotation; depth i is depth_start_m + i * depth_step_m."})
    depth_step_m: float = field(default=0.005, metadata={"help": "Metres between depths."})
    # -0.035 puts the palm face 70 mm off the point; the last default depth puts it on the tangent plane.
    depth_start_m: float = field(default=-0.035, metadata={
        "help": "Metres: the first depth (grasp centre this far past the surface point along the approach)."})
    rotations: int = field(default=24, metadata={
        "help": "In-plane rotations about the approach, 360 / rotations degrees apart."})
    rotation_reference: str = field(default="curvature", metadata={
        "help": "What rotation 0 is measured from: 'object' (the object's +z, or +x for near-vertical approaches) "
                "or 'curvature' (each grasp type's thumb-to-finger axis across the direction the surface turns "
                "most within curvature_radius_m; 'object' on flat patches)."})
    curvature_radius_m: float = field(default=0.02, metadata={
        "help": "Metres: the neighbourhood of surface samples whose normals give the 'curvature' reference."})
    curvature_min_spread: float = field(default=0.1, metadata={
        "help": "RMS of those normals' tangential parts below which a patch counts as flat ('object' reference)."})
    grasp_types: list[str] = field(default_factory=lambda: list(GRASP_TYPES), metadata={
        "help": "Grasp types of the hand to sample (repeatable; default: all five of hit_dlr2)."})
    seed: int = field(default=0, metadata={
        "help": "Seed of the farthest-point-sampling start point (per object, via its unit seed)."})
    penetration_tolerance_m: float = field(default=0.002, metadata={
        "help": "Metres: an open hand penetrating the object deeper than this is pruned (grazing contact is kept)."})
    object_ids: list[str] | None = field(default=None, metadata={
        "help": "Only these objects (repeatable; default: all of the artifact, or of --split)."})
    split: str | None = field(default=None, metadata={"help": "Only objects of this split (train | test)."})

    def __post_init__(self) -> None:
        for name in ("num_points", "depths", "rotations"):
            if getattr(self, name) < 1:
                raise InvalidInputError(f"sample config: {name} must be >= 1, got {getattr(self, name)}")
        if not self.depth_step_m > 0:
            raise InvalidInputError(f"sample config: depth_step_m must be > 0, got {self.depth_step_m}")
        if not self.penetration_tolerance_m >= 0:
            raise InvalidInputError(f"sample config: penetration_tolerance_m must be >= 0, "
                                    f"got {self.penetration_tolerance_m}")
        if not self.grasp_types:
            raise InvalidInputError("sample config: grasp_types is empty")
        if len(set(self.grasp_types)) != len(self.grasp_types):
            raise InvalidInputError(f"sample config: grasp_types lists a type twice: {self.grasp_types}")
        if self.rotation_reference not in ROTATION_REFERENCES:
            raise InvalidInputError(f"sample config: rotation_reference {self.rotation_reference!r} is not one of "
                                    f"{', '.join(ROTATION_REFERENCES)}")
        if not self.curvature_radius_m > 0:
            raise InvalidInputError(f"sample config: curvature_radius_m must be > 0, got {self.curvature_radius_m}")
        if not self.curvature_min_spread >= 0:
            raise InvalidInputError(f"sample config: curvature_min_spread must be >= 0, "
                                    f"got {self.curvature_min_spread}")
        if self.split is not None and self.split not in SPLITS:
            raise InvalidInputError(f"sample config: split {self.split!r} is not one of {', '.join(SPLITS)}")

    @property
    def grid(self) -> SampleGrid:
        """The candidate grid these parameters describe."""
        return SampleGrid(self.num_points, self.depths, self.depth_step_m, self.depth_start_m, self.rotations,
                          tuple(self.grasp_types), self.rotation_reference, self.curvature_radius_m,
                          self.curvature_min_spread, self.penetration_tolerance_m)


class SampleStage(Stage):
    """Sample grasp candidates (points x depths x rotations x grasp types) on every object and prune
    those whose open hand already penetrates it (one unit of work per object)."""

    name = "sample"
    work_item = "candidate"
    schema_version = CandidatesReader.schema_version
    #: 2: wrist poses use each grasp type's own grasp centre (hand spec ``grasp_types.<t>.grasp_centre``).
    #: 3: rotation 0 puts each type's opposition axis across the surface's strongest turn
    #: (``rotation_reference: curvature``); wrist orientations per type.
    code_version = 3
    config_type = SampleConfig
    shardable = True

    def input_refs(self, config: SampleConfig) -> dict[str, str]:
        return {"objects": config.objects}

    def input_files(self, config: SampleConfig) -> list[Path]:
        return [Path(load_hand(config.hand).source)]

    def validate(self, config: SampleConfig, inputs: Inputs) -> None:
        hand = load_hand(config.hand)
        for name in config.grasp_types:
            hand.grasp_type(name)
        library = ObjectsReader(inputs["objects"])
        for object_id in config.object_ids or []:
            if object_id not in library.ids:
                raise InvalidInputError(f"sample: object '{object_id}' is not in {config.objects} "
                                        f"({len(library.ids)} objects)")
        selected = _selected(config, library)
        if not selected:
            raise InvalidInputError(f"sample: no objects selected from {config.objects} "
                                    f"(split={config.split}, object_ids={config.object_ids})")
        for object_id in selected:
            n_samples = library.row(object_id)["n_surface_samples"]
            if n_samples < config.num_points:
                raise InvalidInputError(f"sample: object '{object_id}' has {n_samples} surface samples, "
                                        f"fewer than num_points={config.num_points}")

    def units(self, config: SampleConfig, inputs: Inputs) -> list[str]:
        return _selected(config, ObjectsReader(inputs["objects"]))

    def work_items(self, config: SampleConfig, inputs: Inputs, units: list[str]) -> int:
        """Candidates: objects x points x depths x rotations x grasp types."""
        return len(units) * config.num_points * config.depths * config.rotations * len(config.grasp_types)

    def estimate_work(self, config: SampleConfig, upstream: Upstream) -> tuple[int, int] | None:
        if "objects" not in upstream:
            return None
        n_objects = len(config.object_ids) if config.object_ids else upstream["objects"].units
        per_object = config.num_points * config.depths * config.rotations * len(config.grasp_types)
        return n_objects, n_objects * per_object

    def run_unit(self, config: SampleConfig, inputs: Inputs, unit: str, seed: np.random.SeedSequence,
                 out: Path) -> dict[str, Any]:
        record = ObjectsReader(inputs["objects"]).object(unit)
        hand = load_hand(config.hand)
        start = int(np.random.default_rng(seed).integers(len(record.surface_points)))
        candidates = sample_object(hand, config.grid, record.surface_points, record.surface_normals, record.parts,
                                   start)
        n = write_table(out / candidates_file(unit), candidate_columns(unit, hand, candidates),
                        CANDIDATES_TABLE)
        names = [hand.grasp_type_names[t] for t in candidates.type_indices]
        pruned = candidates.pruned.reshape(-1, len(names))
        return {
            "candidates": n,
            "pruned": int(pruned.sum()),
            "fps_start": start,
            "pruned_by_reason": {PRUNE_OPEN_HAND: int(pruned.sum())},
            "per_type": {name: {"candidates": int(pruned.shape[0]), "pruned": int(pruned[:, i].sum())}
                         for i, name in enumerate(names)},
        }

    def finalize(self, config: SampleConfig, inputs: Inputs, units: dict[str, UnitRecord],
                 out: Path) -> FinalizeResult:
        results = [units[key].result for key in sorted(units)]
        total = sum(r["candidates"] for r in results)
        pruned = sum(r["pruned"] for r in results)
        reasons: Counter[str] = Counter()
        per_type: dict[str, Counter[str]] = {}
        for r in results:
            reasons.update(r["pruned_by_reason"])
            for name, c in r["per_type"].items():
                per_type.setdefault(name, Counter()).update(c)
        counts = {"objects": len(results), "candidates": total, "kept": total - pruned, "pruned": pruned,
                  "pruned_by_reason": dict(sorted(reasons.items()))}
        summary = {
            "per_type": {name: {"candidates": c["candidates"], "pruned": c["pruned"],
                                "kept": c["candidates"] - c["pruned"]} for name, c in per_type.items()},
            "per_object": {key: {"candidates": units[key].result["candidates"], "pruned": units[key].result["pruned"]}
                           for key in sorted(units)},
            "depths_m": [float(d) for d in depth_values(config.depths, config.depth_step_m, config.depth_start_m)],
            "rotation_step_deg": 360.0 / config.rotations,
        }
        return FinalizeResult(counts=counts, summary=summary, tables={"candidates": table_version(CANDIDATES_TABLE)})

    def render_summary(self, manifest: dict[str, Any]) -> Any:
        from rich.table import Table

        table = Table("grasp type", "candidates", "pruned", "kept", "kept %", title="candidates per grasp type",
                      title_justify="left", box=None)
        for name, c in manifest["summary"].get("per_type", {}).items():
            share = 100.0 * c["kept"] / c["candidates"] if c["candidates"] else 0.0
            table.add_row(name, f"{c['candidates']:,}", f"{c['pruned']:,}", f"{c['kept']:,}", f"{share:.1f}")
        return table


def _selected(config: SampleConfig, library: ObjectsReader) -> list[str]:
    """Object ids to sample, in library order."""
    ids = library.split(config.split) if config.split else library.ids
    if config.object_ids is not None:
        wanted = set(config.object_ids)
        ids = [i for i in ids if i in wanted]
    return ids

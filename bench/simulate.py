"""Benchmark of the simulate stage (not a test): physics rate, stage throughput, label stability.

Usage::

    python bench/simulate.py [--per-object 600] [--recheck 500] [--export-mjcf held.xml] [--set KEY=VALUE ...]

It builds one procedural object per default-library category with the real ``objects``
stage, runs the real ``sample`` stage (paper grid: 15 depths x 24 rotations x 5 types per
point, FCL-pruned), keeps a uniform random subset of each object's candidates and runs
``SimulateStage.run_unit`` on them on one core. It reports (a) the raw ``mj_step`` rate on the
same models and states (the stage's steps over the time spent inside ``mj_step`` during that
run), and for reference the rate of one long ``mj_step(nstep=...)`` call from a held grasp,
(b) candidates/s/core and simulated grasps/s/core, (c) efficiency = stage steps/s ÷ raw rate
(the share of the stage's time spent inside ``mj_step``), (d) mean steps per simulated
candidate and the pruned fraction, the projected core-hours for 165M candidates, the share of
success labels that change when every phase is twice as long, the valid fraction, and the robust grasps
the stage found per second of its process CPU (the yield a dataset maker pays for).
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
import pyarrow.parquet as pq
import yaml

from graspforge.artifacts.objects import ObjectsReader
from graspforge.core.config import apply_overrides, config_from_dict, config_to_dict
from graspforge.hand import load_hand
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import unit_seed
from graspforge.sim import GraspSimulator, SimObject
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.sample import SampleConfig, SampleStage
from graspforge.stages.simulate import SimulateConfig, SimulateStage
from graspforge.store.workspace import Artifact, Workspace

REPO = Path(__file__).resolve().parent.parent
CATEGORIES = ("can", "bottle", "mug", "box", "ball", "cup", "jar", "hammer")
PAPER_CANDIDATES, PAPER_VALID = 165e6, 17.6e6


def build_objects(ws: Workspace, tmp: Path) -> Artifact:
    """``<category>_000`` of the default library (its procedural seed, density and friction: the same objects)."""
    proc = yaml.safe_load((REPO / "objects_manifest.yaml").read_text())["procedural"]
    manifest = tmp / "objects_manifest.yaml"
    cats = ", ".join(f"{c}: {{count: 1}}" for c in CATEGORIES)
    manifest.write_text(f"version: 1\nprocedural: {{seed: {proc['seed']}, density: {proc['density']}, "
                        f"friction: {proc['friction']}, test_count: 0, categories: {{{cats}}}}}\n")
    return ws.find("objects", _run(ObjectsStage(), ObjectsConfig(manifest=manifest, surface_samples=512), ws))


def _run(stage, config, ws):
    from graspforge.orchestration.runner import run_stage

    return run_stage(stage, config, ws, executor=LocalExecutor(2)).artifact_id


def sample_subset(ws: Workspace, objects: Artifact, points: int, per_object: int, rng: np.random.Generator,
                  folder: Path) -> Artifact:
    """Run the real sample stage (paper grid, ``points`` points), keep ``per_object`` random rows per object."""
    sample = ws.find("sample", _run(SampleStage(), SampleConfig(objects=objects.ref, num_points=points), ws))
    for path in sorted((sample.path / "candidates").glob("*.parquet")):
        table = pq.read_table(path)
        keep = np.sort(rng.choice(table.num_rows, size=min(per_object, table.num_rows), replace=False))
        (folder / "candidates").mkdir(parents=True, exist_ok=True)
        pq.write_table(table.take(keep), folder / "candidates" / path.name)
    return Artifact(folder, sample.manifest)


class PhysicsTimer:
    """Accumulates the wall time spent inside ``mujoco.mj_step`` while installed (a context manager)."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._inner = mujoco.mj_step

    def __enter__(self) -> PhysicsTimer:
        inner, clock = self._inner, time.perf_counter

        def timed(*args, **kwargs):
            t0 = clock()
            inner(*args, **kwargs)
            self.seconds += clock() - t0

        mujoco.mj_step = timed
        return self

    def __exit__(self, *exc: object) -> None:
        mujoco.mj_step = self._inner


def tight_loop_rate(library: ObjectsReader, hand, config: SimulateConfig, table: dict, steps: int = 20000) -> float:
    """mj_step/s of ``mj_step(model, data, nstep)`` in one C call from each object's first held grasp."""
    rates = []
    for oid in sorted(set(table["object_id"])):
        rows = [i for i, (o, ok) in enumerate(zip(table["object_id"], table["success"])) if o == oid and ok]
        if not rows:
            continue
        i = rows[0]
        sim = GraspSimulator(hand, SimObject.from_record(library.object(oid)), config.protocol)
        sim.simulate(table["grasp_type"][i], np.array(table["wrist_pos"][i], dtype=float),
                     np.array(table["wrist_quat"][i], dtype=float))
        t0 = time.perf_counter()
        mujoco.mj_step(sim.model, sim.data, nstep=steps)
        rates.append(steps / (time.perf_counter() - t0))
    return float(np.mean(rates))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=32, help="grasp points per object for the sample stage")
    ap.add_argument("--per-object", type=int, default=600, help="candidates per object, drawn from the sample")
    ap.add_argument("--recheck", type=int, default=500, help="simulated candidates re-run with 2x durations")
    ap.add_argument("--set", dest="overrides", action="append", default=[], help="simulate config KEY=VALUE")
    ap.add_argument("--export-mjcf", type=Path, help="write one held-grasp MJCF (with keyframe) for mujoco_versions.py")
    args = ap.parse_args()
    hand = load_hand()
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        ws = Workspace(tmp / "ws")
        objects = build_objects(ws, tmp)
        library = ObjectsReader(objects)
        sample = sample_subset(ws, objects, args.points, args.per_object, rng, tmp / "subset")
        data = apply_overrides(config_to_dict(SimulateConfig(chunk_size=args.per_object)), args.overrides)
        config = config_from_dict(SimulateConfig, data)
        config = dataclasses.replace(config, objects=objects.ref)
        inputs = {"candidates": sample, "objects": objects}
        stage = SimulateStage()
        out = tmp / "out"
        units = stage.units(config, inputs)
        with PhysicsTimer() as physics:  # ~0.3 us per call of its own: it only lowers (c)
            t0, c0 = time.perf_counter(), time.process_time()
            for unit in units:
                stage.run_unit(config, inputs, unit, unit_seed(None, unit), out)
            stage_seconds, stage_cpu = time.perf_counter() - t0, time.process_time() - c0
        table = pq.read_table(out / "grasps").to_pydict()
        n = len(table["candidate"])
        pruned = np.array(table["failure_reason"]) == "pruned"
        steps = int(np.sum(table["steps"]))
        simulated = int((~pruned).sum())
        # (a) the physics rate on the stage's own states: its steps over the time spent inside mj_step
        raw = steps / physics.seconds
        tight = tight_loop_rate(library, hand, config, table)
        by_object = sorted({table["object_id"][i] for i in np.flatnonzero(~pruned)})
        # label stability: every phase twice as long
        long_protocol = dataclasses.replace(config.protocol, duration_scale=2.0)
        longs = {oid: GraspSimulator(hand, SimObject.from_record(library.object(oid)), long_protocol)
                 for oid in by_object}
        pick = rng.choice(np.flatnonzero(~pruned), size=min(args.recheck, simulated), replace=False)
        changed = 0
        for i in pick:
            r = longs[table["object_id"][i]].simulate(table["grasp_type"][i],
                                                      np.array(table["wrist_pos"][i], dtype=float),
                                                      np.array(table["wrist_quat"][i], dtype=float))
            changed += r.success != table["success"][i]
        if args.export_mjcf:
            export_held(args.export_mjcf, hand, library, config, table)
    valid = int(np.sum(table["success"]))
    robust = int(np.sum([r is True for r in table["robust"]]))
    reasons = {r: int(np.sum(np.array(table["failure_reason"]) == r)) for r in sorted(set(table["failure_reason"]))}
    cps = n / stage_seconds
    print(f"mujoco {mujoco.__version__}; {len(library.ids)} objects ({', '.join(CATEGORIES)}), {n} candidates, 1 core")
    print(f"(a) raw physics rate          : {raw:,.0f} mj_step/s inside mj_step on the stage's own states; "
          f"{tight:,.0f}/s in one nstep call from held grasps")
    print(f"(b) stage throughput          : {cps:,.1f} candidates/s/core, "
          f"{simulated / stage_seconds:,.1f} simulated grasps/s/core")
    print(f"(c) efficiency                : {steps / stage_seconds / raw:.3f} "
          f"(stage {steps / stage_seconds:,.0f} steps/s)")
    print(f"(d) steps per simulated cand. : {steps / max(simulated, 1):,.1f}; pruned fraction {pruned.mean():.3f}")
    print(f"    steps per valid grasp     : {steps / max(valid, 1):,.0f}")
    print(f"projected core-hours, 165M    : {PAPER_CANDIDATES / cps / 3600:,.0f}")
    print(f"2x-duration label change      : {changed}/{len(pick)} = "
          f"{changed / max(len(pick), 1):.2%} of simulated candidates")
    print(f"valid fraction                : {valid / n:.3%} (paper {PAPER_VALID / PAPER_CANDIDATES:.1%}); "
          f"of simulated {valid / max(simulated, 1):.2%}")
    print(f"failures                      : {reasons}")
    print(f"robust grasps per core-second: {robust / stage_cpu:.3f} ({robust} robust of {n} candidates, "
          f"{stage_cpu:,.1f} s process CPU)")


def export_held(path: Path, hand, library: ObjectsReader, config: SimulateConfig, table: dict) -> None:
    """Write the model of the first successful grasp with a keyframe of its held state."""
    i = table["success"].index(True)
    sim = GraspSimulator(hand, SimObject.from_record(library.object(table["object_id"][i])), config.protocol)
    r = sim.simulate(table["grasp_type"][i], np.array(table["wrist_pos"][i], dtype=float),
                     np.array(table["wrist_quat"][i], dtype=float))
    d = sim.data
    spec = sim.gm.spec
    spec.equality("object_fix").active = False
    spec.add_key(name="held", qpos=d.qpos, ctrl=d.ctrl, mpos=d.mocap_pos.ravel(), mquat=d.mocap_quat.ravel())
    path.write_text(spec.to_xml())
    print(f"wrote {path} (held grasp of {table['object_id'][i]} candidate {table['candidate'][i]}, "
          f"success={r.success})")


if __name__ == "__main__":
    main()

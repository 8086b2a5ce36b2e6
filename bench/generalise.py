"""Benchmark of grasp-label generalisation (not a test): tuning vs untuned objects on one grid.

Usage::

    python bench/generalise.py [--sets tuning,report] [--points 16] [--depths 3] [--depth-step 0.03]
                               [--rotations 4] [--recheck 1000] [--shake-hazard 0] [--manifest FILE]
                               [--procedural-seed N] [--workspace DIR] [--set KEY=VALUE ...]
                               [--sample-set KEY=VALUE ...] [--warm-start mujoco|main]

It builds the default object library (``objects_manifest.yaml``) with the real ``objects``
stage, samples the chosen object sets with the real ``sample`` stage on one grid (default the
issue's 16 points x 3 depths 30 mm apart x 4 rotations x 5 types) and runs
``SimulateStage.run_unit`` on every candidate in this one process. Object sets:

* ``tuning``: one train instance of each of the 17 procedural generators (``<generator>_000``,
  or the first train instance where ``_000`` is a test object): the only objects the grasp
  types, grasp centres and closing strategy are tuned on;
* ``report``: objects never used for tuning: the test split, the next train instance of each
  generator, and every imported mesh of the library. Every ``<generator>_000`` is left out
  of it (earlier tuning used them, mug_000 among them although it is a test object).

Printed per set: valid fraction of all candidates under ``success`` and under ``robust``, the
successes counted once per distinct grasp (``distinct_successes``: the re-centring can move two
candidates onto one grasp), per category and per grasp type (with the share of all valid grasps
beside the paper's Table I),
gate rejections; label stability (up to ``--recheck`` successes and as many simulated failures
per set re-run with every phase twice as long: success -> failure flips among successes and
failure -> success flips among failures, separately; and the same re-runs with the timestep 5 %
shorter, the protocol's numerical floor for that figure); with ``--shake-hazard N``, how many of N
successes each extra shake pulse per axis loses (1 -> 2 .. 3 -> 4); throughput in candidates/s per core
(process CPU time), the yield in robust grasps per core-second, the process CPU per outcome (robust,
success but not robust, each failure reason), and efficiency (share of the stage's time
spent inside MuJoCo: ``mj_step``, and the kinematic closing's ``mj_kinematics`` and ``mj_collision``),
the robustness re-test's extra cost (its steps over the other steps), and where the engine's time goes:
steps per candidate, and per protocol phase its steps, share of the engine's time, time per step and
solver iterations per step.
``bench/flip_motion.py`` re-runs the same draw of successes from a ``--dump``ed table, to see where
the flips fall and whether a tighter motion bound would catch them.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import tempfile
import time
import zlib
from collections import Counter, defaultdict
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
import pyarrow.parquet as pq
import yaml  # writes the seeded copy
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from graspforge.artifacts.objects import ObjectsReader
from graspforge.core.config import apply_overrides, config_from_dict, config_to_dict
from graspforge.core.yamlio import read_yaml
from graspforge.hand import HandSpec, load_hand
from graspforge.objectlib.procedural import GENERATORS
from graspforge.orchestration.executors import LocalExecutor
from graspforge.orchestration.runner import run_stage, unit_seed
from graspforge.sim import GraspSimulator, Protocol, SimObject
from graspforge.stages.objects import ObjectsConfig, ObjectsStage
from graspforge.stages.sample import SampleConfig, SampleStage
from graspforge.stages.simulate import SimulateConfig, SimulateStage
from graspforge.store.workspace import Artifact, Workspace

REPO = Path(__file__).resolve().parent.parent
#: Paper Table I: share of all valid grasps per type (%).
PAPER_SHARE = {"parallel_extension": 24.8, "pen_pinch": 13.7, "palmar_pinch": 4.6, "precision_sphere": 27.9,
               "medium_wrap": 29.0}


class EngineTimer:
    """Accumulates the time spent inside MuJoCo's engine calls while installed (a context manager):
    ``mj_step``, and the ``mj_kinematics`` + ``mj_collision`` of the kinematic closing. It splits that
    time, the steps and the solver's iterations (``solver_niter``: Newton's and, with the no-slip on, the
    no-slip's) by the protocol phase the simulator is in
    (``GraspSimulator.phase``, ``PHASES``): ``kinematic`` (the kinematic closing: no steps), ``close``
    (the press, the object welded), ``release`` and ``settle`` (gravity off), ``hold``, ``shake`` (its
    steps are one call each) and ``robust`` (the re-test).

    Calls are timed with ``time.perf_counter`` (no system call: ``process_time`` costs ~5 us a call
    here, ~4 % of the stage), and the timer's own bookkeeping after each call is measured too
    (``bookkeeping``), so ``simulate`` can leave it out of the stage's time."""

    ENGINE = ("mj_step", "mj_kinematics", "mj_collision")
    PHASES = GraspSimulator.PHASES

    def __init__(self) -> None:
        self.seconds = 0.0
        self.bookkeeping = 0.0
        #: phase -> [steps, s, solver iterations summed over steps]
        self.phases = {name: [0, 0.0, 0] for name in self.PHASES}
        #: outcome (the failure reason, "robust" or "success, not robust") -> [candidates, s of process CPU]
        self.outcomes: dict[str, list] = defaultdict(lambda: [0, 0.0])
        self._inner = {name: getattr(mujoco, name) for name in self.ENGINE}
        self._simulate = GraspSimulator.simulate
        self._sim: GraspSimulator | None = None  # the one simulating now

    def __enter__(self) -> EngineTimer:
        clock = time.perf_counter

        def timed(name, inner):
            def call(*args, **kwargs):
                t0 = clock()
                inner(*args, **kwargs)
                t1 = clock()
                self.seconds += t1 - t0
                data = args[1]
                if name == "mj_step":
                    nstep = kwargs.get("nstep", args[2] if len(args) > 2 else 1)
                    phase = self.phases[self._sim.phase]
                else:  # mj_kinematics + mj_collision: the kinematic closing's (and its re-centring's)
                    nstep, phase = 0, self.phases["kinematic"]
                phase[0] += nstep
                phase[1] += t1 - t0
                phase[2] += int(data.solver_niter[0]) * nstep
                self.bookkeeping += clock() - t1
            return call

        def simulate(sim, *args, **kwargs):
            self._sim = sim
            t0 = time.process_time()
            result = self._simulate(sim, *args, **kwargs)
            outcome = result.failure_reason or ("robust" if result.robust else "success, not robust")
            self.outcomes[outcome][0] += 1
            self.outcomes[outcome][1] += time.process_time() - t0
            return result

        for name, inner in self._inner.items():
            setattr(mujoco, name, timed(name, inner))
        GraspSimulator.simulate = simulate
        return self

    def __exit__(self, *exc: object) -> None:
        for name, inner in self._inner.items():
            setattr(mujoco, name, inner)
        GraspSimulator.simulate = self._simulate


def keep_main_solution_as_warm_start() -> list[int]:
    """An experiment (``--warm-start main``): replace ``mujoco.mj_step`` in this process by a
    step that, while the no-slip post-solver is on, warm-starts the next step from the main solver's
    own solution instead of the no-slip's corrected one. It runs the step's pieces: ``mj_step1``, the
    actuation and smooth acceleration, the constraint pass once without the no-slip (the main solution,
    kept), once with it from that solution, ``mj_sensorAcc``, ``mj_checkAcc``, the integrator (as
    ``mj_step2`` picks it); then writes the kept solution back as the warm start. RK4 steps as before.
    Returns [steps, main-solve iterations] of the steps it took, updated as they run (the engine timer
    sees the second pass's iterations)."""
    step, counts = mujoco.mj_step, [0, 0]
    implicit = (mujoco.mjtIntegrator.mjINT_IMPLICIT, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)

    def main_solution_step(model: mujoco.MjModel, data: mujoco.MjData, nstep: int = 1) -> None:
        noslip = model.opt.noslip_iterations
        if noslip == 0 or model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
            return step(model, data, nstep=nstep)
        integrate = mujoco.mj_implicit if model.opt.integrator in implicit else mujoco.mj_Euler
        qacc = np.empty(model.nv)  # the main solution of the step running
        for _ in range(nstep):
            mujoco.mj_step1(model, data)
            mujoco.mj_fwdActuation(model, data)
            mujoco.mj_fwdAcceleration(model, data)
            model.opt.noslip_iterations = 0
            mujoco.mj_fwdConstraint(model, data)
            qacc[:] = data.qacc
            counts[0] += 1
            counts[1] += int(data.solver_niter[0])
            model.opt.noslip_iterations = noslip
            data.qacc_warmstart[:] = qacc
            mujoco.mj_fwdConstraint(model, data)
            mujoco.mj_sensorAcc(model, data)
            mujoco.mj_checkAcc(model, data)
            integrate(model, data)
            data.qacc_warmstart[:] = qacc

    mujoco.mj_step = main_solution_step
    return counts


def seeded_manifest(manifest: Path, seed: int, out_dir: Path) -> Path:
    """A copy of ``manifest`` in ``out_dir`` whose procedural objects are drawn with ``seed`` (objects
    nobody has looked at: ``--procedural-seed``), its mesh paths made absolute so that it reads from there."""
    data = read_yaml(manifest)  # as the objects stage reads it
    for entry in data.get("objects") or []:
        if "mesh" in entry:
            entry["mesh"] = str((manifest.parent / entry["mesh"]).resolve())
    data["procedural"]["seed"] = seed
    out = out_dir / f"{manifest.stem}.seed{seed}.yaml"
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    return out


def object_sets(library: ObjectsReader) -> dict[str, list[str]]:
    """The tuning and report object ids (see the module docstring), in library order."""
    table = library.table.to_pydict()
    ids, splits, sources = table["id"], table["split"], table["source"]
    train = {i for i, s in zip(ids, splits) if s == "train"}
    tuning, extra, earlier = [], [], []
    for g in GENERATORS:
        pattern = re.compile(rf"^{re.escape(g)}_\d{{3}}$")
        instances = [i for i in ids if pattern.match(i) and i in train and i != f"{g}_000"]
        if f"{g}_000" in train:
            tuning.append(f"{g}_000")
        elif instances:
            tuning.append(instances.pop(0))
        extra += instances[:1]
        earlier.append(f"{g}_000")
    held_out = set(tuning) | set(earlier)  # every object any tuning has ever seen
    test = {i for i, s in zip(ids, splits) if s == "test" and i not in held_out}
    meshes = {i for i, src in zip(ids, sources) if src.startswith("file:")}
    report = [i for i in ids if i in test | set(extra) | meshes]
    return {"tuning": [i for i in ids if i in tuning], "report": report}


def simulate(config: SimulateConfig, inputs: dict[str, Artifact], out: Path) -> tuple[dict, float, float, EngineTimer]:
    """Run every unit in this process: (grasps table as pydict, stage process CPU s, stage wall s, the
    engine's time by phase); the timer's bookkeeping is left out of both stage times."""
    stage = SimulateStage()
    with EngineTimer() as engine:
        t0, w0 = time.process_time(), time.perf_counter()
        for unit in stage.units(config, inputs):
            stage.run_unit(config, inputs, unit, unit_seed(None, unit), out)
        cpu = time.process_time() - t0 - engine.bookkeeping
        wall = time.perf_counter() - w0 - engine.bookkeeping
    table = pq.read_table(out / "grasps").sort_by([("object_id", "ascending"), ("candidate", "ascending")])
    return table.to_pydict(), cpu, wall, engine


def set_rng(name: str, offset: int = 0) -> np.random.Generator:
    """The generator a set's re-runs are drawn with, from its own seed: a figure does not depend on the
    sets run before it (``offset`` gives a check a draw of its own)."""
    return np.random.default_rng(zlib.crc32(name.encode()) + offset)


def draw(mask: np.ndarray, n: int, rng: np.random.Generator) -> list[int]:
    """Up to ``n`` of the rows where ``mask`` holds, drawn with ``rng``, in row order."""
    return sorted(rng.permutation(np.flatnonzero(mask))[:n])


def resimulate(hand, library: ObjectsReader, protocol: Protocol, table: dict, rows,
               simulator: Callable[[HandSpec, SimObject, Protocol], GraspSimulator] = GraspSimulator) -> list:
    """The grasps table's ``rows`` (its wrist poses and types) simulated again under ``protocol``, one
    ``simulator`` per object: their ``GraspResult``s, in the order of ``rows``."""
    sims: dict[str, GraspSimulator] = {}
    out = []
    for i in rows:
        oid = table["object_id"][i]
        if oid not in sims:
            sims[oid] = simulator(hand, SimObject.from_record(library.object(oid)), protocol)
        out.append(sims[oid].simulate(table["grasp_type"][i], np.array(table["wrist_pos"][i], dtype=float),
                                      np.array(table["wrist_quat"][i], dtype=float)))
    return out


def recheck(hand, library: ObjectsReader, protocols: dict[str, Protocol], table: dict, n: int,
            rng: np.random.Generator) -> dict[str, dict[str, tuple[int, int]]]:
    """Re-run up to ``n`` successes and ``n`` simulated failures under each of ``protocols``: per
    protocol, flips (changed, re-run) for success -> failure, failure -> success and robust -> not robust."""
    success = np.array(table["success"])
    robust = np.array(table["robust"])
    simulated = np.array(table["failure_reason"]) != "pruned"
    picks = {
        "success -> failure": draw(success, n, rng),
        "failure -> success": draw(simulated & ~success, n, rng),
    }
    flips = {}
    for name, protocol in protocols.items():
        out = {key: [0, 0] for key in (*picks, "robust -> not robust")}
        for key, rows in picks.items():
            for i, r in zip(rows, resimulate(hand, library, protocol, table, rows)):
                out[key][0] += r.success != success[i]
                out[key][1] += 1
                if robust[i]:
                    out["robust -> not robust"][0] += not r.robust
                    out["robust -> not robust"][1] += 1
        flips[name] = {k: (v[0], v[1]) for k, v in out.items()}
    return flips


def shake_hazard(hand, library: ObjectsReader, protocol: Protocol, table: dict, n: int, rng: np.random.Generator,
                 max_cycles: int = 4) -> list[tuple[int, int, int]]:
    """Up to ``n`` successes re-run with 1 .. ``max_cycles`` shake pulses per axis (robust re-test off):
    per c, (c, failed with c + 1 pulses, passed with c). A criterion whose labels do not depend on the
    shake's length loses none from one c to the next; a constant loss per pulse is a total that drifts."""
    rows = draw(np.array(table["success"]), n, rng)
    base = dataclasses.replace(protocol, robust=dataclasses.replace(protocol.robust, enabled=False))
    ok = np.array([[r.success for r in resimulate(hand, library, dataclasses.replace(
        base, shake=dataclasses.replace(base.shake, cycles=c)), table, rows)] for c in range(1, max_cycles + 1)]).T
    return [(c, int((ok[:, c - 1] & ~ok[:, c]).sum()), int(ok[:, c - 1].sum())) for c in range(1, max_cycles)]


def stability_protocols(protocol: Protocol) -> dict[str, Protocol]:
    """The label-stability re-runs: the issue's check (every phase twice as long) and the protocol's
    numerical floor (the timestep 5 % shorter, every duration the same: a label that flips under it is
    decided by the integration, not by the grasp)."""
    return {
        "every phase 2x": dataclasses.replace(protocol, duration_scale=2.0),
        "timestep 0.95x (numerical floor)": dataclasses.replace(
            protocol, physics=dataclasses.replace(protocol.physics, timestep=0.95 * protocol.physics.timestep)),
    }


def fraction(num: int, den: int) -> str:
    return f"{100 * num / den:5.1f} %" if den else "    — "


#: Two successes of one object and grasp type are the same grasp when their wrists lie this close (m) ...
SAME_WRIST_M = 0.010
#: ... and their wrist quaternions (sign-aligned) this close: the re-centring can move two candidates to one grasp.
SAME_QUAT = 0.05


def distinct_successes(table: dict) -> int:
    """Successes counted once per grasp: connected components of the successes of each (object, type)
    whose wrists are within ``SAME_WRIST_M`` and whose quaternions are within ``SAME_QUAT``."""
    ok = np.array(table["success"], dtype=bool)
    objects, types = np.array(table["object_id"]), np.array(table["grasp_type"])
    wrists, quats = np.array(table["wrist_pos"]), np.array(table["wrist_quat"])
    count = 0
    for key in sorted(set(zip(objects[ok], types[ok]))):
        m = ok & (objects == key[0]) & (types == key[1])
        q = quats[m] * np.where(quats[m][:, :1] < 0, -1.0, 1.0)
        x = np.hstack([wrists[m] / SAME_WRIST_M, q / SAME_QUAT])
        pairs = np.array(sorted(cKDTree(x).query_pairs(1.0)), dtype=int).reshape(-1, 2)
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(x), len(x)))
        count += connected_components(graph, directed=False)[0]
    return count


def report(name: str, table: dict, categories: dict[str, str], hand) -> None:
    """Print the valid fractions of one set: overall, per category, per type, gates."""
    n = len(table["candidate"])
    success, robust = np.array(table["success"]), np.array(table["robust"])
    print(f"\n== {name}: {len(set(table['object_id']))} objects, {n} candidates")
    print(f"valid fraction: success {fraction(success.sum(), n)}, robust {fraction(robust.sum(), n)}")
    distinct = distinct_successes(table)
    print(f"distinct successes: {distinct} of {int(success.sum())} = {fraction(distinct, n).strip()} of the candidates "
          f"(re-centred successes within {SAME_WRIST_M * 1000:.0f} mm and the same orientation of another count once)")
    by_cat: dict[str, Counter] = defaultdict(Counter)
    for oid, s, r in zip(table["object_id"], success, robust):
        c = by_cat[categories[oid]]
        c["n"] += 1
        c["success"] += s
        c["robust"] += r
    print("per category  (objects)   success    robust")
    for cat in sorted(by_cat):
        c = by_cat[cat]
        k = len({o for o in table["object_id"] if categories[o] == cat})
        print(f"  {cat:<12} ({k:>2})     {fraction(c['success'], c['n'])}   {fraction(c['robust'], c['n'])}")
    types = np.array(table["grasp_type"])
    total_valid, total_robust = max(int(success.sum()), 1), max(int(robust.sum()), 1)
    print("per type            success    robust   share of valid grasps: success / robust / paper Table I")
    for t in hand.grasp_type_names:
        m = types == t
        print(f"  {t:<18} {fraction(success[m].sum(), m.sum())}   {fraction(robust[m].sum(), m.sum())}"
              f"   {100 * success[m].sum() / total_valid:5.1f} / {100 * robust[m].sum() / total_robust:5.1f}"
              f" / {PAPER_SHARE.get(t, float('nan')):4.1f} %")
    reasons = Counter(table["failure_reason"])
    print("failures:", ", ".join(f"{k or 'success'} {v}" for k, v in sorted(reasons.items())))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", default="tuning,report", help="comma-separated object sets: tuning, report")
    ap.add_argument("--points", type=int, default=16)
    ap.add_argument("--depths", type=int, default=3)
    ap.add_argument("--depth-step", type=float, default=0.03, help="metres between depths")
    ap.add_argument("--rotations", type=int, default=4)
    ap.add_argument("--recheck", type=int, default=1000,
                    help="successes (and failures) per set re-run at 2x (1,000: a 4 %% rate is known to +-0.65 points)")
    ap.add_argument("--shake-hazard", type=int, default=0,
                    help="successes per set re-run with 1-4 shake pulses per axis: labels lost per extra pulse "
                         "(0: off)")
    ap.add_argument("--objects", default="", help="only these comma-separated object ids (overrides --sets)")
    ap.add_argument("--manifest", type=Path, default=REPO / "objects_manifest.yaml",
                    help="objects manifest to build the library from (default the repository's; --procedural-seed "
                         "draws its procedural objects anew: objects nobody has seen)")
    ap.add_argument("--procedural-seed", type=int,
                    help="draw the manifest's procedural objects with this seed instead (1-4, measured so far: "
                         "objects nobody has looked at)")
    ap.add_argument("--workspace", type=Path, help="reuse this workspace (objects/sample artifacts are cached)")
    ap.add_argument("--dump", type=Path, help="write each set's grasps table to DUMP/<set>.parquet")
    ap.add_argument("--set", dest="overrides", action="append", default=[], help="simulate config KEY=VALUE")
    ap.add_argument("--sample-set", dest="sample_overrides", action="append", default=[],
                    help="sample config KEY=VALUE (e.g. rotation_reference=object)")
    ap.add_argument("--warm-start", choices=("mujoco", "main"), default="mujoco",
                    help="main: an experiment, the main solver's solution as the next step's warm start while the "
                         "no-slip is on (keep_main_solution_as_warm_start); mujoco: MuJoCo's own step")
    args = ap.parse_args()
    main_solve = keep_main_solution_as_warm_start() if args.warm_start == "main" else None
    stage_main_solve = [0, 0]  # [steps, main-solve iterations] inside the stage, with --warm-start main
    hand = load_hand()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        ws = Workspace(args.workspace or tmp / "ws")
        manifest = args.manifest if args.procedural_seed is None else seeded_manifest(
            args.manifest, args.procedural_seed, tmp)
        objects = run_stage(ObjectsStage(), ObjectsConfig(manifest=manifest), ws,
                            executor=LocalExecutor(2)).artifact
        library = ObjectsReader(objects)
        lib = library.table.to_pydict()
        categories = dict(zip(lib["id"], lib["category"]))
        sets = object_sets(library)
        chosen = {"objects": args.objects.split(",")} if args.objects else {k: sets[k] for k in args.sets.split(",")}
        for name, ids in chosen.items():
            print(f"{name}: {', '.join(ids)}")
        data = apply_overrides(config_to_dict(SimulateConfig()), args.overrides)
        config = dataclasses.replace(config_from_dict(SimulateConfig, data), objects=objects.ref)
        sample_config = config_from_dict(SampleConfig, apply_overrides(config_to_dict(SampleConfig(
            num_points=args.points, depths=args.depths, depth_step_m=args.depth_step, rotations=args.rotations)),
            args.sample_overrides))
        cpu = wall = engine = 0.0
        candidates = steps = robust_steps = robust = 0
        phases = {name: [0, 0.0, 0] for name in EngineTimer.PHASES}
        outcomes: dict[str, list] = defaultdict(lambda: [0, 0.0])
        for name, ids in chosen.items():
            grid = dataclasses.replace(sample_config, objects=objects.ref, object_ids=ids)
            sample = run_stage(SampleStage(), grid, ws, executor=LocalExecutor(2)).artifact
            inputs = {"candidates": sample, "objects": objects}
            before = list(main_solve or ())
            table, set_cpu, set_wall, set_engine = simulate(config, inputs, tmp / name)
            if main_solve:  # the stage's steps only, as the phase table: not the re-checks below
                stage_main_solve = [total + now - then
                                    for total, now, then in zip(stage_main_solve, main_solve, before)]
            if args.dump:
                args.dump.mkdir(parents=True, exist_ok=True)
                pq.write_table(pq.read_table(tmp / name / "grasps"), args.dump / f"{name}.parquet")
            cpu, wall, engine = cpu + set_cpu, wall + set_wall, engine + set_engine.seconds
            for outcome, counts in set_engine.outcomes.items():
                outcomes[outcome] = [total + part for total, part in zip(outcomes[outcome], counts)]
            for phase, counts in set_engine.phases.items():
                phases[phase] = [total + part for total, part in zip(phases[phase], counts)]
            candidates += len(table["candidate"])
            robust += sum(r is True for r in table["robust"])
            steps += int(np.sum(table["steps"]))
            robust_steps += int(np.sum(table["robust_steps"]))
            report(name, table, categories, hand)
            if args.recheck:
                flips = recheck(hand, library, stability_protocols(config.protocol), table, args.recheck, set_rng(name))
                for check, counts in flips.items():
                    print(f"label stability ({check}):",
                          "; ".join(f"{k} {c}/{m} = {fraction(c, m).strip()}" for k, (c, m) in counts.items()))
            if args.shake_hazard:
                hazard = shake_hazard(hand, library, config.protocol, table, args.shake_hazard, set_rng(name, 1))
                print("shake length: successes lost by one more pulse per axis:", "; ".join(
                    f"{c} -> {c + 1} {lost}/{held} = {fraction(lost, held).strip()}" for c, lost, held in hazard))
    print(f"\nmujoco {mujoco.__version__}; grid {args.points} points x {args.depths} depths "
          f"({args.depth_step * 1000:.0f} mm apart) x {args.rotations} rotations x {len(hand.grasp_types)} types")
    print(f"throughput: {candidates / cpu:,.1f} candidates/s/core ({candidates} candidates, {cpu:,.1f} s process CPU)")
    print(f"robust grasps per core-second: {robust / cpu:.3f} ({robust} robust of {candidates} candidates, "
          f"{cpu:,.1f} s process CPU)")
    print(f"efficiency: {engine / wall:.3f} (time inside MuJoCo (mj_step, mj_kinematics, mj_collision) / stage time; "
          f"stage {steps / cpu:,.0f} mj_step/s of process CPU)")
    spent = sum(seconds for _, seconds in outcomes.values())
    print("process CPU per outcome of the simulated candidates (share of all; ms per candidate):")
    for outcome, (n_outcome, seconds) in sorted(outcomes.items(), key=lambda item: -item[1][1]):
        print(f"  {outcome:22s} {n_outcome:6d} candidates  {seconds / max(spent, 1e-9):6.1%}  "
              f"{1e3 * seconds / n_outcome:6.2f} ms")
    print(f"robust re-test extra cost: {robust_steps / max(steps - robust_steps, 1):.3f} x the other steps")
    if main_solve:
        steps_main, iterations_main = stage_main_solve
        print(f"--warm-start main: the main solve took {iterations_main / max(steps_main, 1):.2f} Newton iterations "
              f"per step with the no-slip on (the table's are the second pass's: Newton's and the no-slip's)")
    print(f"steps per candidate: {steps / max(candidates, 1):.1f}; per phase (solver iterations: MuJoCo's "
          "solver_niter, Newton's and, from the release on, the no-slip's; bench/solver_iterations.py splits them):")
    for name, (n_steps, seconds, iterations) in phases.items():
        per_step = (f"  {1e6 * seconds / n_steps:6.1f} us/step  {iterations / n_steps:5.2f} solver iterations/step"
                    if n_steps else "")
        print(f"  {name:9s} {n_steps / max(candidates, 1):6.1f} steps/candidate  {seconds / max(engine, 1e-9):6.1%} "
              f"of the engine's time{per_step}")


if __name__ == "__main__":
    main()

"""Do simulate's robust labels hold with the wrist attached as evaluate attaches it?

Draws a seeded sample of a simulate artifact's robust labels, re-runs each in simulate's own protocol
(its ``protocol`` params, from the candidate's wrist pose: the label's ``wrist_pos`` less its
``wrist_shift``) with the palm attached as ``SceneExecutor`` attaches it (read off evaluate's compiled
scene model, ``execution.wrist``), and prints the share still robust with a 95 % Wilson interval. With
``--wrist rigid`` both attach it alike (``graspforge.sim.model.WRIST``): 100 % by construction, each re-run
the labelling run itself::

    python bench/wrist.py --workspace WS simulate:ID [--sample 300] [--seed 0] [--wrist weld|rigid]
        [--palm-scale 10]
"""

from __future__ import annotations

import argparse
import dataclasses
import typing
from typing import Any

import numpy as np
from compare_labels import wilson  # bench/compare_labels.py

from graspforge.artifacts.grasps import GraspsReader
from graspforge.artifacts.objects import ObjectsReader
from graspforge.core.config import config_from_dict
from graspforge.hand import load_hand
from graspforge.sim import GraspSimulator, SimObject
from graspforge.sim.execute import Execution, PlacedObject, SceneExecutor
from graspforge.sim.model import WRIST
from graspforge.stages.simulate import SimulateConfig
from graspforge.store.workspace import Workspace


def known(cls: type, data: dict[str, Any], where: str, retired: list[str]) -> dict[str, Any]:
    """``data`` with only the keys of the config dataclass ``cls`` (nested configs alike); the others'
    dotted names are appended to ``retired`` (switches retired since the artifact was made)."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    out = {}
    for key, value in data.items():
        if key not in fields:
            retired.append(f"{where}{key}")
        elif dataclasses.is_dataclass(hints[key]) and isinstance(value, dict):
            out[key] = known(hints[key], value, f"{where}{key}.", retired)
        else:
            out[key] = value
    return out


def evaluate_wrist(hand, obj: SimObject, config: SimulateConfig, execution: Execution) -> str:
    """How evaluate's scene model attaches the palm (``HandIndex.wrist``) under ``execution``, built on one
    object."""
    placed = PlacedObject(obj, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    return SceneExecutor(hand, [placed], (0.8, 0.8, 0.04), config.protocol, execution).index.wrist


def heavier(sim: GraspSimulator, scale: float) -> None:
    """Make ``sim``'s welded palm ``scale`` times heavier, translation and rotation (its free joint's
    armature: the palm's mass and principal inertia times ``scale - 1``)."""
    m, palm = sim.model, sim.gm.index.palm_body_id
    if sim.gm.index.wrist != "weld":
        raise SystemExit("--palm-scale needs --wrist weld")
    adr = m.jnt_dofadr[m.body_jntadr[palm]]
    m.dof_armature[adr:adr + 6] = np.r_[np.full(3, m.body_mass[palm]), m.body_inertia[palm]] * (scale - 1.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workspace", required=True)
    parser.add_argument("simulate", help="the simulate artifact whose robust labels are re-run")
    parser.add_argument("--sample", type=int, default=300, help="robust labels drawn (0: all)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--wrist", default=Execution().wrist, choices=("weld", "rigid"),
                        help="evaluate's execution.wrist (default: evaluate's default)")
    parser.add_argument("--palm-scale", type=float, default=1.0,
                        help="a welded palm this many times heavier (armature on its free joint): does a weld "
                             "that yields less keep more labels?")
    args = parser.parse_args()
    ws = Workspace(args.workspace)
    artifact = ws.resolve(args.simulate)
    grasps = GraspsReader(artifact)
    params = artifact.params
    if params["protocol"].get("wrist", WRIST) != WRIST:
        raise SystemExit(f"{artifact.ref} labelled with protocol.wrist={params['protocol']['wrist']}, not {WRIST}")
    retired: list[str] = []
    config = config_from_dict(SimulateConfig, known(SimulateConfig, params, "", retired), f"{artifact.ref} params")
    if retired:
        print(f"{artifact.ref}: params the code no longer has, left out: {', '.join(retired)}")
    library = ObjectsReader(ws.resolve(f"objects:{artifact.inputs['objects']}"))
    hand = load_hand(config.hand)
    columns = ["grasp_type", "robust", "wrist_pos", "wrist_shift", "wrist_quat"]
    rows = [(oid, r) for oid in grasps.object_ids for r in grasps.grasps(oid, columns).to_pylist() if r["robust"]]
    rng = np.random.default_rng(args.seed)
    chosen = sorted(rng.choice(len(rows), size=min(args.sample or len(rows), len(rows)), replace=False))
    sims: dict[str, GraspSimulator] = {}
    wrist = ""
    kept = 0
    for i in chosen:
        oid, r = rows[i]
        if oid not in sims:
            obj = SimObject.from_record(library.object(oid))
            wrist = evaluate_wrist(hand, obj, config, Execution(wrist=args.wrist))
            sims[oid] = GraspSimulator(hand, obj, config.protocol, wrist=wrist)
            if args.palm_scale != 1.0:
                heavier(sims[oid], args.palm_scale)
        pos = np.array(r["wrist_pos"], dtype=float) - np.array(r["wrist_shift"], dtype=float)
        kept += bool(sims[oid].simulate(r["grasp_type"], pos, np.array(r["wrist_quat"], dtype=float)).robust)
    n = len(chosen)
    lo, hi = wilson(kept, n)
    heavy = f", palm x{args.palm_scale:g}" if args.palm_scale != 1.0 else ""
    print(f"{args.simulate}: {n} of {len(rows)} robust labels re-run (seed {args.seed}), evaluate's wrist: "
          f"{wrist}{heavy}")
    print(f"robust labels still robust under evaluate's wrist: {kept}/{n} = {100 * kept / max(n, 1):.1f} % "
          f"[{100 * lo:.1f}, {100 * hi:.1f}]")


if __name__ == "__main__":
    main()

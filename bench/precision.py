"""Top-K precision in simulation: of the K grasps a method ranks highest in a view, how many hold?

For each view of a label artifact (``--split val``: the training run's validation views, train objects;
``test``: the test scenes, unseen objects), a method proposes its top ``--top-k`` grasps over the whole
view (the model: ``Predictor.predict``, μ = ``--mu``, no optimisation; ``labels``: the label targets decoded
through the same path, the learning ceiling; ``random``: random candidates on observed object points).
Each grasp on an object point is moved into that object's frame and simulated on the object alone with
the labels' own simulate protocol, without its re-centring (``--recentre`` allows it), judged by
``--criterion`` (robust, the labels' criterion, or success); a grasp on the table or the background is a
miss. Precision = hits / grasps proposed. Unlike the training run's ``val_top10_precision`` (a hit there
must lie within 1 cm and 15° of one of the sparse label poses), a hit here is a grasp that holds by the
dataset's own test::

    python bench/precision.py --workspace WS --model train:ID [--labels label:ID] [--split val|test]
        [--top-k 10] [--views 0] [--methods model,labels,random] [--criterion robust|success] [--seed 0]
        [--recentre]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from compare_labels import wilson  # bench/compare_labels.py
from wrist import known  # bench/wrist.py

from graspforge.artifacts.labels import LabelsReader
from graspforge.artifacts.model import ModelReader
from graspforge.artifacts.objects import ObjectsReader
from graspforge.artifacts.scenes import ScenesReader
from graspforge.artifacts.training_views import train_validation_views
from graspforge.artifacts.views import ViewsReader
from graspforge.core.config import config_from_dict
from graspforge.core.transforms import matrix_to_quat, quat_to_matrix
from graspforge.evaluation.methods import Observation, random_at
from graspforge.hand import load_hand
from graspforge.model.predict import GraspField
from graspforge.sim import GraspSimulator, SimObject
from graspforge.stages.simulate import SimulateConfig
from graspforge.store.workspace import Workspace


def view_keys(labels: LabelsReader, scenes: ScenesReader, split: str, train_params: dict) -> list[tuple[str, int]]:
    """The labelled views of ``split``: ``test`` scenes, or the training run's validation views (``val``)."""
    if split == "test":
        test = set(scenes.scene_ids("test"))
        return [v for v in labels.views() if v[0] in test]
    return train_validation_views(labels, scenes, float(train_params["val_fraction"]), int(train_params["seed"]))[1]


def proposals(method: str, predictor, seen: Observation, labels: LabelsReader, key: tuple[str, int], top_k: int,
              mu: float, rng: np.random.Generator, hand, clear_approach: bool = False
              ) -> list[tuple[int, int, np.ndarray, np.ndarray]]:
    """``method``'s top ``top_k`` grasps in the view: (object index or -1, type index, wrist_pos, wrist_quat),
    world frame; ``clear_approach``: the model's and the labels' (``Predictor.predict``)."""
    points = seen.points.astype(np.float32)
    if method == "random":
        rows = np.flatnonzero(seen.object_of(np.arange(len(points))) >= 0)
        if not len(rows):
            return []
        picks = random_at(hand, seen, rng.choice(rows, size=top_k, replace=len(rows) < top_k), rng)
        return [(c.object_index, c.type_index, c.wrist_pos, c.wrist_quat) for c in picks]
    if method == "model":
        grasps = predictor.predict(points, seen.cam_to_world, mu=mu, top_k=top_k, optimise=False,
                                   clear_approach=clear_approach)
    else:
        grasps = predictor.decode(points, GraspField.from_labels(labels.view(*key), rng), seen.cam_to_world,
                                  mu=mu, top_k=top_k, clear_approach=clear_approach)
    grasps = grasps[:top_k]
    owner = seen.object_of(np.array([g.point_row for g in grasps], dtype=int))
    return [(int(k), g.type_index, g.wrist_pos, g.wrist_quat) for g, k in zip(grasps, owner)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workspace", required=True)
    ap.add_argument("--model", required=True, help="train:ID")
    ap.add_argument("--labels", help="label:ID (default: the model's own training labels)")
    ap.add_argument("--split", choices=("val", "test"), default="val")
    ap.add_argument("--top-k", type=int, default=10)
    ap.add_argument("--views", type=int, default=0, help="at most this many views (0: all)")
    ap.add_argument("--methods", default="model,labels,random")
    ap.add_argument("--mu", type=float, default=0.0)
    ap.add_argument("--criterion", choices=("robust", "success"), default="robust")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--clear-approach", action="store_true",
                    help="drop the model's and the labels' grasps whose approach runs into the observed points")
    ap.add_argument("--recentre", action="store_true",
                    help="let simulate re-centre the wrist as it does for labels (default: the grasp as proposed)")
    args = ap.parse_args()
    ws = Workspace(args.workspace)
    model = ws.resolve(args.model)
    label_art = ws.resolve(args.labels or f"label:{model.inputs['labels']}")
    labels = LabelsReader(label_art)
    scenes = ScenesReader(ws.resolve(f"scene-build:{label_art.inputs['scenes']}"))
    views = ViewsReader(ws.resolve(f"render:{label_art.inputs['render']}"))
    library = ObjectsReader(ws.resolve(f"objects:{label_art.inputs['objects']}"))
    simulate = ws.resolve(f"simulate:{ws.resolve('collide:' + label_art.inputs['collide']).inputs['grasps']}")
    retired: list[str] = []
    config = config_from_dict(SimulateConfig, known(SimulateConfig, simulate.params, "", retired), simulate.ref)
    hand = load_hand(config.hand)
    protocol = config.protocol if args.recentre else dataclasses.replace(
        config.protocol, recentre=dataclasses.replace(config.protocol.recentre, trials=0))
    predictor = ModelReader(model).predictor()
    keys = view_keys(labels, scenes, args.split, model.params)
    if args.views:
        keys = keys[:args.views]
    sims: dict[str, GraspSimulator] = {}
    methods = args.methods.split(",")
    hits = {m: 0 for m in methods}
    proposed = {m: 0 for m in methods}
    on_table = {m: 0 for m in methods}
    start = time.process_time()
    for key in keys:
        scene = scenes.scene(key[0])
        seen = Observation.of_view(views, *key, np.array([p.instance for p in scene.objects], dtype=int))
        for m in methods:
            rng = np.random.default_rng((args.seed, int(key[0].split("_")[-1]), key[1], methods.index(m)))
            for k, t, pos, quat in proposals(m, predictor, seen, labels, key, args.top_k, args.mu, rng, hand,
                                             args.clear_approach):
                proposed[m] += 1
                if k < 0:
                    on_table[m] += 1
                    continue
                placed = scene.objects[k]
                if placed.object_id not in sims:
                    obj = SimObject.from_record(library.object(placed.object_id))
                    sims[placed.object_id] = GraspSimulator(hand, obj, protocol)
                rot, origin = placed.matrix[:3, :3], placed.matrix[:3, 3]
                local_pos = rot.T @ (np.asarray(pos, float) - origin)
                local_quat = matrix_to_quat(rot.T @ quat_to_matrix(np.asarray(quat, float)))
                r = sims[placed.object_id].simulate(hand.grasp_types[t].name, local_pos, local_quat)
                hits[m] += bool(r.robust if args.criterion == "robust" else r.success)
    print(f"{args.model} on {label_art.ref} ({args.split}: {len(keys)} views; simulate protocol of {simulate.ref},"
          f" criterion {args.criterion}; {time.process_time() - start:.0f} CPU s)")
    for m in methods:
        n = proposed[m]
        lo, hi = wilson(hits[m], n)
        print(f"top-{args.top_k} precision {m}: {hits[m]}/{n} = {100 * hits[m] / max(n, 1):.1f} % "
              f"[{100 * lo:.1f}, {100 * hi:.1f}] ({on_table[m]} on the table or background)")


if __name__ == "__main__":
    main()

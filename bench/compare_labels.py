"""Compare two simulate artifacts of the same candidates label by label: of A's ``robust`` (or ``success``)
grasps, the share that B labels the same, per grasp type and in all, with a 95 % Wilson interval.

Use it to bound what a protocol change does to the labels, e.g. the rigid wrist that labels the dataset
against the welded wrist that evaluate executes with (docs/evaluate.md "One wrist"):

    graspforge simulate --candidates sample:ID --set protocol.wrist=weld      # at a commit that has the weld
    python bench/compare_labels.py --workspace WS simulate:RIGID simulate:WELD

Run: ``python bench/compare_labels.py --workspace WS A B [--label robust|success]``
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from graspforge.artifacts.grasps import GraspsReader
from graspforge.store.workspace import Workspace


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of k successes in n trials."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    centre, half = p + z * z / (2 * n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return ((centre - half) / (1 + z * z / n), (centre + half) / (1 + z * z / n))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workspace", required=True)
    parser.add_argument("a", help="the reference simulate artifact")
    parser.add_argument("b", help="the simulate artifact of the same candidates under the change")
    parser.add_argument("--label", default="robust", choices=("robust", "success"))
    args = parser.parse_args()
    ws = Workspace(args.workspace)
    a, b = GraspsReader(ws.resolve(args.a)), GraspsReader(ws.resolve(args.b))
    if a.candidates_id != b.candidates_id:
        raise SystemExit(f"{args.a} and {args.b} simulated different candidates")
    kept, total = {}, {}
    for object_id in a.object_ids:
        ta, tb = (r.grasps(object_id, ["candidate", "type_index", args.label]) for r in (a, b))
        order_a, order_b = np.argsort(ta.column("candidate").to_numpy()), np.argsort(tb.column("candidate").to_numpy())
        la = ta.column(args.label).to_numpy(zero_copy_only=False)[order_a].astype(bool)
        lb = tb.column(args.label).to_numpy(zero_copy_only=False)[order_b].astype(bool)
        types = ta.column("type_index").to_numpy()[order_a]
        for t in np.unique(types[la]):
            mine = la & (types == t)
            kept[int(t)] = kept.get(int(t), 0) + int((mine & lb).sum())
            total[int(t)] = total.get(int(t), 0) + int(mine.sum())
    print(f"of {args.a}'s {args.label} grasps, labelled {args.label} by {args.b} too:")
    for t in sorted(total):
        lo, hi = wilson(kept[t], total[t])
        share = 100 * kept[t] / total[t]
        print(f"  type {t}: {kept[t]} of {total[t]} ({share:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}])")
    k, n = sum(kept.values()), sum(total.values())
    lo, hi = wilson(k, n)
    print(f"  all: {k} of {n} ({100 * k / max(n, 1):.1f} % [{100 * lo:.1f}, {100 * hi:.1f}])")


if __name__ == "__main__":
    main()

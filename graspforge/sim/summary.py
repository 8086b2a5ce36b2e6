"""The labels of many candidates counted: a unit's counts (``unit_counts``), an artifact's counts and
summary from its units' (``summarise``), and the summary as a table in the style of the paper's Table I
(``summary_table``)."""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from graspforge.hand import HandSpec
from graspforge.sim.model import actuator_table
from graspforge.sim.protocol import ROBUST_DIRECTIONS, Protocol
from graspforge.sim.result import FAILURE_REASONS, GATE_REASONS, GraspResult


def unit_counts(object_id: str, types: np.ndarray, results: list[GraspResult]) -> dict[str, Any]:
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


def summarise(unit_results: list[dict[str, Any]], hand: HandSpec, protocol: Protocol) -> tuple[dict, dict]:
    """(counts, summary) of a simulate artifact from its units' ``unit_counts``, in unit order: counts of
    candidates, pruned, simulated, valid, robust and steps; the summary's Table I (per grasp type of
    ``hand``), failures, gates, the robust re-test, the re-centred, fractions and the actuators."""
    per_type = {t: Counter() for t in hand.grasp_type_names}
    failures: Counter = Counter()
    first_failure: Counter = Counter()
    for r in unit_results:
        for t, c in r["by_type"].items():
            per_type[t].update(c)
        failures.update(r["failures"])
        first_failure.update(r["robust_first_failure"])
    totals = Counter()
    for c in per_type.values():
        totals.update(c)
    valid, robust, simulated = totals["success"], totals["robust"], totals["simulated"]
    counts = {
        "candidates": totals["candidates"],
        "pruned": totals["candidates"] - simulated,
        "simulated": simulated,
        "valid": valid,
        "robust": robust,
        "steps": totals["steps"],
        "robust_steps": totals["robust_steps"],
    }
    summary = {
        "table_i": [_type_row(t, c, valid, robust) for t, c in per_type.items()],
        "failures": {r: failures.get(r, 0) for r in FAILURE_REASONS},
        "gates": {g: failures.get(g, 0) for g in GATE_REASONS},
        "robust": {
            "tested": valid if protocol.robust.enabled else 0,
            "held_all": robust,
            "first_failure": {d: first_failure.get(d, 0) for d in protocol.robust.order},
        },
        "recentred": {"moved": totals["moved"], "valid": totals["moved_success"], "robust": totals["moved_robust"]},
        "valid_fraction": valid / totals["candidates"] if totals["candidates"] else 0.0,
        "robust_fraction": robust / totals["candidates"] if totals["candidates"] else 0.0,
        "mean_steps_per_simulated": totals["steps"] / simulated if simulated else 0.0,
        "actuators": actuator_table(hand, protocol),
    }
    return counts, summary


def _type_row(grasp_type: str, c: Counter, valid: int, robust: int) -> dict[str, Any]:
    """One grasp type's row of Table I (``valid`` and ``robust``: every type's total)."""
    return {
        "grasp_type": grasp_type, "candidates": c["candidates"], "simulated": c["simulated"], "valid": c["success"],
        "robust": c["robust"],
        "proportion": c["success"] / valid if valid else 0.0,
        "robust_proportion": c["robust"] / robust if robust else 0.0,
        "success_rate": c["success"] / c["simulated"] if c["simulated"] else 0.0,
        "robust_rate": c["robust"] / c["simulated"] if c["simulated"] else 0.0,
        "gates": {g: c[g] for g in GATE_REASONS},
        "recentred": {"moved": c["moved"], "valid": c["moved_success"], "robust": c["moved_robust"]},
    }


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

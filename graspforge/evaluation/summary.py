"""The benchmark's summary: every variant's metrics, the published tables beside them, the nightly gate.

``summarise`` turns the attempts and scene runs of every variant into ``summary.json`` (results) and the
timings into TC per variant (a measurement, ``measurements/timings.json``); ``gate`` compares two summaries.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from graspforge.evaluation import metrics
from graspforge.evaluation.scene_run import DIAGNOSES, STOPS, Variant

#: The paper's simulation results (Table II), printed beside ours: SR %, CR %, Int cm^3, TC s.
PAPER_TABLE_II = {"GraspIt!": (54.7, 51.8, 1.43, 40.0), "HGC-Net": (65.9, 73.8, 6.64, 0.25),
                  "paper (ours)": (71.2, 78.1, 9.26, 0.27)}
#: The paper's Table III (simulation, per grasp type in the hand's order: parallel extension, pen
#: pinch, palmar pinch, precision sphere, medium wrap): (Int cm^3, SR %, CR %) per variant.
PAPER_TABLE_III = {
    "w/o G.O. mu=0.1": ((6.40, 5.44, 5.52, 7.06, 6.85), (68.1, 29.2, 45.7, 79.6, 69.7),
                        (78.7, 31.6, 57.8, 89.5, 82.6)),
    "with G.O. mu=0.1": ((10.0, 8.28, 9.74, 9.81, 7.99), (79.1, 49.8, 58.3, 85.5, 78.4),
                         (85.3, 57.8, 67.6, 91.3, 86.7)),
    "with G.O. mu=0.5": ((11.1, 8.49, 9.08, 8.33, 7.44), (74.4, 43.6, 52.8, 80.3, 72.9),
                         (78.2, 49.5, 58.7, 84.7, 79.4)),
}
#: The paper's Table IV (the real robot, sequential protocol): SR %, CR %, SR(FG) %, CR(FG) %.
PAPER_TABLE_IV = {"HGC-Net": (57.8, 63.2, 21.9, 24.8), "ours mu=0.1": (70.1, 79.2, 29.6, 32.3),
                  "ours mu=0.5": (61.5, 65.3, 49.2, 56.3)}
PAPER_TABLES = {"II": PAPER_TABLE_II, "III": PAPER_TABLE_III, "IV": PAPER_TABLE_IV}


def _rows(table: pa.Table, label: str) -> pa.Table:
    return table.filter(pc.equal(table.column("variant"), label))


def summarise(variants: Sequence[Variant], attempts: pa.Table, scene_runs: pa.Table, *, n_boot: int, seed: int,
              type_names: Sequence[str]) -> dict[str, Any]:
    """Per variant label, every metric (``metrics.summarise``), the oracle's failures by diagnosis, a
    sequential variant's stops, and the paired difference to the random baseline of its protocol."""
    summary: dict[str, Any] = {}
    for v in variants:
        a, runs = _rows(attempts, v.label), _rows(scene_runs, v.label)
        m = metrics.summarise(a, runs, n_boot=n_boot, seed=seed, type_names=type_names)
        m["protocol"], m["method"] = v.protocol, v.method
        if v.method == "oracle":
            causes = a.filter(pc.invert(a.column("success"))).column("diagnosis").to_pylist()
            m["diagnoses"] = {cause: causes.count(cause) for cause in DIAGNOSES}
        if v.protocol == "sequential":
            stops = runs.column("stop").to_pylist()
            m["stops"] = {stop: stops.count(stop) for stop in STOPS}
            m["predictions"] = int(sum(runs.column("predictions").to_pylist()))
        baseline = next((b for b in variants if b.method == "random" and b.protocol == v.protocol), None)
        if baseline is not None and v.method != "random":
            m["vs_random"] = metrics.difference(a, _rows(attempts, baseline.label), runs, n_boot=n_boot, seed=seed)
        summary[v.label] = m
    return summary


def timing_summary(variants: Sequence[Variant], timings: pa.Table) -> dict[str, Any]:
    """Per variant label: ``tc_s`` (mean inference seconds per ranking), ``device`` and ``sim_cpu_s``
    (simulation CPU seconds per attempt) from the timings table (a measurement)."""
    out = {}
    for v in variants:
        t = _rows(timings, v.label)
        attempts = int(sum(t.column("attempts").to_pylist()))
        out[v.label] = {"tc_s": float(np.mean(t.column("inference_s").to_numpy())) if t.num_rows else 0.0,
                        "device": t.column("device")[0].as_py() if t.num_rows else "cpu",
                        "sim_cpu_s": float(sum(t.column("sim_cpu_s").to_pylist())) / max(attempts, 1)}
    return out


def gate(current: dict[str, Any], reference: dict[str, Any], max_drop: float) -> list[str]:
    """Regressions of ``current`` against ``reference`` (per-variant summaries): for each variant both
    hold, SR or CR (percentage points) more than ``max_drop`` below the reference's value, or below the
    lower end of the reference's 95 % interval while also below its value. Empty: the gate passes."""
    out = []
    for label in sorted(set(current) & set(reference)):
        for metric in ("sr", "cr"):
            now, ref = current[label][metric], reference[label][metric]
            if now["value"] is None or ref["value"] is None:
                continue
            drop = 100.0 * (ref["value"] - now["value"])
            below_ci = ref["ci95"] is not None and now["value"] < ref["ci95"][0]
            if drop > max_drop or (below_ci and drop > 0):
                out.append(f"{label} {metric.upper()} {100 * now['value']:.1f} % vs {100 * ref['value']:.1f} % "
                           f"(-{drop:.1f} points{', below its interval' if below_ci else ''})")
    return out


def headline(summary: dict[str, Any]) -> list[tuple[str, str, str, int]]:
    """(variant, SR text, CR text, attempts) of each parallel variant, in summary order: the lines a
    pipeline run ends with."""
    from graspforge.evaluation.report import interval_text

    return [(label, interval_text(m["sr"], ".1f", ".0f", "–"), interval_text(m["cr"], ".1f", ".0f", "–"),
             m["attempts"]) for label, m in summary.items() if m.get("protocol", "parallel") == "parallel"]

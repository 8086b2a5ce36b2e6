"""The evaluate stage's Markdown report and its PNG plots (matplotlib, Agg; docs/evaluate.md)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from graspforge.sim.execute import ATTEMPT_FAILURES as FAILURES


def interval_text(m: dict[str, Any], spec: str = ".1f", ci_spec: str = ".1f", sep: str = ", ") -> str:
    """``100 * m["value"]`` (a rate in %, or a difference in points) with its 95 % interval ``m["ci95"]``
    in brackets when there is one; "–" when the value is undefined."""
    if m["value"] is None:
        return "–"
    value, ci = format(100 * m["value"], spec), m.get("ci95")
    return f"{value} [{format(100 * ci[0], ci_spec)}{sep}{format(100 * ci[1], ci_spec)}]" if ci else value


def _pct(m: dict[str, Any]) -> str:
    return interval_text(m)


def delta_text(d: dict[str, Any]) -> str:
    """A paired difference (``metrics.difference``) in percentage points with its 95 % interval."""
    return interval_text(d, "+.1f", "+.1f")


def p_text(d: dict[str, Any]) -> str:
    """The difference's one-sided bootstrap p-value (share of resamples where it is <= 0)."""
    return "–" if d.get("p_not_better") is None else f"{d['p_not_better']:.3f}"


def _v(x: float | None, scale: float = 1.0, digits: int = 2) -> str:
    return "–" if x is None else f"{scale * x:.{digits}f}"


def write_report(path: Path, folder: Path, summary: dict[str, Any], attempts: pa.Table, type_names: Sequence[str],
                 paper: dict[str, dict[str, tuple]]) -> None:
    """Write ``path`` (Markdown) and its plots under ``folder`` (next to the grasp pictures already there);
    ``paper``: the published tables ``II`` (SR, CR, Int, TC), ``III`` (Int, SR, CR per type), ``IV`` (SR, CR,
    SR(FG), CR(FG)) by row label."""
    folder.mkdir(parents=True, exist_ok=True)
    sr_per_type(folder / "sr_per_type.png", summary, type_names)
    score_vs_success(folder / "score_vs_success.png", attempts, list(summary))
    rel = folder.name
    parallel = {k: m for k, m in summary.items() if m["protocol"] == "parallel"}
    sequential = {k: m for k, m in summary.items() if m["protocol"] == "sequential"}
    lines = ["# Evaluation report", "",
             "Simulated clutter benchmark (paper §VI-B/C). Rates in %, with the 95 % bootstrap interval over scenes. "
             "TC, the inference time, is a measurement of the run, not a result: `measurements/timings.json`.",
             ""]
    if parallel:
        lines += table_ii(parallel, paper["II"]) + table_iii(parallel, type_names, paper["III"])
    if sequential:
        lines += table_iv(sequential, paper["IV"])
    lines += against_random(summary)
    lines += ["", "## Failures per reason", "", "| variant | " + " | ".join(FAILURES) + " |",
              "|---|" + "---|" * len(FAILURES)]
    for label, m in summary.items():
        lines.append(f"| {label} | " + " | ".join(str(m["failures"].get(f, 0)) for f in FAILURES) + " |")
    lines += oracle_failures(attempts)
    lines += ["", "## Plots", "", f"![SR per grasp type]({rel}/sr_per_type.png)", "",
              f"![Score vs success]({rel}/score_vs_success.png)", "", "## Grasps at closure", ""]
    for kind in ("good", "failed"):
        pictures = sorted(p.name for p in folder.glob(f"*_{kind}*.png"))
        lines.append(f"{kind}: " + (" ".join(f"![{p}]({rel}/{p})" for p in pictures) if pictures else "none"))
        lines.append("")
    path.write_text("\n".join(lines) + "\n")


def table_ii(parallel: dict[str, Any], paper: dict[str, tuple]) -> list[str]:
    """Markdown lines: the parallel variants in the layout of the paper's Table II, then its published rows."""
    lines = ["## Table II layout (parallel protocol)", "",
             "| method | Int (cm³) | SR % | CR % | SR(FG) % | CR(FG) % | attempts | scenes |",
             "|---|---|---|---|---|---|---|---|"]
    for label, m in parallel.items():
        lines.append(f"| {label} | {_v(m['int_cm3'])} | {_pct(m['sr'])} | {_pct(m['cr'])} | {_pct(m['sr_fg'])} | "
                     f"{_pct(m['cr_fg'])} | {m['attempts']} | {m['scenes']} |")
    for label, (sr, cr, int_cm3, _) in paper.items():
        lines.append(f"| {label} (published) | {int_cm3:.2f} | {sr:.1f} | {cr:.1f} | | | | |")
    return lines


def table_iii(parallel: dict[str, Any], type_names: Sequence[str], paper: dict[str, tuple]) -> list[str]:
    """Markdown lines: Int, SR and CR per grasp type of the parallel variants (the paper's Table III)."""
    lines = ["", "## Table III layout (per grasp type, parallel protocol)", "",
             "| variant | metric | " + " | ".join(type_names) + " |", "|---|---|" + "---|" * len(type_names)]
    for label, m in parallel.items():
        per = m["per_type"]
        lines.append(f"| {label} | Int (cm³) | " + " | ".join(_v(per[n]["int_cm3"]) for n in type_names) + " |")
        for metric in ("sr", "cr"):
            lines.append(f"| | {metric.upper()} % | " + " | ".join(
                _pct({"value": per[n][metric], "ci95": per[n].get(f"{metric}_ci95")}) for n in type_names) + " |")
        lines.append("| | attempts | " + " | ".join(str(per[n]["attempts"]) for n in type_names) + " |")
    for label, rows in paper.items():
        if all(len(r) == len(type_names) for r in rows):
            for metric, values in zip(("Int (cm³)", "SR %", "CR %"), rows):
                first = f"{label} (published)" if metric.startswith("Int") else ""
                lines.append(f"| {first} | {metric} | " + " | ".join(f"{x:g}" for x in values) + " |")
    return lines


def _section(title: str, intro: str, columns: tuple[str, ...]) -> list[str]:
    """Markdown lines opening a section: its heading, an intro paragraph and a table's header rows."""
    return ["", f"## {title}", "", intro, "", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]


def table_iv(sequential: dict[str, Any], paper: dict[str, tuple]) -> list[str]:
    """Markdown lines: the sequential variants in the layout of the paper's Table IV (real robot)."""
    lines = _section("Table IV layout (sequential protocol)",
                     "Per scene: the best grasp, the lifted object removed, the view re-rendered, predict again, "
                     "until the scene is clear or the consecutive failures stop it (docs/evaluate.md).",
                     ("method", "SR %", "CR %", "SR(FG) %", "CR(FG) %", "attempts",
                      "scenes clear / failures / no grasp"))
    for label, m in sequential.items():
        st = m["stops"]
        lines.append(f"| {label} | {_pct(m['sr'])} | {_pct(m['cr'])} | {_pct(m['sr_fg'])} | {_pct(m['cr_fg'])} | "
                     f"{m['attempts']} | {st['clear']} / {st['failures']} / {st['no_grasp']} |")
    for label, (sr, cr, sr_fg, cr_fg) in paper.items():
        lines.append(f"| {label} (published, real robot) | {sr:.1f} | {cr:.1f} | {sr_fg:.1f} | {cr_fg:.1f} | | |")
    return lines


def against_random(summary: dict[str, Any]) -> list[str]:
    """Markdown lines: each variant's paired difference from the random baseline (none without one)."""
    compared = {k: m for k, m in summary.items() if "vs_random" in m}
    if not compared:
        return []
    lines = _section("Against the random baseline (paired over scenes)",
                     "Each variant minus the random baseline of its protocol, on the same scenes: the 95 % interval "
                     "resamples the scenes once for both, and P(not better) is the share of resamples where the "
                     "variant does not beat random.",
                     ("variant", "protocol", "ΔSR (points)", "P(not better)", "ΔCR (points)", "P(not better)"))
    for label, m in compared.items():
        d = m["vs_random"]
        cells = (delta_text(d["sr"]), p_text(d["sr"]), delta_text(d["cr"]), p_text(d["cr"]))
        lines.append(f"| {label} | {m['protocol']} | " + " | ".join(cells) + " |")
    return lines


def oracle_failures(attempts: pa.Table) -> list[str]:
    """Markdown lines: every failed attempt of the parallel oracle (the labels and the evaluation disagree there)."""
    a = attempts.filter(pc.and_(pc.equal(attempts.column("variant"), "oracle"),
                                pc.invert(attempts.column("success"))))
    if a.num_rows == 0:
        return []
    lines = ["", "### The oracle's failures", "",
             "The oracle executes the dataset's own robust grasps, so each of its failures is a disagreement "
             "between the labels (simulate, the object alone) and the evaluation (the whole scene). The cause "
             "comes from re-running the grasp on the object alone (docs/evaluate.md): neighbours, approach, "
             "closing, table, lift.", "",
             "| scene | object | type | reason | cause | approach error (mm) | object moved: approach, closure (mm) "
             "| contacts | lifted (cm) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in a.to_pylist():
        lines.append(f"| {r['scene_id']} | {r['object_id']} | {r['grasp_type']} | {r['failure_reason']} | "
                     f"{r['diagnosis']} | {1000 * r['approach_error_m']:.1f} | {1000 * r['moved_approach_m']:.1f}, "
                     f"{1000 * r['moved_closure_m']:.1f} | {r['n_contacts']} | {100 * r['lifted_m']:.1f} |")
    return lines


def _figure(width_in: float, height_in: float) -> tuple[Figure, Any]:
    """A headless figure (Agg canvas) with one axes."""
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots()


def _colour(i: int) -> Any:
    return colormaps["tab20"]((2 * i) % 20 + (i // 10) % 2)  # the dark shades first, then the light ones


def _legend(ax: Any) -> None:
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", title="variant")


def sr_per_type(path: Path, summary: dict[str, Any], type_names: Sequence[str]) -> None:
    """Grouped bars: SR per grasp type, one bar per variant with its 95 % interval (no bar: no attempt of
    that type; a stub: SR 0)."""
    labels = list(summary)
    fig, ax = _figure(max(7.5, 2.0 + 1.3 * len(type_names) + 0.08 * len(labels) * len(type_names)), 4.5)
    group = np.arange(len(type_names), dtype=float)
    width = 0.8 / max(len(labels), 1)
    for i, label in enumerate(labels):
        per = summary[label]["per_type"]
        x, sr, lo, hi = [], [], [], []
        for t, name in enumerate(type_names):
            if per[name]["sr"] is None:
                continue
            value, ci = 100 * per[name]["sr"], per[name].get("sr_ci95")
            x.append(group[t] - 0.4 + (i + 0.5) * width)
            sr.append(value)
            lo.append(value - 100 * ci[0] if ci else 0.0)
            hi.append(100 * ci[1] - value if ci else 0.0)
        ax.bar(x, [max(v, 0.8) for v in sr], width * 0.9, color=_colour(i), label=label,
               yerr=[lo, hi], error_kw={"elinewidth": 0.8, "capsize": 2, "ecolor": "0.3"})
    ax.set_xticks(group, [name.replace("_", " ") for name in type_names])
    ax.set(title="Success rate per grasp type (error bars: 95 % interval over scenes)",
           xlabel="grasp type (no bar: no attempt of that type; a stub: SR 0)", ylabel="SR %", ylim=(0, 100))
    ax.grid(True, axis="y", alpha=0.3)
    _legend(ax)
    fig.savefig(path, format="png", dpi=100, metadata={"Software": None})


def score_vs_success(path: Path, attempts: pa.Table, labels: Sequence[str], bins: int = 5) -> None:
    """Per variant, the success rate of its attempts in ``bins`` equal-count score bins (fewer attempts: one
    bin each), each drawn at its middle score rank from 0 (lowest) to 1, as connected points; a variant
    whose attempts share one score is one point."""
    fig, ax = _figure(9.5, 4.5)
    for i, label in enumerate(labels):
        a = attempts.filter(pc.equal(attempts.column("variant"), label))
        if a.num_rows == 0:
            continue
        score = a.column("score").to_numpy()
        success = a.column("success").to_numpy(zero_copy_only=False).astype(float)
        order = np.argsort(score, kind="stable")
        n_bins = 1 if np.ptp(score) == 0 else min(bins, len(order))  # one score (the oracle's): one point
        parts = [p for p in np.array_split(order, n_bins) if len(p)]
        x = (np.arange(len(parts)) + 0.5) / len(parts)  # each bin at its middle score rank, 0 (lowest) to 1
        ax.plot(x, [100 * success[p].mean() for p in parts], marker="o", color=_colour(i),
                label=f"{label} ({a.num_rows} attempts)")
    ax.set(title=f"Success rate against score (up to {bins} equal-count score bins per variant)",
           xlabel="score rank within the variant (0: lowest, 1: highest; one score: one point at 0.5)",
           ylabel="success %", ylim=(-3, 103), xlim=(0, 1))
    ax.grid(True, alpha=0.3)
    _legend(ax)
    fig.savefig(path, format="png", dpi=100, metadata={"Software": None})

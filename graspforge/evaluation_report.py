"""The evaluate stage's Markdown report and its PNG plots (drawn with Pillow; docs/evaluate.md)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from graspforge.sim.execute import ATTEMPT_FAILURES as FAILURES

#: Bar colours of the variants, in order (RGB; matplotlib's tab20, dark then light shades).
COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
           (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207), (174, 199, 232), (255, 187, 120),
           (152, 223, 138), (255, 152, 150), (197, 176, 213), (196, 156, 148), (247, 182, 210), (199, 199, 199),
           (219, 219, 141), (158, 218, 229)]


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
        lines += ["## Table II layout (parallel protocol)", "",
                  "| method | Int (cm³) | SR % | CR % | SR(FG) % | CR(FG) % | attempts | scenes |",
                  "|---|---|---|---|---|---|---|---|"]
        for label, m in parallel.items():
            lines.append(f"| {label} | {_v(m['int_cm3'])} | {_pct(m['sr'])} | {_pct(m['cr'])} | {_pct(m['sr_fg'])} | "
                         f"{_pct(m['cr_fg'])} | {m['attempts']} | {m['scenes']} |")
        for label, (sr, cr, int_cm3, _) in paper["II"].items():
            lines.append(f"| {label} (published) | {int_cm3:.2f} | {sr:.1f} | {cr:.1f} | | | | |")
        lines += ["", "## Table III layout (per grasp type, parallel protocol)", "",
                  "| variant | metric | " + " | ".join(type_names) + " |", "|---|---|" + "---|" * len(type_names)]
        for label, m in parallel.items():
            per = m["per_type"]
            lines.append(f"| {label} | Int (cm³) | " + " | ".join(_v(per[n]["int_cm3"]) for n in type_names) + " |")
            for metric in ("sr", "cr"):
                lines.append(f"| | {metric.upper()} % | " + " | ".join(
                    _pct({"value": per[n][metric], "ci95": per[n].get(f"{metric}_ci95")}) for n in type_names) + " |")
            lines.append("| | attempts | " + " | ".join(str(per[n]["attempts"]) for n in type_names) + " |")
        for label, rows in paper["III"].items():
            if all(len(r) == len(type_names) for r in rows):
                for metric, values in zip(("Int (cm³)", "SR %", "CR %"), rows):
                    first = f"{label} (published)" if metric.startswith("Int") else ""
                    lines.append(f"| {first} | {metric} | " + " | ".join(f"{x:g}" for x in values) + " |")
    if sequential:
        lines += ["", "## Table IV layout (sequential protocol)", "",
                  "Per scene: the best grasp, the lifted object removed, the view re-rendered, predict again, until "
                  "the scene is clear or the consecutive failures stop it (docs/evaluate.md).", "",
                  "| method | SR % | CR % | SR(FG) % | CR(FG) % | attempts | scenes clear / failures / no grasp |",
                  "|---|---|---|---|---|---|---|"]
        for label, m in sequential.items():
            st = m["stops"]
            lines.append(f"| {label} | {_pct(m['sr'])} | {_pct(m['cr'])} | {_pct(m['sr_fg'])} | {_pct(m['cr_fg'])} | "
                         f"{m['attempts']} | {st['clear']} / {st['failures']} / {st['no_grasp']} |")
        for label, (sr, cr, sr_fg, cr_fg) in paper["IV"].items():
            lines.append(f"| {label} (published, real robot) | {sr:.1f} | {cr:.1f} | {sr_fg:.1f} | {cr_fg:.1f} | | |")
    compared = {k: m for k, m in summary.items() if "vs_random" in m}
    if compared:
        lines += ["", "## Against the random baseline (paired over scenes)", "",
                  "Each variant minus the random baseline of its protocol, on the same scenes: the 95 % interval "
                  "resamples the scenes once for both, and P(not better) is the share of resamples where the "
                  "variant does not beat random.", "",
                  "| variant | protocol | ΔSR (points) | P(not better) | ΔCR (points) | P(not better) |",
                  "|---|---|---|---|---|---|"]
        for label, m in compared.items():
            d = m["vs_random"]
            cells = (delta_text(d["sr"]), p_text(d["sr"]), delta_text(d["cr"]), p_text(d["cr"]))
            lines.append(f"| {label} | {m['protocol']} | " + " | ".join(cells) + " |")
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


def _canvas(width: int, height: int) -> tuple[Any, Any]:
    from PIL import Image, ImageDraw

    image = Image.new("RGB", (width, height), "white")
    return image, ImageDraw.Draw(image)


def _axes(draw: Any, box: tuple[int, int, int, int], y_label: str) -> None:
    x0, y0, x1, y1 = box
    draw.line([(x0, y0), (x0, y1), (x1, y1)], fill="black")
    for frac in (0.0, 0.25, 0.5, 0.75, 1.0):
        y = y1 - frac * (y1 - y0)
        draw.line([(x0 - 4, y), (x0, y)], fill="black")
        draw.text((x0 - 34, y - 6), f"{100 * frac:.0f}", fill="black")
    draw.text((4, y0 - 18), y_label, fill="black")


def _legend(draw: Any, labels: Sequence[str], x: int, y: int) -> None:
    for i, label in enumerate(labels):
        c = COLOURS[i % len(COLOURS)]
        draw.rectangle([x, y + 14 * i, x + 10, y + 14 * i + 10], fill=c)
        draw.text((x + 14, y + 14 * i - 1), label, fill="black")


def sr_per_type(path: Path, summary: dict[str, Any], type_names: Sequence[str]) -> None:
    """Grouped bars: SR per grasp type, one bar per variant (no bar: no attempt of that type; a stub: SR 0)."""
    width, height = 160 + 130 * len(type_names), 360
    image, draw = _canvas(width, height)
    box = (50, 30, width - 150, height - 50)
    _axes(draw, box, "SR %")
    labels = list(summary)
    group = (box[2] - box[0]) / max(len(type_names), 1)
    bar = group * 0.8 / max(len(labels), 1)
    for t, name in enumerate(type_names):
        gx = box[0] + t * group + group * 0.1
        for i, label in enumerate(labels):
            sr = summary[label]["per_type"][name]["sr"]
            if sr is None:
                continue
            top = min(box[3] - sr * (box[3] - box[1]), box[3] - 2)  # SR 0: a 2-pixel stub, unlike no attempt
            draw.rectangle([gx + i * bar, top, gx + (i + 1) * bar - 2, box[3]], fill=COLOURS[i % len(COLOURS)])
        draw.text((gx, box[3] + 8), name.replace("_", " "), fill="black")
    _legend(draw, labels, box[2] + 10, box[1])
    image.save(path)


def score_vs_success(path: Path, attempts: pa.Table, labels: Sequence[str], bins: int = 5) -> None:
    """Per variant, the success rate of its attempts in ``bins`` equal-count score bins (x: bin's mean
    score rank from low to high), drawn as connected points; a variant with one score is one point."""
    width, height = 520, 360
    image, draw = _canvas(width, height)
    box = (50, 30, width - 150, height - 50)
    _axes(draw, box, "success %")
    draw.text((box[0], box[3] + 8), "score quantile: low -> high", fill="black")
    for i, label in enumerate(labels):
        a = attempts.filter(pc.equal(attempts.column("variant"), label))
        if a.num_rows == 0:
            continue
        score = a.column("score").to_numpy()
        success = a.column("success").to_numpy(zero_copy_only=False).astype(float)
        order = np.argsort(score, kind="stable")
        n_bins = 1 if np.ptp(score) == 0 else min(bins, len(order))  # one score (the oracle's): one point
        parts = [p for p in np.array_split(order, n_bins) if len(p)]
        xs = np.linspace(0.1, 0.9, len(parts)) if len(parts) > 1 else np.array([0.5])
        points = [(box[0] + x * (box[2] - box[0]), box[3] - success[p].mean() * (box[3] - box[1]))
                  for x, p in zip(xs, parts)]
        c = COLOURS[i % len(COLOURS)]
        if len(points) > 1:
            draw.line(points, fill=c, width=2)
        for x, y in points:
            draw.ellipse([x - 4, y - 4, x + 4, y + 4], fill=c)
    _legend(draw, labels, box[2] + 10, box[1])
    image.save(path)

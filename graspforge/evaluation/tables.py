"""The evaluate artifact's summary as terminal tables (rich): Tables II, III and IV's layouts beside the
published figures, every variant against random, the oracle's failures by cause."""

from __future__ import annotations

from typing import Any

from rich.console import Group
from rich.table import Table

from graspforge.evaluation.report import delta_text, interval_text, p_text
from graspforge.evaluation.scene_run import DIAGNOSES
from graspforge.evaluation.summary import PAPER_TABLE_II, PAPER_TABLE_III, PAPER_TABLE_IV, headline


def _pct(m: dict[str, Any]) -> str:
    return interval_text(m, ".1f", ".0f", "–")


def _num(v: float | None) -> str:
    return "–" if v is None else f"{v:.2f}"


def _failures(failures: dict[str, int]) -> str:
    return ", ".join(f"{reason} {n}" for reason, n in sorted(failures.items())) or "–"


def _tc(timings: dict[str, Any], label: str) -> str:
    t = timings.get(label)
    return "–" if t is None else f"{t['tc_s']:.3f} ({t['device']})"


def summary_tables(stored: dict[str, Any]) -> Group:
    """The tables of an evaluate manifest's ``summary`` (variants in their stored order)."""
    variants = {label: stored["variants"][label] for label in stored.get("order", [])}
    timings = stored.get("timings", {})
    parallel = {k: m for k, m in variants.items() if m.get("protocol", "parallel") == "parallel"}
    sequential = {k: m for k, m in variants.items() if m.get("protocol") == "sequential"}
    out: list[Table] = []
    if parallel:
        out += [_table_ii(parallel, timings), _table_iii(parallel, stored.get("types", []))]
    compared = {k: m for k, m in variants.items() if "vs_random" in m}
    if compared:
        out.append(_against_random(compared))
    oracles = {k: m for k, m in variants.items() if "diagnoses" in m}
    if oracles:
        t = Table("oracle variant", "failures", *DIAGNOSES, title="The oracle's failures by cause (re-run on "
                  "the object alone; docs/evaluate.md)", title_justify="left", box=None)
        for label, m in oracles.items():
            t.add_row(label, str(sum(m["diagnoses"].values())), *(str(m["diagnoses"][d]) for d in DIAGNOSES))
        out.append(t)
    if sequential:
        out.append(_table_iv(sequential, timings))
    return Group(*out)


def headline_table(stored: dict[str, Any], report: Any) -> Group:
    """SR and CR of every parallel variant (oracle, labels, random, model), and where the report is."""
    t = Table("method", "SR % [95 %]", "CR % [95 %]", "attempts", title="Result (parallel protocol)",
              title_justify="left", box=None)
    variants = {label: stored["variants"][label] for label in stored.get("order", [])}  # the report's order
    for label, sr, cr, attempts in headline(variants):
        t.add_row(label, sr, cr, str(attempts))
    return Group(t, f"report: {report}")


def _table_ii(parallel: dict[str, Any], timings: dict[str, Any]) -> Table:
    t = Table("method", "Int (cm³)", "SR %", "CR %", "SR(FG) %", "CR(FG) %", "TC (s)", "failures",
              title="Table II layout, parallel protocol (95 % bootstrap interval over scenes)",
              title_justify="left", box=None)
    for label, m in parallel.items():
        t.add_row(label, _num(m["int_cm3"]), _pct(m["sr"]), _pct(m["cr"]), _pct(m["sr_fg"]), _pct(m["cr_fg"]),
                  _tc(timings, label), _failures(m["failures"]))
    for label, (sr, cr, int_cm3, tc) in PAPER_TABLE_II.items():
        t.add_row(f"[dim]{label} (published)[/dim]", f"{int_cm3:.2f}", f"{sr:.1f}", f"{cr:.1f}", "", "", f"{tc:g}", "")
    return t


def _table_iii(parallel: dict[str, Any], names: list[str]) -> Table:
    t = Table("variant", "", *names, title="Table III layout (per grasp type, 95 % bootstrap interval over scenes)",
              title_justify="left", box=None)
    for label, m in parallel.items():
        per = m["per_type"]
        t.add_row(label, "Int (cm³)", *(_num(per[n]["int_cm3"]) for n in names))
        t.add_row("", "SR %", *(_pct({"value": per[n]["sr"], "ci95": per[n].get("sr_ci95")}) for n in names))
        t.add_row("", "CR %", *(_pct({"value": per[n]["cr"], "ci95": per[n].get("cr_ci95")}) for n in names))
    if len(names) == len(next(iter(PAPER_TABLE_III.values()))[0]):
        for label, rows in PAPER_TABLE_III.items():
            for metric, values in zip(("Int (cm³)", "SR %", "CR %"), rows):
                t.add_row(f"[dim]{label} (published)[/dim]" if metric.startswith("Int") else "",
                          f"[dim]{metric}[/dim]", *(f"[dim]{x:g}[/dim]" for x in values))
    return t


def _against_random(compared: dict[str, Any]) -> Table:
    t = Table("variant", "protocol", "ΔSR (points)", "P(not better)", "ΔCR (points)", "P(not better)",
              title="Against the random baseline, paired over the same resampled scenes (95 % interval)",
              title_justify="left", box=None)
    for label, m in compared.items():
        d = m["vs_random"]
        t.add_row(label, m["protocol"], delta_text(d["sr"]), p_text(d["sr"]), delta_text(d["cr"]), p_text(d["cr"]))
    return t


def _table_iv(sequential: dict[str, Any], timings: dict[str, Any]) -> Table:
    t = Table("method", "SR %", "CR %", "SR(FG) %", "CR(FG) %", "attempts", "scenes ended: clear / failures / "
              "no grasp", "TC (s)", title="Table IV layout, sequential protocol (95 % bootstrap interval over "
              "scenes)", title_justify="left", box=None)
    for label, m in sequential.items():
        stops = m["stops"]
        t.add_row(label, _pct(m["sr"]), _pct(m["cr"]), _pct(m["sr_fg"]), _pct(m["cr_fg"]), str(m["attempts"]),
                  f"{stops['clear']} / {stops['failures']} / {stops['no_grasp']}", _tc(timings, label))
    for label, (sr, cr, sr_fg, cr_fg) in PAPER_TABLE_IV.items():
        t.add_row(f"[dim]{label} (published, real robot)[/dim]", f"{sr:.1f}", f"{cr:.1f}", f"{sr_fg:.1f}",
                  f"{cr_fg:.1f}", "", "", "")
    return t

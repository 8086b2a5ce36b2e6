"""The loss-curve PNG of a training run (matplotlib, Agg): the loss terms per epoch on a log scale above the
validation ROC AUCs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FormatStrFormatter, MaxNLocator, NullFormatter


def loss_curve_png(path: Path, epochs: np.ndarray, losses: dict[str, np.ndarray], aucs: dict[str, np.ndarray],
                   fractions: dict[str, np.ndarray] | None = None) -> None:
    """Write ``path``: each loss term against epoch (log scale; a term with negative values drawn by its
    magnitude, marked in the legend) and each validation AUC and ``fractions`` (e.g. a top-K precision, drawn
    dashed on the same 0..1 axis; undefined epochs left out)."""
    fig = Figure(figsize=(9, 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    marker = "o" if len(epochs) < 30 else None
    for name, values in losses.items():
        shown = np.abs(values).astype(float)
        shown[shown == 0] = np.nan  # nothing to draw at zero on a log axis
        note = " (0, not drawn)" if not np.isfinite(shown).any() else " (magnitude)" if np.any(values < 0) else ""
        top.plot(epochs, shown, marker=marker, markersize=3, lw=2 if name == "total" else 1.2,
                 color="black" if name == "total" else None, label=name + note)
    drawn = np.concatenate([np.abs(v)[np.isfinite(v) & (v != 0)] for v in losses.values()] or [np.zeros(0)])
    if len(drawn):
        top.set_yscale("log")
        top.yaxis.set_major_formatter(FormatStrFormatter("%g"))
        # less than two decades: label the minor ticks too, else the axis may show one number
        top.yaxis.set_minor_formatter(FormatStrFormatter("%g") if drawn.max() < 100 * drawn.min() else NullFormatter())
    top.set(title="Training loss terms (mean per epoch)", ylabel="loss")
    top.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small")
    top.grid(True, which="major", alpha=0.3)
    for name, values in aucs.items():
        undefined = not np.isfinite(values).any()
        bottom.plot(epochs, values, marker=marker, markersize=3, label=name + (" (undefined)" if undefined else ""))
    for name, values in (fractions or {}).items():
        bottom.plot(epochs, values, marker=marker, markersize=3, ls="--", color="black", label=name)
    if not any(np.isfinite(v).any() for v in aucs.values()):
        bottom.text(0.5, 0.25, "no AUC defined: a validation class is missing", transform=bottom.transAxes,
                    ha="center", color="grey")
    bottom.axhline(0.5, color="grey", lw=0.8, ls="--", label="chance (0.5)")
    bottom.set(title="Validation ROC AUC" + (" and " + ", ".join(fractions) if fractions else ""), xlabel="epoch",
               ylabel="AUC / fraction", ylim=(0.0, 1.0))
    bottom.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small")
    bottom.grid(True, alpha=0.3)
    bottom.xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.savefig(path, format="png", dpi=100, metadata={"Software": None})

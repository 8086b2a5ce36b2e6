"""The benchmark's metrics from a table of grasp attempts (paper §VI-B, Tables II–IV; docs/evaluate.md).

One method's attempts (one row per executed grasp) and its scenes give:

- **SR** = successful attempts / attempts;
- **CR** = objects removed (at least one successful attempt on them) / objects in the scenes;
- **Int** = mean hand–scene interpenetration volume at closure (cm^3) over the attempts whose physics
  stayed valid;
- **SR(FG)** / **CR(FG)**: the same over objects that have an affordance box, where a success counts
  only with the centroid of its hand–object contacts inside the box (``in_affordance``);
- per grasp type (Table III): SR and Int over the attempts of that type, CR over the objects that got
  an attempt of that type (removed by a success of that type);
- a 95 % bootstrap interval over scenes beside SR, CR and the FG rates, overall and per type: scenes
  are drawn with replacement ``n_boot`` times and each rate is recomputed as a ratio of sums;
- **paired differences** of two methods run on the same scenes (``difference``: e.g. the model minus
  the random baseline): SR and CR of A minus those of B, with the 95 % interval over the same
  resampled scenes for both and the share of resamples where A does not beat B (a one-sided
  bootstrap p-value). Two methods' intervals may overlap while their paired difference excludes 0:
  the scenes that are hard for one are hard for the other.

Attempt columns read: ``scene_id``, ``object_index``, ``type_index``, ``success``, ``in_affordance``,
``has_affordance``, ``failure_reason``, ``interpenetration_cm3``. Scene columns: ``scene_id``,
``n_objects``, ``n_affordance_objects``. Rates are fractions in [0, 1]; None where undefined.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pyarrow as pa

#: Per-scene sums, in this column order: the numerators and denominators of every rate.
_SUMS = ("successes", "attempts", "removed", "objects", "fg_successes", "fg_attempts", "fg_removed", "fg_objects")
RATES = {"sr": ("successes", "attempts"), "cr": ("removed", "objects"),
         "sr_fg": ("fg_successes", "fg_attempts"), "cr_fg": ("fg_removed", "fg_objects")}


def _columns(attempts: pa.Table) -> dict[str, np.ndarray]:
    names = ("scene_id", "object_index", "type_index", "success", "in_affordance", "has_affordance",
             "failure_reason", "interpenetration_cm3")
    return {n: attempts.column(n).to_numpy(zero_copy_only=False) for n in names}


def scene_sums(attempts: pa.Table, scenes: pa.Table) -> np.ndarray:
    """(S, 8) int64: per scene (in ``scenes``' order) the sums of ``_SUMS``."""
    a = _columns(attempts)
    scene_ids = scenes.column("scene_id").to_pylist()
    row = {s: i for i, s in enumerate(scene_ids)}
    out = np.zeros((len(scene_ids), len(_SUMS)), dtype=np.int64)
    out[:, 3] = scenes.column("n_objects").to_numpy()
    out[:, 7] = scenes.column("n_affordance_objects").to_numpy()
    s = np.array([row[x] for x in a["scene_id"]], dtype=np.int64)
    success, fg = a["success"].astype(bool), a["has_affordance"].astype(bool)
    fg_success = success & fg & a["in_affordance"].astype(bool)
    np.add.at(out[:, 0], s, success)
    np.add.at(out[:, 1], s, 1)
    np.add.at(out[:, 4], s, fg_success)
    np.add.at(out[:, 5], s, fg)
    for col, mask in ((2, success), (6, fg_success)):
        removed = {(int(x), int(k)) for x, k in zip(s[mask], a["object_index"][mask])}
        for x, _ in removed:
            out[x, col] += 1
    return out


def _ratio(num: np.ndarray, den: np.ndarray) -> Any:
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.maximum(den, 1), np.nan)


def _value(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


def summarise(attempts: pa.Table, scenes: pa.Table, *, n_boot: int = 1000, seed: int = 0,
              type_names: Sequence[str] = ()) -> dict[str, Any]:
    """Every metric of one method: ``{sr, cr, sr_fg, cr_fg: {value, ci95: [lo, hi]}, int_cm3, attempts,
    objects, failures: {reason: n}, per_type: {name: {sr, cr, sr_ci95, cr_ci95, int_cm3, attempts}}}``."""
    sums = scene_sums(attempts, scenes)
    draws = _draws(len(sums), n_boot, seed)
    total = sums.sum(axis=0)
    out: dict[str, Any] = {}
    for name, (num, den) in RATES.items():
        i, j = _SUMS.index(num), _SUMS.index(den)
        out[name] = {"value": _value(_ratio(np.array(total[i]), np.array(total[j]))),
                     "ci95": _interval(sums[:, i], sums[:, j], draws)}
    a = _columns(attempts)
    valid = a["failure_reason"] != "unstable_physics"
    out["int_cm3"] = _value(a["interpenetration_cm3"][valid].mean()) if valid.any() else None
    out["attempts"], out["objects"], out["scenes"] = int(total[1]), int(total[3]), len(sums)
    reasons, counts = np.unique(a["failure_reason"][~a["success"].astype(bool)], return_counts=True)
    out["failures"] = {str(r): int(n) for r, n in zip(reasons, counts)}
    out["per_type"] = per_type(attempts, type_names, scenes.column("scene_id").to_pylist(), draws)
    return out


def _draws(n_scenes: int, n_boot: int, seed: int) -> np.ndarray:
    """(n_boot, n_scenes) int: scene rows drawn with replacement, one resample per row ((0, 0) without scenes)."""
    if not n_scenes:
        return np.zeros((0, 0), dtype=int)
    return np.random.default_rng(seed).integers(0, n_scenes, size=(n_boot, n_scenes))


def _resampled(num: np.ndarray, den: np.ndarray, draws: np.ndarray) -> np.ndarray:
    """(B,) sum(num) / sum(den) over each resample of ``draws`` (B, S) (per-scene sums ``num``, ``den`` (S,));
    NaN where a resample leaves the ratio undefined."""
    return _ratio(num[draws].sum(axis=1), den[draws].sum(axis=1)) if len(draws) else np.zeros(0)


def _percentiles(samples: np.ndarray) -> list[float] | None:
    """The 2.5th and 97.5th percentiles of the defined ``samples``; None when none is."""
    samples = samples[np.isfinite(samples)]
    return [float(np.percentile(samples, 2.5)), float(np.percentile(samples, 97.5))] if len(samples) else None


def _interval(num: np.ndarray, den: np.ndarray, draws: np.ndarray) -> list[float] | None:
    """The 95 % bootstrap interval of sum(num) / sum(den) over the resampled scenes ``draws`` (B, S)
    (per-scene sums ``num``, ``den`` (S,)); None when no resample defines the ratio."""
    return _percentiles(_resampled(num, den, draws))


def difference(a: pa.Table, b: pa.Table, scenes: pa.Table, *, n_boot: int = 1000,
               seed: int = 0) -> dict[str, Any]:
    """SR and CR of method ``a`` minus method ``b`` (their attempts on the same ``scenes``), each as
    ``{value, ci95: [lo, hi], p_not_better}``: the 95 % interval over ``n_boot`` resamples of the scenes
    (one draw shared by both methods) and the share of resamples where the difference is <= 0."""
    sums_a, sums_b = scene_sums(a, scenes), scene_sums(b, scenes)
    draws = _draws(len(scenes), n_boot, seed)
    total_a, total_b = sums_a.sum(axis=0), sums_b.sum(axis=0)
    out: dict[str, Any] = {}
    for name in ("sr", "cr"):
        i, j = (_SUMS.index(k) for k in RATES[name])
        value = _ratio(np.array(total_a[i]), np.array(total_a[j])) - _ratio(np.array(total_b[i]), np.array(total_b[j]))
        samples = _resampled(sums_a[:, i], sums_a[:, j], draws) - _resampled(sums_b[:, i], sums_b[:, j], draws)
        defined = samples[np.isfinite(samples)]
        out[name] = {"value": _value(value), "ci95": _percentiles(samples),
                     "p_not_better": float(np.mean(defined <= 0)) if len(defined) else None}
    return out


def per_type(attempts: pa.Table, type_names: Sequence[str], scene_ids: Sequence[str] = (),
             draws: np.ndarray | None = None) -> dict[str, dict[str, Any]]:
    """Table III: per grasp type (``type_index`` into ``type_names``) SR, CR and Int (see module
    docstring), and with ``draws`` (B, S) resampled rows of ``scene_ids`` the 95 % intervals of SR
    and CR (``sr_ci95``, ``cr_ci95``) over the same resampled scenes as the overall rates."""
    a = _columns(attempts)
    row = {sc: i for i, sc in enumerate(scene_ids)}
    out = {}
    for t, name in enumerate(type_names):
        mask = a["type_index"] == t
        if not mask.any():
            out[name] = {"sr": None, "cr": None, "sr_ci95": None, "cr_ci95": None, "int_cm3": None, "attempts": 0}
            continue
        success = a["success"][mask].astype(bool)
        keys = list(zip(a["scene_id"][mask], a["object_index"][mask]))
        removed = {k for k, ok in zip(keys, success) if ok}
        valid = a["failure_reason"][mask] != "unstable_physics"
        sums = np.zeros((len(row), 4), dtype=np.int64)  # successes, attempts, removed, objects tried
        boot = draws is not None and len(row) > 0
        if boot:
            for (sc, _), ok in zip(keys, success):
                sums[row[sc], :2] += (ok, 1)
            for sc, _ in set(keys):
                sums[row[sc], 3] += 1
            for sc, _ in removed:
                sums[row[sc], 2] += 1
        out[name] = {"sr": float(success.mean()), "cr": len(removed) / len(set(keys)),
                     "sr_ci95": _interval(sums[:, 0], sums[:, 1], draws) if boot else None,
                     "cr_ci95": _interval(sums[:, 2], sums[:, 3], draws) if boot else None,
                     "int_cm3": float(a["interpenetration_cm3"][mask][valid].mean()) if valid.any() else None,
                     "attempts": int(mask.sum())}
    return out

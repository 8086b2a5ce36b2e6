"""Optional MLflow logging of a stage run (``--mlflow URI`` on ``train`` and ``evaluate``; the ``mlflow`` extra).

mlflow is imported only when a URI is given. ``require`` runs in a stage's ``validate``, so without the
package the command stops before any work with one line (exit 3). ``log_run`` records one MLflow run in the
experiment named after the stage: parameters, metrics (a series per step where given), the artifact id
and the git commit as tags.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

from graspforge.core.errors import InvalidInputError
from graspforge.store.workspace import git_commit


def require(uri: str) -> None:
    """Raise ``InvalidInputError`` (exit 3) when ``uri`` is given and mlflow cannot be imported."""
    if not uri:
        return
    try:
        import mlflow  # noqa: F401
    except ImportError:
        raise InvalidInputError(f"--mlflow {uri}: mlflow is not installed (pip install 'graspforge[mlflow]')") from None


def metric_name(name: str) -> str:
    """``name`` with every character MLflow refuses in a metric or parameter key replaced by ``_``."""
    return re.sub(r"[^A-Za-z0-9_\-. /]", "_", name)


def flatten(values: Mapping[str, Any], prefix: str = "", expand_lists: bool = False) -> dict[str, Any]:
    """Nested mappings → one level, keys joined by dots; ``expand_lists``: list items too, keyed by their
    index (an interval ``[lo, hi]`` → ``.0``, ``.1``)."""
    out: dict[str, Any] = {}
    items = enumerate(values) if isinstance(values, (list, tuple)) else values.items()
    for key, value in items:
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) or (expand_lists and isinstance(value, (list, tuple))):
            out.update(flatten(value, f"{name}.", expand_lists))
        else:
            out[name] = value
    return out


def log_run(uri: str, stage: str, artifact_id: str, params: Mapping[str, Any], metrics: Mapping[str, float],
            series: Sequence[Mapping[str, float]] = ()) -> None:
    """One run in experiment ``graspforge-<stage>`` at tracking URI ``uri``: ``params`` (nested, flattened),
    ``metrics`` (final values), ``series`` (one mapping per step, logged with its index as the step); tags
    ``graspforge.artifact`` = ``<stage>:<id>`` and ``graspforge.git_commit``. Non-finite values are skipped."""
    import mlflow

    mlflow.set_tracking_uri(uri)
    mlflow.set_experiment(f"graspforge-{stage}")
    with mlflow.start_run(run_name=f"{stage}:{artifact_id[:16]}"):
        mlflow.set_tags({"graspforge.artifact": f"{stage}:{artifact_id}", "graspforge.git_commit": git_commit() or ""})
        mlflow.log_params({metric_name(k): v for k, v in flatten(params).items()})
        for step, row in enumerate(series):
            mlflow.log_metrics(_finite(row), step=step)
        mlflow.log_metrics(_finite(metrics))


def _finite(values: Mapping[str, float]) -> dict[str, float]:
    return {metric_name(k): float(v) for k, v in values.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)}

"""Objective metric names, parsed in one place: ``val/...`` or ``progress/[<scenario>/]<metric>``.

``val/frac_pos_closer``, ``val/loss``, ... are logged by the trainer at every validation (the paper selects on
them). ``progress/<metric>`` is a progress metric of EVALUATION.md, read from the evaluation's
``metrics.json``: ``progress/spearman`` is the mean over every scored demo (the ``all`` row),
``progress/nominal/mae`` the mean of one scenario's row.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from foldlab.sweep.errors import SweepError

__all__ = ["ObjectiveMetric", "default_direction", "parse_metric", "progress_value"]

PROGRESS_PREFIX = "progress/"
# Metrics that get better as they fall; everything else defaults to `maximize`.
_MINIMIZED = ("loss", "mae", "final_err", "err", "error")


@dataclass(frozen=True)
class ObjectiveMetric:
    """A parsed metric name. For ``progress/...``: the evaluation row (``all`` unless named) and metric."""

    name: str
    row: str | None = None
    metric: str | None = None

    @property
    def is_progress(self) -> bool:
        return self.row is not None


def parse_metric(name: Any, where: str = "objective.metric", *, check_known: bool = True) -> ObjectiveMetric:
    """Check a metric name; a progress metric must be one the evaluation computes (when ``check_known``)."""
    if not isinstance(name, str) or not name:
        raise SweepError(f"{where}: expected a metric name such as val/frac_pos_closer")
    if not name.startswith(PROGRESS_PREFIX):
        return ObjectiveMetric(name)
    parts = name.split("/")[1:]
    if len(parts) not in (1, 2) or not all(parts):
        raise SweepError(f"{where}: {name!r}: expected progress/<metric> or progress/<scenario>/<metric>")
    from foldlab.evaluate.harness import ALL_ROW, PROGRESS_METRICS

    if check_known and parts[-1] not in PROGRESS_METRICS:
        raise SweepError(
            f"{where}: {name!r}: unknown progress metric {parts[-1]!r}; "
            f"accepted: {', '.join(PROGRESS_METRICS)}"
        )
    row = ALL_ROW if len(parts) == 1 else parts[0]
    return ObjectiveMetric(name, row=row, metric=parts[-1])


def default_direction(metric: str) -> str:
    """``minimize`` for losses and errors, ``maximize`` for everything else.

    A progress metric (``progress/...``) takes the direction EVALUATION.md gives it.
    """
    last = metric.replace(".", "/").rsplit("/", 1)[-1].lower()
    if metric.startswith(PROGRESS_PREFIX):
        from foldlab.evaluate.metrics import HIGHER_IS_BETTER

        if last in HIGHER_IS_BETTER:
            return "maximize" if HIGHER_IS_BETTER[last] else "minimize"
    return "minimize" if any(last == m or last.endswith("_" + m) for m in _MINIMIZED) else "maximize"


def row_value(metrics: Mapping[str, Any], row: str, metric: str) -> float | None:
    """The method's mean ``metric`` in evaluation row ``row`` of a ``metrics.json``; None when absent."""
    summary = ((metrics.get("rows") or {}).get(row, {}).get("method") or {}).get(metric)
    value = summary.get("mean") if isinstance(summary, Mapping) else summary
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    return float(value)


def progress_value(metrics: Mapping[str, Any], metric: str) -> float:
    """Read ``progress/<metric>`` or ``progress/<scenario>/<metric>`` from an evaluation's metrics.json."""
    parsed = parse_metric(metric, check_known=False)
    if not parsed.is_progress:
        raise SweepError(f"objective.metric {metric!r}: not a progress/ metric")
    assert parsed.row is not None and parsed.metric is not None
    rows = metrics.get("rows") or {}
    if parsed.row not in rows:
        raise SweepError(
            f"objective.metric {metric!r}: no row {parsed.row!r} in the evaluation (rows: {sorted(rows)})"
        )
    value = row_value(metrics, parsed.row, parsed.metric)
    if value is None:
        got = (rows[parsed.row].get("method") or {}).get(parsed.metric)
        got = got.get("mean") if isinstance(got, Mapping) else got
        have = sorted(rows[parsed.row].get("method") or {})
        raise SweepError(
            f"objective.metric {metric!r}: {parsed.metric!r} is not a number in row {parsed.row!r} "
            f"(got {got!r}; "
            f"metrics there: {have}; ground-truth metrics need progress.csv in the val split)"
        )
    return value

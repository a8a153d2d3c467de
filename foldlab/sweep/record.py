"""What a trial keeps of its evaluation: every scenario's verdict and the method's mean metrics.

Stored as trial user attributes (so every storage has them, and ``--report`` reads them back):
``foldlab:verdicts`` (scenario -> ``pass``/``fail``/``reported``/``n/a``) and ``foldlab:metrics``
(``<row>/<metric>`` -> the method's mean over the row's demos, ``embedding/<metric>`` for the embedding's).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from foldlab.sweep.metric import row_value

__all__ = ["METRICS_ATTR", "VERDICTS_ATTR", "evaluation_record", "passed", "record_evaluation"]

VERDICTS_ATTR = "foldlab:verdicts"
METRICS_ATTR = "foldlab:metrics"
PASSED = "passed"  # the column with the number of passed verdicts


def evaluation_record(metrics: Mapping[str, Any]) -> tuple[dict[str, str], dict[str, float]]:
    """``(verdicts, metrics)`` of one evaluation's ``metrics.json`` (see the module doc)."""
    from foldlab.evaluate.harness import ALL_ROW, PROGRESS_METRICS

    verdicts: dict[str, str] = {}
    values: dict[str, float] = {}
    for row, rec in (metrics.get("rows") or {}).items():
        if row != ALL_ROW:
            verdicts[row] = str((rec.get("verdict") or {}).get("status", "n/a"))
        for name in PROGRESS_METRICS:
            v = row_value(metrics, row, name)
            if v is not None:
                values[f"{row}/{name}"] = v
    embedding = metrics.get("embedding") or {}
    for name, v in embedding.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            values[f"embedding/{name}"] = float(v)
    for scenario, cell in (embedding.get("align_kendall_by_scenario") or {}).items():
        if cell.get("value") is not None:
            values[f"embedding/align_kendall/{scenario}"] = float(cell["value"])
    return verdicts, values


def record_evaluation(trial: Any, metrics: Mapping[str, Any]) -> None:
    """Keep an evaluation's verdicts and metrics with ``trial`` (an Optuna trial)."""
    verdicts, values = evaluation_record(metrics)
    trial.set_user_attr(VERDICTS_ATTR, verdicts)
    trial.set_user_attr(METRICS_ATTR, values)


def passed(verdicts: Mapping[str, str]) -> int:
    """How many verdicts passed."""
    return sum(1 for status in verdicts.values() if status == "pass")

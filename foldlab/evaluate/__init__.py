"""Evaluation of a trained progress metric: the metrics, baselines and verdicts of EVALUATION.md, the
harness that computes them on a dataset (``foldlab evaluate``), its report and plots.

``metrics``, ``baselines`` and ``verdicts`` are pure functions on numpy arrays; ``harness`` runs a
checkpoint through :mod:`foldlab.embed` and :mod:`foldlab.progress`.
"""

from __future__ import annotations

from typing import Any

from foldlab.evaluate import baselines, metrics, verdicts

__all__ = ["EvalOptions", "baselines", "evaluate_checkpoint", "evaluate_index", "metrics", "verdicts"]


def __getattr__(name: str) -> Any:
    # The harness pulls in the data and progress stages; import it only when asked for.
    if name in ("EvalOptions", "evaluate_checkpoint", "evaluate_index"):
        from foldlab.evaluate import harness

        return getattr(harness, name)
    raise AttributeError(f"module 'foldlab.evaluate' has no attribute {name!r}")

"""Evaluation of a trained progress metric: the metrics, baselines and verdicts of EVALUATION.md, the
harness that computes them on a dataset (``foldlab evaluate``), its report and plots.

``metrics``, ``baselines``, ``verdicts`` and ``band`` are pure functions on numpy arrays; ``harness`` scores
the test split with a :class:`foldlab.session.Session`, ``embedding`` and ``cost`` add their figures, and
``report`` writes the files.
"""

from __future__ import annotations

from typing import Any

from foldlab.evaluate import baselines, metrics, verdicts

_HARNESS = ("EvalOptions", "evaluate_checkpoint", "evaluate_index", "evaluate_session")

__all__ = [*_HARNESS, "baselines", "metrics", "verdicts"]


def __getattr__(name: str) -> Any:
    # The harness pulls in the data and progress stages; import it only when asked for.
    if name in _HARNESS:
        from foldlab.evaluate import harness

        return getattr(harness, name)
    raise AttributeError(f"module 'foldlab.evaluate' has no attribute {name!r}")

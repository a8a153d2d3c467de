"""What an evaluation is asked to do: :class:`EvalOptions` (the scoring options plus the evaluation's own)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from foldlab.errors import FoldlabError
from foldlab.session import ScoringOptions, SessionError

__all__ = ["EvalOptions", "EvaluationError"]


class EvaluationError(SessionError):
    """An evaluation that cannot run as asked (no test demos, no experts, bad option)."""


@dataclass
class EvalOptions(ScoringOptions):
    """How the demos are scored and what is computed; every field is recorded in ``metrics.json``.

    aligner, fusion, max_step, cameras, coordinate: see :class:`foldlab.session.ScoringOptions`.
    split: which split is scored (``test``). limit: score at most this many demos (quick looks).
    plots: write ``progress_<demo>.png`` for at most ``max_plots`` demos.
    probe_demos: train demos embedded for ``probe_r2``/``phase_acc`` (a seeded sample; 0 switches them off).
    pairs: demo pairs sampled for ``align_kendall``/``cycle_consistency``.
    cost_frames: frames of the first demo timed for the cost figures.
    alarm_rate: the off-track alarm's false-alarm rate, calibrated on the val split (:mod:`foldlab.alarm`).
    """

    error: ClassVar[type[FoldlabError]] = EvaluationError

    split: str = "test"
    limit: int | None = None
    plots: bool = True
    max_plots: int = 60
    plot_points: int = 5
    probe_demos: int = 20
    pairs: int = 100
    cost_frames: int = 100
    alarm_rate: float = 0.05
    seed: int = 0
    progress_bar: bool | None = None  # None: shown on a terminal only

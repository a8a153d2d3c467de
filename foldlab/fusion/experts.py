"""Expert fusion: many experts' progress estimates for a frame -> one progress value.

Every strategy takes ``progress`` (C, T) — candidate ``c``'s progress for query frame ``t``, a
candidate being an expert (or an (expert, camera) pair with per-camera alignment) — and ``cost`` (C, T),
the cost of that candidate's fit (lower is better), and returns a ``Fused``. Candidates whose cost is
not finite (no admissible alignment) are ignored; a frame with none left gets NaN.

Registered in ``foldlab.registry.FUSIONS``:

* ``paper`` (paper §4.3, DESIGN.md §5): fit scores ``s_c = 1 / cost_c``; reject candidates whose
  progress lies more than ``threshold`` robust deviations from the median — ``|p_c - median| >
  threshold * 1.4826 * MAD`` (Leys et al. 2013: MAD scaled by 1.4826 to estimate a standard deviation;
  ``threshold=2.5`` is their "moderately conservative" choice and foldlab's default, 3 the "very
  conservative" one); ``progress = sum_kept s_c p_c / sum_kept s_c``. When MAD is 0 (more than half
  the candidates agree exactly), only those that agree are kept.
* ``weighted``: the paper's reciprocal-cost weights without the rejection.
* ``median``: the median of the candidates' progress (ignores costs).
* ``best``: the progress of the candidate with the lowest cost.
* ``mean``: the unweighted mean.

A custom strategy subclasses ``ExpertFusion`` and registers with ``@FUSIONS.register(name=...)``.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from foldlab.aligners.kernels import column_medians, column_sums
from foldlab.errors import FoldlabError
from foldlab.registry import FUSIONS

__all__ = [
    "BestFusion",
    "ExpertFusion",
    "Fused",
    "MeanFusion",
    "MedianFusion",
    "PaperFusion",
    "WeightedFusion",
    "check_inputs",
]

MAD_SCALE = 1.4826  # 1 / Phi^-1(3/4): makes the MAD a consistent estimate of a normal's sigma


@dataclass(frozen=True)
class Fused:
    """Fused progress (T,), the candidates kept per frame (C, T) and their weights (C, T; 0 if dropped)."""

    progress: np.ndarray
    kept: np.ndarray
    weights: np.ndarray


def check_inputs(progress: np.ndarray, cost: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate (C, T) arrays (a (C,) pair is taken as T = 1); return them and the valid-cost mask."""
    p = np.asarray(progress, dtype=np.float64)
    c = np.asarray(cost, dtype=np.float64)
    if p.ndim == 1:
        p = p[:, None]
    if c.ndim == 1:
        c = c[:, None]
    if p.ndim != 2 or p.shape != c.shape or p.shape[0] == 0:
        raise FoldlabError(
            f"fusion: expected progress and cost of one shape (candidates, frames) with >= 1 candidate; "
            f"got progress {np.shape(progress)} and cost {np.shape(cost)}"
        )
    if np.isnan(p).any():
        raise FoldlabError("fusion: progress holds NaN")
    if (c < 0).any():
        raise FoldlabError(f"fusion: costs must be >= 0; got a minimum of {c.min()}")
    return p, c, np.isfinite(c)


class ExpertFusion(abc.ABC):
    """Combines candidates' progress (C, T) and fit costs (C, T) into one progress curve (T,)."""

    @abc.abstractmethod
    def fuse(self, progress: np.ndarray, cost: np.ndarray) -> Fused:
        """Fuse; see the module docstring for the conventions."""

    def __call__(self, progress: np.ndarray, cost: np.ndarray) -> Fused:
        return self.fuse(progress, cost)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({args})"


def _colsum(a: np.ndarray) -> np.ndarray:
    # Candidate by candidate, so that a frame's result does not depend on how many frames are fused at
    # once: a stream then gives bit for bit what the offline causal readout gives.
    return column_sums(np.ascontiguousarray(a, dtype=np.float64))


def _weighted(p: np.ndarray, w: np.ndarray, kept: np.ndarray) -> Fused:
    w = np.where(kept, w, 0.0)
    total = _colsum(w)
    with np.errstate(invalid="ignore", divide="ignore"):
        w = w / total
        out = _colsum(w * p)
    out[total == 0] = np.nan
    return Fused(out, kept, np.nan_to_num(w, nan=0.0))


def _fit_scores(cost: np.ndarray, valid: np.ndarray, eps: float) -> np.ndarray:
    # A perfect fit (cost 0) gets the score of cost eps rather than an infinite weight.
    return np.where(valid, 1.0 / np.maximum(np.where(valid, cost, 1.0), eps), 0.0)


@FUSIONS.register(name="paper")
class PaperFusion(ExpertFusion):
    """Reciprocal-cost weights over the candidates kept by median-absolute-deviation rejection.

    Args:
        threshold: reject candidates more than ``threshold`` scaled MADs from the median (2.5 or 3).
        scale: MAD consistency constant (1.4826 for normally distributed estimates).
        eps: smallest cost used for a fit score, so that a perfect fit does not get infinite weight.
    """

    def __init__(self, threshold: float = 2.5, scale: float = MAD_SCALE, eps: float = 1e-12) -> None:
        if not threshold > 0:
            raise FoldlabError(f"threshold: expected a number > 0 (in scaled MADs); got {threshold!r}")
        self.threshold = float(threshold)
        self.scale = float(scale)
        self.eps = float(eps)

    def fuse(self, progress: np.ndarray, cost: np.ndarray) -> Fused:
        p, c, valid = check_inputs(progress, cost)
        med = column_medians(p, valid)
        dev = np.abs(p - med)
        mad = column_medians(dev, valid)
        with np.errstate(invalid="ignore"):
            kept = valid & (dev <= self.threshold * self.scale * mad)
        return _weighted(p, _fit_scores(c, valid, self.eps), kept)


@FUSIONS.register(name="weighted")
class WeightedFusion(ExpertFusion):
    """The paper's reciprocal-cost weights over every candidate, without outlier rejection."""

    def __init__(self, eps: float = 1e-12) -> None:
        self.eps = float(eps)

    def fuse(self, progress: np.ndarray, cost: np.ndarray) -> Fused:
        p, c, valid = check_inputs(progress, cost)
        return _weighted(p, _fit_scores(c, valid, self.eps), valid)


@FUSIONS.register(name="mean")
class MeanFusion(ExpertFusion):
    """The unweighted mean of the candidates' progress."""

    def fuse(self, progress: np.ndarray, cost: np.ndarray) -> Fused:
        p, _, valid = check_inputs(progress, cost)
        return _weighted(p, np.ones_like(p), valid)


@FUSIONS.register(name="median")
class MedianFusion(ExpertFusion):
    """The median of the candidates' progress; costs are ignored. ``weights``: 1 / (valid candidates), for
    reporting."""

    def fuse(self, progress: np.ndarray, cost: np.ndarray) -> Fused:
        p, _, valid = check_inputs(progress, cost)
        out = column_medians(p, valid)
        n = valid.sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(valid, 1.0 / n, 0.0)
        return Fused(out, valid, w)


@FUSIONS.register(name="best")
class BestFusion(ExpertFusion):
    """The progress of the candidate with the lowest fit cost (the first one on ties)."""

    def fuse(self, progress: np.ndarray, cost: np.ndarray) -> Fused:
        p, c, valid = check_inputs(progress, cost)
        best = np.argmin(np.where(valid, c, np.inf), axis=0)
        cols = np.arange(p.shape[1])
        kept = np.zeros_like(valid)
        kept[best, cols] = valid[best, cols]
        out = np.where(kept.any(axis=0), p[best, cols], np.nan)
        return Fused(out, kept, kept.astype(np.float64))

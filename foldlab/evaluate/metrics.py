"""The metrics of EVALUATION.md, as pure functions on numpy arrays.

Progress metrics compare a predicted progress curve with the true one (``progress.csv``) frame by frame;
embedding metrics (``align_kendall``, ``cycle_consistency``, ``probe_r2``, ``phase_acc``) judge frozen
per-frame embeddings as TCC (Dwibedi et al. 2019) does. Every function takes plain arrays and returns a
Python ``float``; a value that is undefined (e.g. a rank correlation with a constant series) is ``nan``,
and the summaries skip ``nan`` values.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

from foldlab.errors import FoldlabError

__all__ = [
    "EMBEDDING_METRICS",
    "GT_METRICS",
    "PROGRESS_METRICS",
    "HIGHER_IS_BETTER",
    "align_kendall",
    "align_kendall_pairs",
    "cycle_consistency",
    "cycle_consistency_pairs",
    "drop_from_peak",
    "final_err",
    "kendall",
    "mae",
    "nearest_neighbours",
    "phase_acc",
    "probe_r2",
    "progress_metrics",
    "rise_after_progress",
    "spearman",
    "summarize",
    "voc",
]

#: The per-demo progress metrics, in the order every table shows them; GT_METRICS need ``progress.csv``.
PROGRESS_METRICS = (
    "spearman", "kendall", "mae", "final_err", "voc", "rise_after_progress", "drop_from_peak",
    "final_progress",
)
GT_METRICS = ("spearman", "kendall", "mae", "final_err", "rise_after_progress")
#: The embedding metrics (TCC's and the linear probes).
EMBEDDING_METRICS = ("align_kendall", "align_kendall_ceiling", "cycle_consistency", "probe_r2", "phase_acc")

# Direction of each metric, so that a summary knows which tail holds the bad demos.
HIGHER_IS_BETTER: dict[str, bool] = {
    "spearman": True,
    "kendall": True,
    "mae": False,
    "final_err": False,
    "voc": True,
    "rise_after_progress": False,
    "drop_from_peak": True,
    "final_progress": True,
    "align_kendall": True,
    "align_kendall_ceiling": True,
    "cycle_consistency": True,
    "probe_r2": True,
    "phase_acc": True,
}


def _pair(pred: np.ndarray, true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(pred, dtype=np.float64).ravel()
    t = np.asarray(true, dtype=np.float64).ravel()
    if p.shape != t.shape:
        raise FoldlabError(f"predicted and true progress differ in length: {p.size} vs {t.size} frames")
    if p.size == 0:
        raise FoldlabError("empty progress series")
    return p, t


def _constant(x: np.ndarray) -> bool:
    return bool(x.size < 2 or np.all(x == x[0]))


def spearman(pred: np.ndarray, true: np.ndarray) -> float:
    """Spearman rank correlation of ``pred`` and ``true`` (average ranks for ties); nan if one is constant."""
    p, t = _pair(pred, true)
    if _constant(p) or _constant(t):
        return math.nan
    return float(stats.spearmanr(p, t).statistic)


def kendall(pred: np.ndarray, true: np.ndarray) -> float:
    """Kendall's tau-b (ties in either series corrected for); nan if either series is constant."""
    p, t = _pair(pred, true)
    if _constant(p) or _constant(t):
        return math.nan
    return float(stats.kendalltau(p, t, variant="b").statistic)


def mae(pred: np.ndarray, true: np.ndarray) -> float:
    """Mean absolute error between predicted and true progress (both in [0, 1])."""
    p, t = _pair(pred, true)
    return float(np.mean(np.abs(p - t)))


def _tail(n: int, fraction: float) -> int:
    return max(1, int(math.ceil(fraction * n)))


def final_err(pred: np.ndarray, true: np.ndarray, fraction: float = 0.05) -> float:
    """Absolute error at the end of the demo: mean of ``|pred - true|`` over the last ``fraction`` of frames
    (at least one frame), so that a single noisy last frame does not decide it."""
    p, t = _pair(pred, true)
    k = _tail(p.size, fraction)
    return float(np.mean(np.abs(p[-k:] - t[-k:])))


def voc(pred: np.ndarray) -> float:
    """Value-Order Correlation (GVL, Ma et al. 2024): Spearman of the prediction with the frame index."""
    p = np.asarray(pred, dtype=np.float64).ravel()
    return spearman(p, np.arange(p.size, dtype=np.float64))


def _max_rise(x: np.ndarray) -> float:
    """Largest ``x[u] - x[s]`` with ``s <= u`` (the biggest upward move; 0 for a non-increasing series)."""
    if x.size == 0:
        return 0.0
    return float(np.max(x - np.minimum.accumulate(x)))


def rise_after_progress(pred: np.ndarray, true: np.ndarray, tol: float = 1e-6) -> float:
    """How far the prediction rises after the last real progress (fake fold, random motion cases).

    The last real progress is the last frame at which the true progress increases by more than ``tol``;
    the result is the largest upward move of the prediction from that frame to the end (a rise followed by
    a fall still counts). With no real progress at all, the whole demo is searched.
    """
    p, t = _pair(pred, true)
    up = np.flatnonzero(np.diff(t) > tol)
    start = int(up[-1] + 1) if up.size else 0
    return _max_rise(p[start:])


def drop_from_peak(pred: np.ndarray, fraction: float = 0.05) -> float:
    """Fall of the prediction from its peak to the end (end = mean over the last ``fraction`` of frames)."""
    p = np.asarray(pred, dtype=np.float64).ravel()
    k = _tail(p.size, fraction)
    return float(np.max(p) - np.mean(p[-k:]))


def final_progress(pred: np.ndarray, fraction: float = 0.05) -> float:
    """The prediction at the end (mean over the last ``fraction`` of frames): the task-quality cases compare
    it across scenarios (a worse result should end lower)."""
    p = np.asarray(pred, dtype=np.float64).ravel()
    return float(np.mean(p[-_tail(p.size, fraction) :]))


def progress_metrics(pred: np.ndarray, true: np.ndarray | None) -> dict[str, float]:
    """Every per-demo progress metric: ``voc``, ``drop_from_peak`` and ``final_progress`` always, the rest
    given ``true``."""
    out = {"voc": voc(pred), "drop_from_peak": drop_from_peak(pred), "final_progress": final_progress(pred)}
    if true is not None:
        out.update(
            spearman=spearman(pred, true),
            kendall=kendall(pred, true),
            mae=mae(pred, true),
            final_err=final_err(pred, true),
            rise_after_progress=rise_after_progress(pred, true),
        )
    return out


# -- embedding metrics ---------------------------------------------------------------------------------
def nearest_neighbours(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For every row of ``a`` (N, d), the index of its nearest row of ``b`` (M, d) in Euclidean distance."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise FoldlabError(f"expected embeddings (N, d) and (M, d); got {a.shape} and {b.shape}")
    # |a|^2 - 2ab + |b|^2; |a|^2 is constant per row and does not change the argmin.
    d = (b * b).sum(1)[None, :] - 2.0 * a @ b.T
    return np.argmin(d, axis=1)


def align_kendall(a: np.ndarray, b: np.ndarray) -> float:
    """TCC's alignment Kendall's tau for one ordered pair: each frame of ``a`` is mapped to its nearest
    neighbour in ``b``; the tau-b of those indices against ``a``'s frame order (nan if all map to one
    frame)."""
    nn = nearest_neighbours(a, b)
    return kendall(np.arange(nn.size, dtype=np.float64), nn.astype(np.float64))


def cycle_consistency(a: np.ndarray, b: np.ndarray, tolerance: int = 1) -> float:
    """Fraction of frames t of ``a`` with ``|nn_back(nn_fwd(t)) - t| <= tolerance`` through ``b``."""
    fwd = nearest_neighbours(a, b)
    back = nearest_neighbours(b, a)
    t = np.arange(fwd.size)
    return float(np.mean(np.abs(back[fwd] - t) <= tolerance))


def _over_pairs(fn, embeddings: Sequence[np.ndarray], max_pairs: int | None, seed: int) -> float:
    n = len(embeddings)
    pairs = [(i, j) for i in range(n) for j in range(n) if i != j]
    if not pairs:
        return math.nan
    if max_pairs is not None and len(pairs) > max_pairs:
        rng = np.random.default_rng(seed)
        pairs = [pairs[k] for k in rng.choice(len(pairs), size=max_pairs, replace=False)]
    values = np.array([fn(embeddings[i], embeddings[j]) for i, j in pairs], dtype=np.float64)
    return float(np.nanmean(values)) if np.isfinite(values).any() else math.nan


def align_kendall_pairs(
    embeddings: Sequence[np.ndarray], max_pairs: int | None = 200, seed: int = 0
) -> float:
    """Mean ``align_kendall`` over ordered pairs of demos (a seeded sample of ``max_pairs`` when more)."""
    return _over_pairs(align_kendall, embeddings, max_pairs, seed)


def cycle_consistency_pairs(
    embeddings: Sequence[np.ndarray], max_pairs: int | None = 200, seed: int = 0
) -> float:
    """Mean ``cycle_consistency`` over ordered pairs of demos (sampled as in ``align_kendall_pairs``)."""
    return _over_pairs(cycle_consistency, embeddings, max_pairs, seed)


def probe_r2(
    train_x: np.ndarray, train_y: np.ndarray, test_x: np.ndarray, test_y: np.ndarray, alpha: float = 1.0
) -> float:
    """TCC's phase progression: ridge regression from frozen embeddings to true progress, fit on
    ``train_x``/``train_y``, R^2 on the test frames (nan when the test progress is constant)."""
    from sklearn.linear_model import Ridge
    from sklearn.metrics import r2_score

    test_y = np.asarray(test_y, dtype=np.float64).ravel()
    if _constant(test_y):
        return math.nan
    model = Ridge(alpha=alpha).fit(np.asarray(train_x, np.float64), np.asarray(train_y, np.float64).ravel())
    return float(r2_score(test_y, model.predict(np.asarray(test_x, np.float64))))


def phase_acc(
    train_x: np.ndarray,
    train_labels: Sequence[str] | np.ndarray,
    test_x: np.ndarray,
    test_labels: Sequence[str] | np.ndarray,
    c: float = 1.0,
    seed: int = 0,
) -> float:
    """TCC's phase classification: a linear SVM on frozen per-frame embeddings predicting the sub-step,
    fit on the train frames, per-frame accuracy on the test frames (nan with fewer than two train classes)."""
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import LinearSVC

    train_labels = np.asarray(train_labels)
    test_labels = np.asarray(test_labels)
    if np.unique(train_labels).size < 2 or test_labels.size == 0:
        return math.nan
    model = make_pipeline(StandardScaler(), LinearSVC(C=c, random_state=seed, max_iter=5000))
    model.fit(np.asarray(train_x, np.float64), train_labels)
    return float(np.mean(model.predict(np.asarray(test_x, np.float64)) == test_labels))


# -- summaries ---------------------------------------------------------------------------------------
def summarize(values: Sequence[float], higher_is_better: bool = True) -> dict[str, float]:
    """Mean, median, 10th and 90th percentiles and ``worst`` (the bad-side decile: p10 when higher is
    better, p90 otherwise) over demos, skipping nan; ``n`` counts the finite values."""
    v = np.asarray(list(values), dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {
            "mean": math.nan,
            "median": math.nan,
            "p10": math.nan,
            "p90": math.nan,
            "worst": math.nan,
            "n": 0,
        }
    p10, p90 = (float(x) for x in np.percentile(v, [10, 90]))
    return {
        "mean": float(v.mean()),
        "median": float(np.median(v)),
        "p10": p10,
        "p90": p90,
        "worst": p10 if higher_is_better else p90,
        "n": int(v.size),
    }

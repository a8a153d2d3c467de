"""The off-track alarm (beyond the paper; docs/EVALUATION.md "Uncertainty and alarms").

Progress says *how far* an execution is; process monitoring also needs *whether it is on track*. The alarm
reads what the alignment already has: at frame t each expert e is matched to a frame j_e(t); on track, the
frame looks like the experts' frames at that point, off track (a fake fold, random motion, an empty table, a
missed fold, another method) it does not. The score is

    score(t) = mean over the last ``window`` frames of  min_e || x_t - y_e[j_e(t)] ||  /  reference

the distance to the nearest matched expert frame (on track, at least one expert did it this way), over
``reference``, the median of the same distance measured on the experts themselves (each expert streamed
against the others, leave-one-out): a score of 1 means "as far from the experts as they are from each
other". The nearest expert beat the median over experts and a per-stage reference in a screening on the
quickstart model (ROC AUC 0.85 vs 0.84 and 0.80 on fake-fold and random-motion frames). Everything is
causal: a monitor can raise the alarm at the frame it happens. The threshold is set on demos the user calls
normal (the val split) for the false-alarm rate the user asks (:meth:`OffTrackAlarm.calibrate`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

from foldlab.errors import FoldlabError

__all__ = [
    "ALARM_SCENARIOS",
    "AlarmStream",
    "OffTrackAlarm",
    "alarm_roc",
    "alarm_table",
    "off_track_frames",
    "session_alarm",
]


class OffTrackAlarm:
    """Per-frame off-track score over a :class:`foldlab.progress.ProgressEstimator`'s experts.

    Args:
        estimator: the progress estimator whose experts and aligner define "on track".
        window: causal smoothing, in frames (1 = none).
        threshold: score above which a frame is off track (None until :meth:`calibrate` sets it).
        reference: the experts' own distance scale (computed from the experts when None).
    """

    def __init__(
        self,
        estimator: Any,
        *,
        window: int = 3,
        threshold: float | None = None,
        reference: float | None = None,
    ) -> None:
        if int(window) < 1:
            raise FoldlabError(f"alarm window: {window!r}; expected a number of frames >= 1")
        self.estimator = estimator
        self.window = int(window)
        self.threshold = None if threshold is None else float(threshold)
        self.rate: float | None = None
        self.reference = float(reference) if reference is not None else self._reference()

    # -- distances ------------------------------------------------------------------------------
    def _distances(self, chans: np.ndarray, index: np.ndarray) -> np.ndarray:
        """(C, T) distance of each frame's channel to each candidate's matched expert frame."""
        est = self.estimator
        out = np.empty(index.shape)
        for c, (e, k) in enumerate(est.candidates):
            expert = est.channels[k][e]
            j = np.clip(np.rint(index[c]).astype(np.int64), 0, expert.shape[0] - 1)
            out[c] = np.linalg.norm(chans[k] - expert[j], axis=-1)
        return out

    def _raw(self, estimator: Any, demo: np.ndarray) -> np.ndarray:
        x = estimator._check_demo(demo)
        details = estimator.score_details(x, mode="causal")
        saved, self.estimator = self.estimator, estimator
        try:
            return self._distances(estimator.cameras.channels(x), details.expert_index).min(axis=0)
        finally:
            self.estimator = saved

    def _reference(self) -> float:
        from foldlab.progress import ProgressEstimator

        est = self.estimator
        experts = est.experts
        if len(experts) < 2:
            # One expert: the scale of one frame step along it stands in for "expert to expert".
            steps = [np.linalg.norm(np.diff(ch[0], axis=0), axis=-1) for ch in est.channels]
            ref = float(np.median(np.concatenate(steps)))
        else:
            dists = []
            for i, expert in enumerate(experts):
                others = [e for j, e in enumerate(experts) if j != i]
                loo = ProgressEstimator(others, aligner=est.aligner, fusion=est.fusion, cameras=est.cameras)
                dists.append(self._raw(loo, expert))
            ref = float(np.median(np.concatenate(dists)))
        return ref if ref > 0 else 1.0

    # -- scores ---------------------------------------------------------------------------------
    def _smooth(self, raw: np.ndarray) -> np.ndarray:
        c = np.cumsum(np.concatenate([[0.0], raw]))
        t = np.arange(1, raw.size + 1)
        lo = np.maximum(t - self.window, 0)
        return (c[t] - c[lo]) / (t - lo)

    def scores(self, demo: np.ndarray) -> np.ndarray:
        """The causal off-track score (T,) of a demo's embeddings (V, T, d); what a stream would say."""
        return self._smooth(self._raw(self.estimator, demo) / self.reference)

    def off_track(self, scores: np.ndarray) -> np.ndarray:
        """Frames whose score is above the calibrated threshold (bool)."""
        if self.threshold is None:
            raise FoldlabError(
                "the alarm has no threshold yet: calibrate it on normal demos "
                "(OffTrackAlarm.calibrate) or give threshold="
            )
        return np.asarray(scores) > self.threshold

    def calibrate(self, normal: Sequence[np.ndarray], rate: float = 0.05) -> float:
        """Set the threshold so that a fraction ``rate`` of the frames of ``normal`` demos raise the alarm."""
        if not 0.0 < float(rate) < 1.0:
            raise FoldlabError(f"false-alarm rate: {rate!r}; expected a fraction between 0 and 1, e.g. 0.05")
        if not normal:
            raise FoldlabError("alarm calibration needs at least one normal demo (the val split is empty)")
        s = np.concatenate([self.scores(d) for d in normal])
        self.threshold = float(np.quantile(s, 1.0 - float(rate)))
        self.rate = float(rate)
        return self.threshold

    def stream(self) -> AlarmStream:
        """Streaming scores: call ``AlarmStream.update(embedding, details)`` after each progress update."""
        return AlarmStream(self)

    def record(self) -> dict[str, Any]:
        return {
            "window": self.window,
            "reference": self.reference,
            "threshold": self.threshold,
            "rate": self.rate,
        }


class AlarmStream:
    """One frame at a time: give the frame's embeddings (V, d) and the progress stream's ``last`` details."""

    def __init__(self, alarm: OffTrackAlarm) -> None:
        self.alarm = alarm
        self._recent: deque[float] = deque(maxlen=alarm.window)

    def reset(self) -> None:
        self._recent.clear()

    def update(self, embedding: np.ndarray, details: Any) -> float:
        est = self.alarm.estimator
        a = np.asarray(embedding, dtype=np.float64)
        if a.ndim == 1:
            a = a[None]
        chans = est.cameras.channels(a[:, None, :])
        d = self.alarm._distances(chans, np.asarray(details.expert_index).reshape(-1, 1))
        self._recent.append(float(d[:, 0].min()) / self.alarm.reference)
        return float(np.mean(self._recent))

    def off_track(self, score: float) -> bool:
        return bool(self.alarm.off_track(np.array([score]))[0])


#: The scenarios whose off-track frames the alarm is judged on (docs/EVALUATION.md): no real progress is
#: possible from what the hands do there. Unfolding (fold_unfold, fold_redo) is real change, not judged.
ALARM_SCENARIOS = ("fake_fold", "random_motion", "empty_table", "quality_large", "other_method")


def off_track_frames(demo: Any) -> np.ndarray | None:
    """Ground truth from a demo's meta.json ``off_track`` spans (inclusive), or None when it has none."""
    from foldlab.data.synth import off_track_mask

    return off_track_mask(demo.meta or {}, demo.num_frames)


def alarm_roc(
    alarm: OffTrackAlarm,
    scored: Sequence[tuple[Any, np.ndarray]],
    nominal: str = "nominal",
    scenarios: Sequence[str] | None = ALARM_SCENARIOS,
) -> dict[str, Any]:
    """ROC AUC of off-track frames (the ``off_track`` spans of the demos of ``scenarios``; None: of every
    demo that has them) against the frames of ``nominal`` demos, and the false-alarm rate on those nominal
    frames at the calibrated threshold.

    ``scored``: (demo, scores) pairs, e.g. the test split's demos with :meth:`OffTrackAlarm.scores`.
    """
    from sklearn.metrics import roc_auc_score

    on, off, per_scenario = [], [], {}
    for demo, s in scored:
        scenario = (demo.meta or {}).get("scenario")
        if scenario == nominal:
            on.append(s)
            continue
        if scenarios is not None and scenario not in scenarios:
            continue
        mask = off_track_frames(demo)
        if mask is not None and mask.any():
            off.append(s[mask])
            per_scenario.setdefault(scenario, []).append(s[mask])
    out: dict[str, Any] = {
        "on_track_frames": int(sum(a.size for a in on)),
        "off_track_frames": int(sum(a.size for a in off)),
        **alarm.record(),
    }
    if on and off:
        y_on, y_off = np.concatenate(on), np.concatenate(off)
        labels = np.concatenate([np.zeros(y_on.size), np.ones(y_off.size)])
        out["roc_auc"] = float(roc_auc_score(labels, np.concatenate([y_on, y_off])))
        out["roc_auc_by_scenario"] = {
            k: float(
                roc_auc_score(
                    np.concatenate([np.zeros(y_on.size), np.ones(sum(a.size for a in v))]),
                    np.concatenate([y_on, *v]),
                )
            )
            for k, v in sorted(per_scenario.items())
        }
        if alarm.threshold is not None:
            out["false_alarm_rate"] = float(np.mean(y_on > alarm.threshold))
            out["detection_rate"] = float(np.mean(y_off > alarm.threshold))
    return out


def session_alarm(
    session: Any, rate: float = 0.05, *, window: int = 3, split: str = "val"
) -> OffTrackAlarm | None:
    """An alarm over ``session``'s experts, calibrated on its dataset's ``split`` (the demos it calls normal)
    for the false-alarm ``rate``; None when the session has no such demos (a bundle, an empty val split)."""
    index = getattr(session, "index", None)
    normal = index.split(split) if index is not None else []
    if not normal:
        return None
    alarm = OffTrackAlarm(session.estimator, window=window)
    alarm.calibrate([session_embeddings(session, d) for d in normal], rate)
    return alarm


def session_embeddings(session: Any, demo: Any) -> np.ndarray:
    """A demo's (V, T, d) embeddings, cameras as the session's estimator has them."""
    emb = session.embedder.embed_demo(demo)
    names = list(demo.cameras)
    if set(session.cameras) <= set(names):
        emb = emb[[names.index(c) for c in session.cameras]]
    return emb


def alarm_table(report: dict[str, Any]) -> list[str]:
    """report.md lines for :func:`alarm_roc`'s result."""
    if "note" in report:
        return [report["note"]]
    if "roc_auc" not in report:
        return ["The off-track alarm: no off-track ground truth (meta.json `off_track`) in this split."]
    lines = [
        f"Off-track alarm (docs/EVALUATION.md): ROC AUC **{report['roc_auc']:.3f}** of "
        f"{report['off_track_frames']} off-track frames against {report['on_track_frames']} frames of "
        f"nominal demos; threshold {report['threshold']:.3f} calibrated on val for a false-alarm rate of "
        f"{report['rate']:.0%}: {report.get('false_alarm_rate', float('nan')):.1%} on nominal test demos, "
        f"{report.get('detection_rate', float('nan')):.1%} of off-track frames flagged.",
        "",
        "| scenario | ROC AUC against nominal frames |",
        "|---|---|",
    ]
    lines += [f"| {k} | {v:.3f} |" for k, v in report.get("roc_auc_by_scenario", {}).items()]
    return lines

"""The off-track alarm (beyond the paper; docs/EVALUATION.md "Uncertainty and alarms").

Progress says *how far* an execution is; process monitoring also needs *whether it is on track*. On track,
the last few seconds look like a stretch of some normal demo; off track (a fake fold, random motion, an
empty table, another method, a missed fold) no normal demo went that way. The score reads a frame's
*history*: the embeddings of the frames 0, 0.3, ..., 2.4 s back (``history``, in seconds, so that a camera at
30 fps sees the same 2.4 s as the 10 fps one the score was designed on: frames t, t-3, ..., t-24 at 10 fps,
t-9, ..., t-72 at 30; zeros for frames before the start, so a short history carries less evidence; frame t
weighted so that it counts as much as the 8 before it), stacked into one vector, and its mean distance to the
``neighbours`` nearest such vectors of the normal demos, the *bank* (the experts and, through
:func:`session_alarm`, the dataset's train demos):

    score(t) = mean over the last ``window`` frames of  knn_distance(history(t), bank)  /  reference

``reference`` is the median of the same distance measured on the bank itself, each demo against the others
(leave-one-out): 1 means "as far from the normal demos as they are from each other". Everything is causal (a
monitor raises the alarm at the frame it happens) and label-free: no progress.csv, phase or anything only a
generator knows feeds it. The threshold is set on demos the user calls normal (the val split, never in the
bank) for the false-alarm rate the user asks (:meth:`OffTrackAlarm.calibrate`).

Why this score (README "Is the execution on track?", the numbers there): one frame looks normal in most
off-track cases (a fake fold passes through a fold's poses, an air fold's frames are a fold's frames), a
history of 2.4 s does not. On 4 checkpoints x (in distribution, shifted) it beat the first alarm's
score (the distance to the nearest matched expert frame over the experts' leave-one-out scale,
``method="matched"``, kept for comparison) on all 8 rows (mean ROC AUC 0.856 vs 0.653). Zeros before the
start (rather than copies of frame 0, whose look then counted 9 times) gained 0.027 on the mean, the present
weighted as much as its past 0.022 more. Ranked on 4 or all 8 rows, it matched or beat the experts'
disagreement, the alignment cost, a progress drop, per-camera distances, a discounted-DTW match to the bank,
an autoregressive predictor's residual, a whitened history, histories shorter (1.5 s) or longer (3 s), 1 or
10 neighbours, and val-normalised mean/max combinations of these (none gained more than 0.013 on the mean).
Appending the time since the start gained 0.02 but lost on 2 of 4 shifted rows and assumes the stream starts
with the task; it is not used. The bank: the experts alone do better in distribution and much worse on the
shifted set (3 demos cannot cover unseen looks); the experts and the train split have the best mean.

The false-alarm rate: the threshold is the val frames' quantile, unbiased when val and test demos are
alike, but false alarms cluster in a few demos (at a 5% threshold a third of the normal demos raise none,
one raises 16-32%): with 4 nominal test demos the measured rate ranges over about 0-15% (5-95%, in
distribution, resampling which normal demos calibrate and which test). Pooling the bank's leave-one-out
scores into the calibration helped a little in distribution and broke with the shifted set's 8-demo bank
(its leave-one-out distances are large: next to no false alarms); it is not used.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

from foldlab.errors import FoldlabError

__all__ = [
    "ALARM_SCENARIOS",
    "HISTORY_SECONDS",
    "AlarmStream",
    "OffTrackAlarm",
    "alarm_roc",
    "alarm_table",
    "off_track_frames",
    "session_alarm",
]

#: seconds back whose frames' embeddings make a frame's history (10 fps: frames 0, 3, ..., 24 back)
HISTORY_SECONDS = (0.0, 0.3, 0.6, 0.9, 1.2, 1.5, 1.8, 2.1, 2.4)
METHODS = ("history", "matched")


class OffTrackAlarm:
    """Per-frame off-track score over a :class:`foldlab.progress.ProgressEstimator`'s experts and a bank of
    normal demos.

    Args:
        estimator: the progress estimator; its experts are normal demos (and define the cameras).
        normal: more normal demos' embeddings (V, T, d) for the bank (e.g. the train split; not the demos
            the alarm is calibrated on).
        fps: the frame rate of the experts and, unless ``normal_fps`` says otherwise, of the ``normal`` demos;
            what turns the history's seconds into frames. A demo scored at another rate says its own
            (:meth:`scores`, :meth:`stream`).
        normal_fps: one frame rate per ``normal`` demo (None: ``fps`` for all).
        method: ``history`` (the default: a frame's history against the bank) or ``matched`` (the distance
            to the nearest matched expert frame, the first alarm's score; ``normal`` is not used).
        history: the seconds back whose frames make a history (``history``), starting with 0; each is
            rounded to a whole frame at the demo's rate, so every rate gives a history of the same shape.
        neighbours: how many nearest bank histories are averaged (``history``).
        present: the weight of the frame itself in its history (``history``; None: the square root of the
            number of past frames, at least 1, so that the present weighs as much as the past in a squared
            distance).
        window: causal smoothing of the score, in frames (1 = none).
        threshold: score above which a frame is off track (None until :meth:`calibrate` sets it).
        reference: the bank's own distance scale (computed leave-one-out when None).
    """

    def __init__(
        self,
        estimator: Any,
        *,
        normal: Sequence[np.ndarray] = (),
        fps: float = 10.0,
        normal_fps: Sequence[float] | None = None,
        method: str = "history",
        history: Sequence[float] = HISTORY_SECONDS,
        neighbours: int = 3,
        present: float | None = None,
        window: int = 1,
        threshold: float | None = None,
        reference: float | None = None,
    ) -> None:
        if int(window) < 1:
            raise FoldlabError(f"alarm window: {window!r}; expected a number of frames >= 1")
        if method not in METHODS:
            raise FoldlabError(f"alarm method: {method!r}; choose one of {', '.join(METHODS)}")
        history = tuple(float(k) for k in history)
        if not history or history[0] != 0 or any(not k >= 0 for k in history):
            raise FoldlabError(
                f"alarm history: {history!r}; expected seconds back, starting with 0, e.g. (0, 0.3, 0.6)"
            )
        self.fps = _rate(fps, "alarm fps")
        normal = list(normal)
        rates = _rates(normal_fps, len(normal), self.fps, "alarm normal_fps")
        if int(neighbours) < 1:
            raise FoldlabError(f"alarm neighbours: {neighbours!r}; expected >= 1")
        self.estimator = estimator
        self.method = method
        self.history = history
        self.neighbours = int(neighbours)
        self.present = float(max(1.0, np.sqrt(len(history) - 1)) if present is None else present)
        if not self.present > 0:
            raise FoldlabError(f"alarm present: {present!r}; expected a weight > 0")
        self.window = int(window)
        self.threshold = None if threshold is None else float(threshold)
        self.rate: float | None = None
        bank = [*estimator.experts, *(estimator._check_demo(d) for d in normal)]
        rates = [self.fps] * len(estimator.experts) + rates
        self._bank_demos = len(bank)
        if method == "history":
            self._parts = [self._histories(self._features(d), f) for d, f in zip(bank, rates, strict=True)]
            self._bank = np.concatenate(self._parts)
            self._bank_sq = np.einsum("ij,ij->i", self._bank, self._bank)
        #: the bank's leave-one-out raw scores (``history``, two or more bank demos): the reference's source
        self.bank_raw: list[np.ndarray] = []
        self.reference = float(reference) if reference is not None else self._reference()

    # -- the history score ----------------------------------------------------------------------
    def _features(self, demo: np.ndarray) -> np.ndarray:
        """(T, K * d') per-frame vectors: the estimator's channels side by side."""
        chans = self.estimator.cameras.channels(np.asarray(demo, dtype=np.float64))
        return np.ascontiguousarray(chans.transpose(1, 0, 2).reshape(chans.shape[1], -1))

    def lags(self, fps: float | None = None) -> tuple[int, ...]:
        """The frames back that make a history at ``fps`` (None: the alarm's own rate)."""
        rate = self.fps if fps is None else _rate(fps, "alarm fps")
        return tuple(int(np.floor(k * rate + 0.5)) for k in self.history)  # halves up, at any rate alike

    def _histories(self, feats: np.ndarray, fps: float | None = None) -> np.ndarray:
        """(T, len(history) * D): each frame's features (times ``present``) and those of the frames
        :meth:`lags` back at ``fps`` (zeros before frame 0)."""
        t = np.arange(feats.shape[0])
        parts = [np.where((t >= k)[:, None], feats[np.maximum(t - k, 0)], 0.0) for k in self.lags(fps)]
        parts[0] = parts[0] * self.present
        return np.concatenate(parts, axis=1)

    def _knn(self, q: np.ndarray, bank: np.ndarray, bank_sq: np.ndarray, rows: int = 512) -> np.ndarray:
        """Mean distance of each row of ``q`` to its ``neighbours`` nearest bank rows (``rows`` at a time, so
        that a long recording against a large bank stays in memory)."""
        k = min(self.neighbours, bank.shape[0])
        out = np.empty(q.shape[0])
        for s in range(0, q.shape[0], rows):
            part = q[s : s + rows]
            d2 = np.einsum("ij,ij->i", part, part)[:, None] + bank_sq[None] - 2.0 * (part @ bank.T)
            near = np.partition(d2, k - 1, axis=1)[:, :k] if k < bank.shape[0] else d2
            out[s : s + rows] = np.sqrt(np.maximum(near, 0.0)).mean(axis=1)
        return out

    # -- the matched score (the first alarm) ----------------------------------------------------
    def _distances(self, chans: np.ndarray, index: np.ndarray, estimator: Any = None) -> np.ndarray:
        """(C, T) distance of each frame's channel to each candidate's matched expert frame."""
        est = self.estimator if estimator is None else estimator
        out = np.empty(index.shape)
        for c, (e, k) in enumerate(est.candidates):
            expert = est.channels[k][e]
            j = np.clip(np.rint(index[c]).astype(np.int64), 0, expert.shape[0] - 1)
            out[c] = np.linalg.norm(chans[k] - expert[j], axis=-1)
        return out

    def _matched(self, estimator: Any, demo: np.ndarray) -> np.ndarray:
        x = estimator._check_demo(demo)
        details = estimator.score_details(x, mode="causal")
        return self._distances(estimator.cameras.channels(x), details.expert_index, estimator).min(axis=0)

    def _raw(self, demo: np.ndarray, fps: float | None = None) -> np.ndarray:
        x = self.estimator._check_demo(demo)
        if self.method == "matched":
            return self._matched(self.estimator, x)
        return self._knn(self._histories(self._features(x), fps), self._bank, self._bank_sq)

    def _reference(self) -> float:
        from foldlab.progress import ProgressEstimator

        est = self.estimator
        if self.method == "history":
            if len(self._parts) < 2:
                return 1.0
            sizes = np.cumsum([0] + [p.shape[0] for p in self._parts])
            for i, part in enumerate(self._parts):
                keep = np.r_[0 : sizes[i], sizes[i + 1] : sizes[-1]]
                self.bank_raw.append(self._knn(part, self._bank[keep], self._bank_sq[keep]))
            ref = float(np.median(np.concatenate(self.bank_raw)))
        elif len(est.experts) < 2:
            # One expert: the scale of one frame step along it stands in for "expert to expert".
            steps = [np.linalg.norm(np.diff(ch[0], axis=0), axis=-1) for ch in est.channels]
            ref = float(np.median(np.concatenate(steps)))
        else:
            dists = []
            for i, expert in enumerate(est.experts):
                others = [e for j, e in enumerate(est.experts) if j != i]
                loo = ProgressEstimator(others, aligner=est.aligner, fusion=est.fusion, cameras=est.cameras)
                dists.append(self._matched(loo, expert))
            ref = float(np.median(np.concatenate(dists)))
        return ref if ref > 0 else 1.0

    # -- scores ---------------------------------------------------------------------------------
    def _smooth(self, raw: np.ndarray) -> np.ndarray:
        c = np.cumsum(np.concatenate([[0.0], raw]))
        t = np.arange(1, raw.size + 1)
        lo = np.maximum(t - self.window, 0)
        return (c[t] - c[lo]) / (t - lo)

    def scores(self, demo: np.ndarray, fps: float | None = None) -> np.ndarray:
        """The causal off-track score (T,) of a demo's embeddings (V, T, d) recorded at ``fps`` (None: the
        alarm's rate); what a stream would say."""
        return self._smooth(self._raw(demo, fps) / self.reference)

    def off_track(self, scores: np.ndarray) -> np.ndarray:
        """Frames whose score is above the calibrated threshold (bool)."""
        if self.threshold is None:
            raise FoldlabError(
                "the alarm has no threshold yet: calibrate it on normal demos "
                "(OffTrackAlarm.calibrate) or give threshold="
            )
        return np.asarray(scores) > self.threshold

    def calibrate(
        self, normal: Sequence[np.ndarray], rate: float = 0.05, fps: Sequence[float] | None = None
    ) -> float:
        """Set the threshold so that a fraction ``rate`` of the frames of ``normal`` demos (at the rates
        ``fps``, one each; None: the alarm's) raise the alarm."""
        if not 0.0 < float(rate) < 1.0:
            raise FoldlabError(f"false-alarm rate: {rate!r}; expected a fraction between 0 and 1, e.g. 0.05")
        if not normal:
            raise FoldlabError("alarm calibration needs at least one normal demo (the val split is empty)")
        rates = _rates(fps, len(normal), self.fps, "alarm calibration fps")
        s = np.concatenate([self.scores(d, f) for d, f in zip(normal, rates, strict=True)])
        self.threshold = float(np.quantile(s, 1.0 - float(rate)))
        self.rate = float(rate)
        return self.threshold

    def stream(self, fps: float | None = None) -> AlarmStream:
        """Streaming scores of frames at ``fps`` (None: the alarm's rate): call
        ``AlarmStream.update(embedding, details)`` after each progress update."""
        return AlarmStream(self, fps)

    def record(self) -> dict[str, Any]:
        out: dict[str, Any] = {"method": self.method, "window": self.window}
        if self.method == "history":
            out.update(
                history_seconds=list(self.history),
                fps=self.fps,
                lags=list(self.lags()),
                neighbours=self.neighbours,
                present=self.present,
                bank_demos=self._bank_demos,
                bank_frames=int(self._bank.shape[0]),
            )
        return {**out, "reference": self.reference, "threshold": self.threshold, "rate": self.rate}


def _rate(fps: Any, what: str) -> float:
    if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)) or not fps > 0:
        raise FoldlabError(f"{what}: {fps!r}; expected a frame rate in frames per second > 0, e.g. 10")
    return float(fps)


def _rates(given: Sequence[float] | None, n: int, default: float, what: str) -> list[float]:
    """One checked rate per demo of ``n``: ``given``'s, or ``default`` for all when None."""
    rates = [default] * n if given is None else [_rate(f, what) for f in given]
    if len(rates) != n:
        raise FoldlabError(f"{what}: {len(rates)} rates for {n} demos; give one each")
    return rates


class AlarmStream:
    """One frame at a time, at the stream's ``fps``: give the frame's embeddings (V, d) and the progress
    stream's ``last`` details (``matched`` reads the matched expert frames from them; ``history`` needs only
    the embeddings)."""

    def __init__(self, alarm: OffTrackAlarm, fps: float | None = None) -> None:
        self.alarm = alarm
        self.lags = alarm.lags(fps)
        self._recent: deque[float] = deque(maxlen=alarm.window)
        self._past: deque[np.ndarray] = deque(maxlen=max(self.lags) + 1)

    def reset(self) -> None:
        self._recent.clear()
        self._past.clear()

    def update(self, embedding: np.ndarray, details: Any = None) -> float:
        alarm = self.alarm
        est = alarm.estimator
        a = np.asarray(embedding, dtype=np.float64)
        if a.ndim == 1:
            a = a[None]
        if alarm.method == "matched":
            if details is None:
                raise FoldlabError("the matched alarm needs the progress stream's details (stream.last)")
            chans = est.cameras.channels(a[:, None, :])
            raw = float(alarm._distances(chans, np.asarray(details.expert_index).reshape(-1, 1))[:, 0].min())
        else:
            f = alarm._features(a[:, None, :])[0]
            self._past.append(f)
            n = len(self._past)
            slots = [self._past[-1 - k] if k < n else np.zeros_like(f) for k in self.lags]
            slots[0] = slots[0] * alarm.present
            q = np.concatenate(slots)[None]
            raw = float(alarm._knn(q, alarm._bank, alarm._bank_sq)[0])
        self._recent.append(raw / alarm.reference)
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
    counts: dict[str, np.ndarray] = {}  # scenario: flagged on-track, on-track, flagged off-track, off-track
    for demo, s in scored:
        scenario = (demo.meta or {}).get("scenario")
        mask = off_track_frames(demo)
        if alarm.threshold is not None:
            truth = np.zeros(s.size, dtype=bool) if mask is None else mask
            flag = s > alarm.threshold
            counts.setdefault(str(scenario), np.zeros(4, dtype=np.int64))[:] += (
                int(flag[~truth].sum()), int((~truth).sum()), int(flag[truth].sum()), int(truth.sum())
            )
        if scenario == nominal:
            on.append(s)
            continue
        if scenarios is not None and scenario not in scenarios:
            continue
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
    if counts:  # every scenario: is a new look of the task (on-track frames) taken for no task?
        out["flagged_by_scenario"] = {
            k: {
                "on_track": float(c[0] / c[1]) if c[1] else None,
                "off_track": float(c[2] / c[3]) if c[3] else None,
                "frames": int(c[1] + c[3]),
            }
            for k, c in sorted(counts.items())
        }
    return out


def session_alarm(
    session: Any,
    rate: float = 0.05,
    *,
    window: int = 1,
    split: str = "val",
    bank_split: str | None = "train",
    method: str = "history",
) -> OffTrackAlarm | None:
    """An alarm over ``session``'s experts and its dataset's ``bank_split`` demos (the normal demos besides
    the experts; None: the experts alone), calibrated on the ``split`` demos (the demos the user calls normal,
    never in the bank) for the false-alarm ``rate``; None when the session has no such demos (a bundle, an
    empty val split)."""
    index = getattr(session, "index", None)
    normal = index.split(split) if index is not None else []
    if not normal:
        return None
    experts = {d.id for d in session.experts}
    calib = {d.id for d in normal}
    bank = (
        []
        if bank_split is None or method != "history"
        else [d for d in index.split(bank_split) if d.id not in experts and d.id not in calib]
    )
    alarm = OffTrackAlarm(
        session.estimator,
        normal=[session.embed_demo(d) for d in bank],
        fps=session.experts[0].fps,
        normal_fps=[d.fps for d in bank],
        method=method,
        window=window,
    )
    alarm.calibrate([session.embed_demo(d) for d in normal], rate, fps=[d.fps for d in normal])
    return alarm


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
    flagged = report.get("flagged_by_scenario") or {}
    if flagged:
        share = lambda v: "-" if v is None else f"{v:.1%}"  # noqa: E731
        lines += [
            "",
            "Frames flagged at that threshold, every scenario: on-track frames flagged are false alarms "
            "(in a steady demo of another look, the alarm taking a new look of the task for no task); "
            "off-track frames flagged are detections.",
            "",
            "| scenario | on-track frames flagged | off-track frames flagged | frames |",
            "|---|---|---|---|",
        ]
        lines += [f"| {k} | {share(c['on_track'])} | {share(c['off_track'])} | {c['frames']} |"
                  for k, c in flagged.items()]
    return lines

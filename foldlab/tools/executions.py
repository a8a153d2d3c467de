"""Execution boundaries on a live stream: when a camera over a work table sees one execution after another.

A progress stream aligns everything it has seen as one execution: once an execution has reached the experts'
end, the next one's first frames are matched near that end (it reads "done" from its first frame) and the
matched expert frame has to walk back (``progress_dtw``: at most ``max_step`` expert frames per frame, so 2 s
on the quickstart's 85-frame demos; longer with longer experts), while every expert's accumulated cost keeps
carrying the finished execution. The rule here is label-free and causal, so it runs on a real camera:

1. an execution is **done** once its progress has reached ``done_at`` (default 0.9);
2. after that, a frame **looks like a start** when its embedding lies within ``threshold`` of the experts'
   openings (the mean embedding of each expert's first ``opening`` share of frames, the nearest one);
3. such frames in a row for ``dwell`` seconds (default 0.5: 5 frames at 10 fps, 15 at 30 fps) start a **new
   execution** at the last of them: the monitor resets its progress stream (``ProgressStream.reset``) and the
   alarm's history (``AlarmStream.reset``). The dwell is a time, not a frame count, so that a faster camera
   needs the scene to look like a start for as long, not 3x shorter.

The threshold comes from the experts themselves (``calibrate``): each expert's opening frames against the
other experts' openings (how far a new start lies from the known ones) and each expert's ending frames
against all openings (how far a finished task lies from them); the threshold is the geometric mean of the
95th percentile of the first and the 5th percentile of the second. An embedding in which the two overlap
cannot tell a new start from the end of the last execution, and the calibration says so rather than guess.

Off by default: a stream of one execution, or one where the cloth is unfolded after a fold (a failure the
progress curve should show, falling back), must not be cut in two. An execution abandoned before ``done_at``
is not split from the next one (the rule needs the first execution to have finished).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from foldlab.errors import FoldlabError

__all__ = ["DONE_AT", "Execution", "ExecutionBoundary", "ExecutionWatch"]

DONE_AT = 0.9  # progress from which an execution counts as completed (with or without a boundary)


@dataclass
class Execution:
    """One execution of a monitored stream: frames ``start_frame..end_frame`` (inclusive)."""

    index: int  # 1, 2, ... in stream order
    start_frame: int
    end_frame: int
    final_progress: float = math.nan
    peak_progress: float = -math.inf
    #: its progress reached ``done_at`` at some frame
    completed: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {
            "execution": self.index,
            "start_frame": self.start_frame,
            "end_frame": self.end_frame,
            "frames": self.end_frame - self.start_frame + 1,
            "final_progress": self.final_progress,
            "peak_progress": self.peak_progress,
            "completed": self.completed,
        }


@dataclass(frozen=True)
class ExecutionBoundary:
    """The options of the execution boundary (see the module docstring); ``watch(estimator)`` applies them.

    Args:
        done_at: the progress from which an execution is done, in (0, 1].
        dwell: seconds of consecutive start-like frames that start the next execution, > 0 (at least one
            frame at any rate: :meth:`dwell_frames`).
        threshold: the largest embedding distance to the experts' openings that still looks like a start;
            ``None`` (default): calibrated from the experts.
        opening: the share of each expert's frames taken as its opening (and as its ending), in (0, 0.5].
    """

    done_at: float = DONE_AT
    dwell: float = 0.5
    threshold: float | None = None
    opening: float = 0.1

    def __post_init__(self) -> None:
        if not (isinstance(self.done_at, int | float) and 0.0 < self.done_at <= 1.0):
            raise FoldlabError(
                f"done_at (--done-at): {self.done_at!r} is out of range; expected a progress in (0, 1], "
                "e.g. 0.9"
            )
        if not (_number(self.dwell) and math.isfinite(self.dwell) and self.dwell > 0):
            raise FoldlabError(
                f"dwell (--start-dwell): {self.dwell!r}; expected seconds > 0, e.g. 0.5 (5 frames at 10 fps)"
            )
        if self.threshold is not None and not (
            _number(self.threshold) and math.isfinite(self.threshold) and self.threshold > 0
        ):
            raise FoldlabError(
                f"threshold (--start-threshold): {self.threshold!r}; expected an embedding distance > 0, "
                "or leave it out to calibrate it from the experts"
            )
        if not (isinstance(self.opening, int | float) and 0.0 < self.opening <= 0.5):
            raise FoldlabError(
                f"opening: {self.opening!r} is out of range; expected a share of an expert's frames in "
                "(0, 0.5]"
            )

    def dwell_frames(self, fps: float) -> int:
        """The start-like frames in a row that make the dwell at ``fps`` (halves round up; at least 1)."""
        if not (_number(fps) and math.isfinite(fps) and fps > 0):
            raise FoldlabError(
                f"execution boundary: frame rate {fps!r}; expected frames per second > 0 (the dwell is "
                "in seconds), e.g. 10"
            )
        return max(1, int(math.floor(self.dwell * fps + 0.5)))

    def watch(self, estimator: Any, fps: float) -> ExecutionWatch:
        """The per-stream state over ``estimator``'s experts (a :class:`foldlab.progress.ProgressEstimator`)
        for a stream of ``fps`` frames a second, with the threshold calibrated when none was given."""
        frames = self.dwell_frames(fps)
        flat = [_flat(estimator, e) for e in estimator.experts]
        n_open = [max(1, math.ceil(self.opening * len(f))) for f in flat]
        centroids = np.stack([f[:n].mean(axis=0) for f, n in zip(flat, n_open, strict=True)])
        openings, endings = calibrate(flat, n_open, centroids)
        if self.threshold is not None:
            threshold = float(self.threshold)
        else:
            hi, lo = float(np.quantile(openings, 0.95)), float(np.quantile(endings, 0.05))
            if hi >= lo:
                raise FoldlabError(
                    "execution boundary: this embedding does not set the experts' start apart from their "
                    f"end (openings lie up to {hi:.3g} from the other experts' openings, endings from "
                    f"{lo:.3g}), so a new execution cannot be told from the end of the last one; leave "
                    "--executions off, or give --start-threshold"
                )
            threshold = math.sqrt(hi * lo) if hi > 0 else 0.5 * lo
        return ExecutionWatch(self, centroids, threshold, estimator, openings, endings, float(fps), frames)


class ExecutionWatch:
    """One stream's boundary state. Per frame: ``starts(embedding)`` before the progress update (True: this
    frame begins a new execution; reset the streams now), then ``progressed(progress)`` after it."""

    def __init__(
        self,
        boundary: ExecutionBoundary,
        centroids: np.ndarray,
        threshold: float,
        estimator: Any,
        openings: np.ndarray,
        endings: np.ndarray,
        fps: float,
        dwell_frames: int,
    ) -> None:
        self.boundary = boundary
        self.fps = fps
        #: the dwell at the stream's rate: start-like frames in a row that start an execution
        self.dwell_frames = dwell_frames
        self.centroids = centroids
        self.threshold = threshold
        self._estimator = estimator
        #: the calibration's distances (each expert's opening frames to the other openings; endings to all)
        self.openings, self.endings = openings, endings
        self.done = False
        self.run = 0  # start-like frames in a row since the execution was done
        #: the last frame's distance to the nearest expert opening
        self.distance = math.nan

    def starts(self, embedding: np.ndarray) -> bool:
        """Frame's embeddings (V, d): True when it completes the dwell that starts a new execution."""
        a = np.asarray(embedding, dtype=np.float64)
        x = _flat(self._estimator, a[:, None, :] if a.ndim == 2 else a[None, None, :])[0]
        self.distance = float(np.sqrt(((self.centroids - x) ** 2).sum(axis=1).min()))
        if not self.done:
            return False
        self.run = self.run + 1 if self.distance <= self.threshold else 0
        if self.run < self.dwell_frames:
            return False
        self.done, self.run = False, 0
        return True

    def progressed(self, progress: float) -> None:
        """The frame's progress, after the update."""
        if progress >= self.boundary.done_at:
            self.done = True

    def describe(self) -> str:
        b = self.boundary
        how = (
            "given"
            if b.threshold is not None
            else (
                f"calibrated: experts' openings up to {np.quantile(self.openings, 0.95):.3g}, endings from "
                f"{np.quantile(self.endings, 0.05):.3g}"
            )
        )
        return (
            f"execution boundary: a new execution after progress >= {b.done_at:g} when {self.dwell_frames} "
            f"frames in a row ({b.dwell:g} s at {self.fps:g} fps) lie within {self.threshold:.3g} of the "
            f"experts' start ({how})"
        )


def calibrate(
    flat: Sequence[np.ndarray], n_open: Sequence[int], centroids: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(opening distances, ending distances) of the experts: each expert's first ``n_open`` frames to the
    nearest *other* expert's opening centroid (its own when it is the only expert), and its last ``n_open``
    frames to the nearest opening centroid of all."""
    openings, endings = [], []
    for e, (f, n) in enumerate(zip(flat, n_open, strict=True)):
        others = np.delete(centroids, e, axis=0) if len(centroids) > 1 else centroids
        openings.append(_nearest(f[:n], others))
        endings.append(_nearest(f[-n:], centroids))
    return np.concatenate(openings), np.concatenate(endings)


def _nearest(x: np.ndarray, centres: np.ndarray) -> np.ndarray:
    return np.sqrt(((x[:, None, :] - centres[None]) ** 2).sum(axis=2).min(axis=1))


def _flat(estimator: Any, x: np.ndarray) -> np.ndarray:
    """(V, T, d) embeddings -> (T, K*d') in the channels the estimator aligns (its camera fusion)."""
    chans = np.asarray(estimator.cameras.channels(np.asarray(x, dtype=np.float64)))
    return np.ascontiguousarray(chans.transpose(1, 0, 2).reshape(chans.shape[1], -1))


def _number(x: Any) -> bool:
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(x, bool)

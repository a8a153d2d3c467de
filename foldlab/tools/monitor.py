"""``foldlab monitor``: progress of a live stream, frame by frame, with the online aligner.

Each frame of each camera is read, embedded and fed to ``ProgressEstimator.stream()``; the monitor prints
the progress and the frame's latency broken down into read, embed, align and fuse (the frame's fusion is
replayed and timed on its own, see :func:`foldlab.evaluate.cost.split_stream_time`), and a summary at
the end (median / p95 ms per stage, frames per second, and whether it keeps up with a target rate).
A file is read as fast as it can be processed unless ``realtime`` paces it at its own frame rate, as a
camera would deliver it; then frames that were processed after the next one was due are counted as late.

Day-long use: the summary holds bounded memory (every frame up to ``EXACT_FRAMES``, then every k-th frame and
latency histograms; the CSV log keeps every frame), and an execution boundary
(:mod:`foldlab.tools.executions`, off by default) starts the progress stream again when a new execution
starts in front of the camera.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from array import array
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from foldlab.alarm import OffTrackAlarm
from foldlab.errors import FoldlabError
from foldlab.progress import ProgressStream
from foldlab.session import Session
from foldlab.tools.executions import DONE_AT, Execution, ExecutionBoundary
from foldlab.tools.sources import STALLED_STATUS, CameraSet, FrameSource, Source, SourceStalled, open_source

__all__ = [
    "ExecutionBoundary",
    "FrameSeries",
    "FrameSource",
    "LatencyStats",
    "MonitorSummary",
    "monitor",
    "open_source",
]

STAGES = ("read", "embed", "align", "fuse", "total")  # the per-frame latencies, in the CSV's column order


#: frames kept exactly: a run up to this long keeps every frame's values and exact latency statistics; a
#: longer one keeps every k-th frame's values (k doubling) and latency histograms, so a day-long run's
#: summary stays under 1 MiB (the CSV log, on disk, keeps every frame)
EXACT_FRAMES = 10_000

# Latency histogram: log-spaced bins 1% wide from 1 us to 1000 s (2083 bins + under/overflow, 17 KiB a stage).
# Chosen over a bounded reservoir because its error is bounded and deterministic: a percentile read from it
# lies in the same 1%-wide bin as the exact one (a reservoir's error is random and worst in the tail that p95
# reads), and the mean, max and count stay exact.
_LO_MS, _HI_MS, _RATIO = 1e-3, 1e6, 1.01
_LOG_RATIO = math.log(_RATIO)
_NBINS = math.ceil(math.log(_HI_MS / _LO_MS) / _LOG_RATIO)
_EDGES = np.concatenate([[0.0], _LO_MS * _RATIO ** np.arange(_NBINS + 1), [math.inf]])


def _bin(ms: float) -> int:
    if not ms >= _LO_MS:
        return 0
    return min(int(math.log(ms / _LO_MS) / _LOG_RATIO) + 1, _NBINS + 1)


class LatencyStats:
    """One stage's per-frame latencies (ms), in bounded memory: every value while the run is at most
    ``EXACT_FRAMES`` frames (statistics exactly as ``latency_summary`` gives them), then a log histogram
    (median and p95 within 1% of the exact ones; mean, max and count exact)."""

    def __init__(self, exact_frames: int = EXACT_FRAMES) -> None:
        self._cap = int(exact_frames)
        self._values: array[float] | None = array("d")
        self._counts: np.ndarray | None = None
        self.n = 0
        self._sum = 0.0
        self.min = math.inf
        self.max = -math.inf

    def add(self, ms: float) -> None:
        self.n += 1
        self._sum += ms
        if ms < self.min:
            self.min = ms
        if ms > self.max:
            self.max = ms
        if self._values is not None:
            self._values.append(ms)
            if len(self._values) > self._cap:
                self._counts = np.zeros(_NBINS + 2, dtype=np.int64)
                for v in self._values:
                    self._counts[_bin(v)] += 1
                self._values = None
        else:
            assert self._counts is not None
            self._counts[_bin(ms)] += 1

    def __len__(self) -> int:
        return self.n

    @property
    def exact(self) -> bool:
        """Every value is still kept (the run has been at most ``EXACT_FRAMES`` frames)."""
        return self._values is not None

    def values(self) -> np.ndarray:
        """Every frame's value, while they are kept; after ``EXACT_FRAMES`` frames read the CSV log."""
        if self._values is None:
            raise FoldlabError(
                f"the per-frame latencies of a run longer than {self._cap} frames are not kept in memory "
                "(only their histogram); read them from the monitor's CSV log (--csv)"
            )
        return np.frombuffer(self._values, dtype=np.float64).copy()

    def mean(self) -> float:
        if self._values is not None:
            return float(np.mean(self._values)) if self.n else math.nan
        return self._sum / self.n

    def percentile(self, q: float) -> float:
        """As ``np.percentile`` (linear between order statistics); from the histogram once not exact."""
        if self._values is not None:
            return float(np.percentile(self._values, q)) if self.n else math.nan
        r = q / 100.0 * (self.n - 1)
        k = int(math.floor(r))
        lo = self._order_statistic(k)
        return lo if r == k else lo + (r - k) * (self._order_statistic(k + 1) - lo)

    def _order_statistic(self, k: int) -> float:
        """The k-th smallest value (0-based), placed within its bin as if the bin's values were spread
        evenly in log."""
        assert self._counts is not None
        cum = np.cumsum(self._counts)
        i = int(np.searchsorted(cum, k, side="right"))
        j = k - (int(cum[i - 1]) if i else 0)  # its rank within the bin
        a, b = max(_EDGES[i], self.min), min(_EDGES[i + 1], self.max)
        f = (j + 0.5) / int(self._counts[i])
        return float(a * (b / a) ** f) if a > 0 else float(a + f * (b - a))

    def summary(self) -> dict[str, float]:
        """Mean, median, p95, max and n (``foldlab.evaluate.cost.latency_summary``'s keys)."""
        from foldlab.evaluate.cost import latency_summary

        if self._values is not None:
            return latency_summary(self._values)
        return {
            "mean": self.mean(),
            "median": self.percentile(50),
            "p95": self.percentile(95),
            "max": self.max,
            "n": self.n,
        }

    def nbytes(self) -> int:
        held = self._values.itemsize * self._values.buffer_info()[1] if self._values is not None else 0
        return held + (self._counts.nbytes if self._counts is not None else 0)


_COLUMNS = (
    ("frame", np.int64),
    ("progress", np.float64),
    ("lower", np.float64),
    ("upper", np.float64),
    ("alarm_score", np.float64),
    ("off_track", np.bool_),
    ("execution", np.int32),
)


class FrameSeries:
    """Per-frame values of a run, every ``every``-th frame of it in at most ``cap`` rows: while the run is
    at most ``cap`` frames it keeps them all; when full it drops every other row and doubles ``every``, so the
    whole run stays drawable at an even spacing (frames 0, every, 2 every, ...)."""

    def __init__(self, cap: int = EXACT_FRAMES) -> None:
        if cap < 2 or cap % 2:
            raise FoldlabError(f"FrameSeries cap: {cap}; expected an even number >= 2")
        self.cap = cap
        self.every = 1
        self._n = 0
        self._cols = {name: np.zeros(cap, dtype=dtype) for name, dtype in _COLUMNS}

    def add(self, frame: int, **values: float | bool | int) -> None:
        if frame % self.every:
            return
        if self._n == self.cap:
            for col in self._cols.values():
                col[: self.cap // 2] = col[: self.cap : 2]
            self._n = self.cap // 2
            self.every *= 2
            if frame % self.every:
                return
        i = self._n
        self._cols["frame"][i] = frame
        for name, v in values.items():
            self._cols[name][i] = v
        self._n += 1

    def __len__(self) -> int:
        return self._n

    def column(self, name: str) -> np.ndarray:
        return self._cols[name][: self._n]

    def nbytes(self) -> int:
        return sum(c.nbytes for c in self._cols.values())


@dataclass
class MonitorSummary:
    """Progress and latencies of a monitoring run, and their summary, in bounded memory.

    A run of at most ``EXACT_FRAMES`` frames keeps every frame (``progress``, ``lower``, ``upper``,
    ``alarm_score``, ``off_track``: one value per frame) and exact latency statistics. A longer one keeps
    every ``series_every``-th frame's values (``sampled_frames`` says which) and per-stage latency
    histograms (:class:`LatencyStats`); the counts (``frames``, ``late_frames``, ``off_track_frames``), the
    final values and the executions stay exact. Feed it with :meth:`add`.
    """

    #: each stage's per-frame latencies (ms)
    latency_ms: dict[str, LatencyStats] = field(default_factory=dict)
    fps_source: float | None = None
    late_frames: int = 0
    wall_s: float = 0.0
    target_fps: float = 10.0
    #: corrupt frames per camera (each replaced by that camera's previous frame, see foldlab.tools.sources)
    corrupt_frames: dict[str, int] = field(default_factory=dict)
    #: frames of every camera skipped (a corrupt first frame had no earlier frame to repeat)
    skipped_frames: int = 0
    #: why the stream was given up on before its end (which camera stalled); None when it ran to its end
    stopped: str | None = None
    #: frames processed
    frames: int = 0
    #: the off-track alarm scored the frames (``alarm_score``/``off_track`` are empty without it)
    alarm: bool = False
    off_track_frames: int = 0
    first_off_track: int | None = None
    final_progress: float | None = None
    final_band: tuple[float, float] | None = None
    #: the executions the stream held, in order (one, unless an execution boundary split it)
    executions: list[Execution] = field(default_factory=list)
    #: progress from which an execution counts as completed
    done_at: float = DONE_AT
    #: an execution boundary was watched for (the report lists the executions)
    boundary: bool = False
    #: the boundary's rule as applied to this stream (its dwell in frames, the threshold), when watched
    boundary_rule: str | None = None
    #: frames whose answer may differ from the exact one, a bounded stream having forgotten too soon
    #: (:attr:`foldlab.progress.ProgressStream.cut_frames`)
    stream_cut_frames: int = 0
    series: FrameSeries = field(default_factory=FrameSeries, repr=False)

    def add(
        self,
        progress: float,
        lower: float,
        upper: float,
        ms: dict[str, float],
        score: float | None = None,
        flag: bool | None = None,
    ) -> int:
        """Record the next frame; returns its number."""
        t = self.frames
        if not self.executions:
            self.start_execution()
        ex = self.executions[-1]
        ex.end_frame, ex.final_progress = t, progress
        ex.peak_progress = max(ex.peak_progress, progress)
        ex.completed = ex.completed or progress >= self.done_at
        for k, v in ms.items():
            stats = self.latency_ms.get(k)
            if stats is None:
                stats = self.latency_ms[k] = LatencyStats()
            stats.add(v)
        row: dict[str, Any] = {"progress": progress, "lower": lower, "upper": upper, "execution": ex.index}
        if score is not None:
            self.alarm = True
            row.update(alarm_score=score, off_track=bool(flag))
            if flag:
                self.off_track_frames += 1
                if self.first_off_track is None:
                    self.first_off_track = t
        self.series.add(t, **row)
        self.final_progress, self.final_band = progress, (lower, upper)
        self.frames += 1
        return t

    def start_execution(self) -> Execution:
        """The next frame begins a new execution."""
        ex = Execution(len(self.executions) + 1, self.frames, self.frames)
        self.executions.append(ex)
        return ex

    # -- the kept per-frame values (every frame of a run up to EXACT_FRAMES) ------------------------
    @property
    def progress(self) -> list[float]:
        return self.series.column("progress").tolist()

    @property
    def lower(self) -> list[float]:
        return self.series.column("lower").tolist()

    @property
    def upper(self) -> list[float]:
        return self.series.column("upper").tolist()

    @property
    def alarm_score(self) -> list[float]:
        return self.series.column("alarm_score").tolist() if self.alarm else []

    @property
    def off_track(self) -> list[bool]:
        return self.series.column("off_track").tolist() if self.alarm else []

    @property
    def sampled_frames(self) -> list[int]:
        """The frame numbers of the kept values (0, 1, 2, ... while every frame is kept)."""
        return self.series.column("frame").tolist()

    @property
    def series_every(self) -> int:
        """Every how many frames a value is kept (1 while the run is at most ``EXACT_FRAMES`` frames)."""
        return self.series.every

    @property
    def status(self) -> int:
        """The exit status ``foldlab monitor`` ends with: 0, or ``STALLED_STATUS`` when a camera stalled."""
        return STALLED_STATUS if self.stopped else 0

    def stats(self) -> dict[str, dict[str, float]]:
        """Median / p95 / mean ms for each stage that was measured."""
        return {k: v.summary() for k, v in self.latency_ms.items() if v.n}

    def processing_fps(self) -> float:
        """Frames per second the pipeline sustains (1000 / mean total latency)."""
        total = self.latency_ms.get("total")
        return 1000.0 / total.mean() if total is not None and total.n else math.nan

    def keeps_up(self) -> bool:
        """True when the p95 per-frame latency fits in one frame period of ``target_fps``."""
        total = self.latency_ms.get("total")
        return bool(total is not None and total.n) and total.percentile(95) <= 1000.0 / self.target_fps

    def nbytes(self) -> int:
        """Bytes the summary's per-frame records hold (bounded: under 1 MiB however long the run)."""
        return self.series.nbytes() + sum(v.nbytes() for v in self.latency_ms.values())

    def to_dict(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "stats_ms": self.stats(),
            "processing_fps": self.processing_fps(),
            "source_fps": self.fps_source,
            "target_fps": self.target_fps,
            "keeps_up": self.keeps_up(),
            "late_frames": self.late_frames,
            "wall_s": self.wall_s,
            "final_progress": self.final_progress,
            "final_band": list(self.final_band) if self.final_band is not None else None,
            "corrupt_frames": dict(self.corrupt_frames),
            "skipped_frames": self.skipped_frames,
            "stopped": self.stopped,
            "off_track_frames": self.off_track_frames if self.alarm else None,
            "executions": [e.to_dict() for e in self.executions],
            "execution_boundary": self.boundary_rule,
            "latency_exact": all(v.exact for v in self.latency_ms.values()),
            "series_every": self.series_every,
            "stream_cut_frames": self.stream_cut_frames,
        }

    def report(self) -> str:
        """The end-of-run summary, as printed by ``foldlab monitor``."""
        lines = [f"{self.frames} frames in {self.wall_s:.2f} s"]
        for stage, s in self.stats().items():
            lines.append(
                f"  {stage:<10} median {s['median']:7.2f} ms   p95 {s['p95']:7.2f} ms   "
                f"mean {s['mean']:7.2f} ms"
            )
        if not all(v.exact for v in self.latency_ms.values()):
            lines.append(f"  (medians and p95s from 1% log bins after {EXACT_FRAMES} frames: within 1%)")
        verdict = "keeps up" if self.keeps_up() else "does NOT keep up"
        lines.append(
            f"  {self.processing_fps():.1f} frames/s sustained; {verdict} with a {self.target_fps:g} fps "
            f"stream "
            f"(p95 total <= {1000.0 / self.target_fps:.0f} ms)"
        )
        if self.late_frames:
            lines.append(f"  {self.late_frames} frames finished after the next one was due")
        if self.corrupt_frames or self.skipped_frames:
            each = ", ".join(f"{cam} {n}" for cam, n in self.corrupt_frames.items())
            lines.append(
                f"  corrupt frames: {each or 'none'} (replaced by the camera's previous frame); "
                f"{self.skipped_frames} frame(s) skipped"
            )
        if self.stream_cut_frames:
            lines.append(
                f"  {self.stream_cut_frames} frame(s) streamed with a match older than the aligner's "
                f"stream_window still moving: raise stream_window for exact answers"
            )
        if self.alarm:
            first = f", first at frame {self.first_off_track}" if self.first_off_track is not None else ""
            lines.append(f"  off-track alarm: {self.off_track_frames} of {self.frames} frames flagged{first}")
        if self.boundary:
            done = sum(e.completed for e in self.executions)
            if self.boundary_rule:
                lines.append(f"  {self.boundary_rule}")
            lines.append(
                f"  {len(self.executions)} execution(s), {done} completed (progress >= {self.done_at:g}):"
            )
            for e in self.executions:
                lines.append(
                    f"    {e.index:3d}: frames {e.start_frame}-{e.end_frame}, final progress "
                    f"{e.final_progress:.3f} (peak {e.peak_progress:.3f}), "
                    + ("completed" if e.completed else "NOT completed")
                )
        if self.stopped:
            lines.append(f"  STOPPED EARLY: {self.stopped}")
        return "\n".join(lines)


def monitor(
    session: Session,
    sources: Sequence[str | int | Path | Source],
    *,
    realtime: bool = False,
    max_frames: int | None = None,
    target_fps: float = 10.0,
    fps: float | None = None,
    echo: Callable[[str], None] | None = None,
    every: int = 1,
    csv_out: str | Path | None = None,
    plot_out: str | Path | None = None,
    warmup: bool = True,
    frame_timeout: float | None = 5.0,
    frame_retries: int = 3,
    alarm: OffTrackAlarm | None = None,
    executions: ExecutionBoundary | None = None,
) -> MonitorSummary:
    """Stream ``sources`` (one per camera, in the session's camera order) through ``session``
    (:func:`foldlab.session.open_session`), printing one line per ``every`` frames through ``echo``.

    ``warmup`` embeds and aligns the first frame once before the stream starts (not counted), so that
    one-off costs (first inference, numba compilation) do not show as the first frame's latency.

    A camera whose next frame does not come within ``frame_timeout`` s is reported on stderr and waited
    for ``frame_retries`` more times; then the run ends, the summary's ``stopped`` says which camera and its
    ``status`` is ``STALLED_STATUS``. A corrupt frame is reported and replaced by that camera's previous
    frame (:class:`foldlab.tools.sources.CameraSet`). ``frame_timeout=None`` waits for ever, without threads.

    ``alarm`` (calibrated, :func:`foldlab.alarm.session_alarm`) scores every frame; a flagged frame's line
    ends with ``OFF TRACK`` and the CSV gains ``alarm_score`` and ``off_track`` columns.

    ``executions`` (an :class:`foldlab.tools.executions.ExecutionBoundary`; off by default) splits a stream
    of one execution after another: once an execution's progress reached ``done_at``, frames that look like
    the experts' start for ``dwell`` seconds in a row (at the source's rate) begin the next one, and the
    progress stream and the alarm's history start again. The summary's ``executions`` list them (one without
    a boundary), the CSV's ``execution`` column numbers every frame's, and with a boundary a
    ``start_distance`` column shows what the rule saw.

    The summary's memory is bounded (:class:`MonitorSummary`); the CSV keeps every frame.
    """
    opened = [open_source(s) for s in sources]
    names = list(session.cameras) if len(session.cameras) == len(opened) else None
    cameras = CameraSet(opened, names, timeout=frame_timeout, retries=frame_retries)
    try:
        return _run(
            session, cameras, realtime, max_frames, target_fps, fps, echo, every, csv_out, plot_out, warmup,
            alarm, executions,
        )
    finally:
        cameras.close()


def _run(
    session: Session,
    cameras: CameraSet,
    realtime: bool,
    max_frames: int | None,
    target_fps: float,
    fps: float | None,
    echo: Callable[[str], None] | None,
    every: int,
    csv_out: str | Path | None,
    plot_out: str | Path | None,
    warmup: bool,
    alarm: OffTrackAlarm | None,
    executions: ExecutionBoundary | None,
) -> MonitorSummary:
    rate = fps or next((s.fps for s in cameras.sources if s.fps), None)
    if realtime and rate is None:
        raise FoldlabError(
            "--realtime needs the source's frame rate; the file does not state one: pass --fps"
        )
    summary = MonitorSummary(
        fps_source=rate, target_fps=target_fps, latency_ms={k: LatencyStats() for k in STAGES},
        done_at=executions.done_at if executions is not None else DONE_AT, boundary=executions is not None,
    )
    watch = None
    if executions is not None:  # the dwell is in seconds: the source's rate, else the experts' (as the alarm)
        watch_rate = rate or next((e.fps for e in session.experts), None)
        if watch_rate is None:
            raise FoldlabError(
                "--executions: the start dwell is in seconds, and neither the source nor the model's "
                "experts state a frame rate: pass --fps"
            )
        watch = executions.watch(session.estimator, watch_rate)
        summary.boundary_rule = watch.describe()
        if echo is not None:
            echo(summary.boundary_rule)
    if warmup:
        # The first inference allocates, and the online aligner's numba kernels compile on first use: pay
        # both before the stream starts, as a monitor that has been running would have.
        first = cameras.peek()
        if first is not None:
            session.stream().update(session.embedder.embed_images(np.stack(_same_size(first))))
    stream = session.stream()
    alarm_stream = alarm.stream(rate) if alarm is not None else None

    def boundary(emb: np.ndarray) -> None:
        # Between the frame's embedding and its progress update: a frame that starts an execution is that
        # execution's first frame, for the progress stream and the alarm alike.
        if watch is not None and watch.starts(emb):
            stream.reset()
            if alarm_stream is not None:
                alarm_stream.reset()
            summary.start_execution()
            if echo is not None:
                echo(f"frame {summary.frames:5d}: execution {len(summary.executions)} starts (the scene "
                     "looks like the experts' start again)")

    start = time.perf_counter()
    t = 0
    with _FrameLog(csv_out, alarm is not None, watch is not None) as log:
        while max_frames is None or t < max_frames:
            if realtime:
                time.sleep(max(0.0, start + t / rate - time.perf_counter()))
            frame = _one_frame(session, cameras, stream, boundary)
            if frame is None:  # a stream ended, or a camera stalled (cameras.stopped)
                break
            p, ms, done, emb = frame
            lower, upper = _band(stream)
            score = flag = None
            if alarm_stream is not None:
                score = alarm_stream.update(emb, stream.last)
                flag = alarm_stream.off_track(score)
            if watch is not None:
                watch.progressed(p)
            summary.add(p, lower, upper, ms, score, flag)
            if realtime and rate and done > start + (t + 1) / rate:
                summary.late_frames += 1
            log.write(t, p, lower, upper, ms, score, flag, len(summary.executions),
                      watch.distance if watch is not None else None)
            if echo is not None and (t % max(1, every) == 0 or flag):
                echo(_line(t, rate, p, lower, upper, ms) + ("  OFF TRACK" if flag else ""))
            t += 1
    summary.wall_s = time.perf_counter() - start
    summary.stream_cut_frames = stream.cut_frames
    _finish(summary, cameras, plot_out, rate)
    return summary


def _one_frame(
    session: Session,
    cameras: CameraSet,
    stream: ProgressStream,
    before_update: Callable[[np.ndarray], None] | None = None,
) -> tuple[float, dict[str, float], float, np.ndarray] | None:
    """Read, embed and score one frame of every camera: (progress, ms per stage, when it was done, the
    frame's embeddings). ``before_update(embeddings)`` runs between the embedding and the progress update
    (counted in the total only)."""
    from foldlab.evaluate.cost import split_stream_time

    t0 = time.perf_counter()
    views = cameras.read()
    if views is None:
        return None
    t1 = time.perf_counter()
    emb = session.embedder.embed_images(np.stack(_same_size(views)))
    t2 = time.perf_counter()
    if before_update is not None:
        before_update(emb)
    t2b = time.perf_counter()
    p = float(stream.update(emb))
    t3 = time.perf_counter()
    ms = {"read": 1000 * (t1 - t0), "embed": 1000 * (t2 - t1), "total": 1000 * (t3 - t0)}
    split = split_stream_time(stream, t3 - t2b)  # timed after the frame: not part of its latency
    if split is not None:
        ms["align"], ms["fuse"] = 1000 * split[0], 1000 * split[1]
    else:
        ms["align+fuse"] = 1000 * (t3 - t2b)
    return p, ms, t3, emb


def _line(t: int, rate: float | None, p: float, lower: float, upper: float, ms: dict[str, float]) -> str:
    parts = "  ".join(f"{k} {v:6.2f} ms" for k, v in ms.items() if k != "total")
    stamp = f"{t / rate:7.2f} s" if rate else f"{t:6d}"
    return (
        f"frame {t:5d} {stamp}  progress {p:6.3f} [{lower:5.3f}, {upper:5.3f}]  |  {parts}  |  "
        f"total {ms['total']:6.2f} ms"
    )


class _FrameLog:
    """The per-frame CSV (frame, progress, band, latencies, execution), when asked for; closed however the
    run ends. Every frame, however long the run: it is written as the run goes."""

    def __init__(self, path: str | Path | None, alarm: bool = False, boundary: bool = False) -> None:
        self.path = Path(path) if path is not None else None
        self.alarm = alarm
        self.boundary = boundary
        self._file: Any = None
        self._writer: Any = None

    def __enter__(self) -> _FrameLog:
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "w", newline="")  # noqa: SIM115 - closed in __exit__
            self._writer = csv.writer(self._file)
            self._writer.writerow(
                ["frame", "progress", "band_lower", "band_upper"] + [f"{k}_ms" for k in STAGES]
                + (["alarm_score", "off_track"] if self.alarm else []) + ["execution"]
                + (["start_distance"] if self.boundary else [])
            )
        return self

    def write(self, t: int, p: float, lower: float, upper: float, ms: dict[str, float],
              score: float | None = None, flag: bool | None = None, execution: int = 1,
              distance: float | None = None) -> None:
        if self._writer is not None:
            self._writer.writerow(
                [t, f"{p:.6f}", f"{lower:.6f}", f"{upper:.6f}"]
                + [f"{ms.get(k, math.nan):.3f}" for k in STAGES]
                + ([f"{score:.4f}", int(bool(flag))] if self.alarm else []) + [execution]
                + ([f"{distance:.4g}"] if self.boundary else [])
            )

    def __exit__(self, *exc: object) -> None:
        if self._file is not None:
            self._file.close()


def _finish(
    summary: MonitorSummary, cameras: CameraSet, plot_out: str | Path | None, rate: float | None
) -> None:
    summary.corrupt_frames = dict(cameras.corrupt)
    summary.skipped_frames = cameras.skipped
    summary.stopped = cameras.stopped
    if summary.frames == 0:
        if cameras.stopped:
            raise SourceStalled(cameras.stopped)
        names = ", ".join(s.spec for s in cameras.sources)
        raise FoldlabError(f"{names}: no frame could be read (empty or unreadable stream)")
    if plot_out is not None:
        from foldlab.evaluate.plots import plot_progress

        k = summary.series_every  # the kept frames are 0, k, 2k, ...: evenly spaced, k / rate s apart
        band = (np.asarray(summary.lower), np.asarray(summary.upper))
        plot_progress(
            plot_out,
            np.asarray(summary.progress),
            fps=rate / k if rate else None,
            band=band,
            title="foldlab monitor: streaming progress" + (f" (every {k}th frame)" if k > 1 else ""),
        )


def _band(stream: ProgressStream) -> tuple[float, float]:
    """The last frame's confidence band (lower, upper)."""
    last = stream.last
    return (float(last.lower[0]), float(last.upper[0])) if last is not None else (math.nan, math.nan)


def _same_size(views: list[np.ndarray]) -> list[np.ndarray]:
    # Cameras of other resolutions are all resized to the model's size by the embedder anyway.
    shapes = {v.shape for v in views}
    if len(shapes) == 1:
        return views
    import cv2

    h, w = views[0].shape[:2]
    return [
        v if v.shape[:2] == (h, w) else cv2.resize(v, (w, h), interpolation=cv2.INTER_AREA) for v in views
    ]


def _print(line: str) -> None:
    print(line, file=sys.stdout, flush=True)

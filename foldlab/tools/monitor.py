"""``foldlab monitor``: progress of a live stream, frame by frame, with the online aligner.

Each frame of each camera is read, embedded and fed to ``ProgressEstimator.stream()``; the monitor prints
the progress and the frame's latency broken down into read, embed, align and fuse (the frame's fusion is
replayed and timed on its own, see :func:`foldlab.evaluate.cost.split_stream_time`), and a summary at
the end (median / p95 ms per stage, frames per second, and whether it keeps up with a target rate).
A file is read as fast as it can be processed unless ``realtime`` paces it at its own frame rate, as a
camera would deliver it; then frames that were processed after the next one was due are counted as late.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from foldlab.alarm import OffTrackAlarm
from foldlab.errors import FoldlabError
from foldlab.progress import ProgressStream
from foldlab.session import Session
from foldlab.tools.sources import STALLED_STATUS, CameraSet, FrameSource, Source, SourceStalled, open_source

__all__ = ["FrameSource", "MonitorSummary", "monitor", "open_source"]

STAGES = ("read", "embed", "align", "fuse", "total")  # the per-frame latencies, in the CSV's column order


@dataclass
class MonitorSummary:
    """Per-frame progress and latencies of a monitoring run, and their summary."""

    progress: list[float] = field(default_factory=list)
    #: each frame's confidence band (foldlab.fusion.band), beside its progress
    lower: list[float] = field(default_factory=list)
    upper: list[float] = field(default_factory=list)
    latency_ms: dict[str, list[float]] = field(default_factory=dict)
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
    #: the off-track alarm's score and flag per frame (empty when the monitor runs without an alarm)
    alarm_score: list[float] = field(default_factory=list)
    off_track: list[bool] = field(default_factory=list)

    @property
    def status(self) -> int:
        """The exit status ``foldlab monitor`` ends with: 0, or ``STALLED_STATUS`` when a camera stalled."""
        return STALLED_STATUS if self.stopped else 0

    @property
    def frames(self) -> int:
        return len(self.progress)

    def stats(self) -> dict[str, dict[str, float]]:
        """Median / p95 / mean ms for each stage that was measured."""
        from foldlab.evaluate.cost import latency_summary

        return {k: latency_summary(v) for k, v in self.latency_ms.items() if v}

    def processing_fps(self) -> float:
        """Frames per second the pipeline sustains (1000 / mean total latency)."""
        total = self.latency_ms.get("total") or []
        return 1000.0 / float(np.mean(total)) if total else math.nan

    def keeps_up(self) -> bool:
        """True when the p95 per-frame latency fits in one frame period of ``target_fps``."""
        total = self.latency_ms.get("total") or []
        return bool(total) and float(np.percentile(total, 95)) <= 1000.0 / self.target_fps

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
            "final_progress": self.progress[-1] if self.progress else None,
            "final_band": [self.lower[-1], self.upper[-1]] if self.lower else None,
            "corrupt_frames": dict(self.corrupt_frames),
            "skipped_frames": self.skipped_frames,
            "stopped": self.stopped,
            "off_track_frames": int(sum(self.off_track)) if self.alarm_score else None,
        }

    def report(self) -> str:
        """The end-of-run summary, as printed by ``foldlab monitor``."""
        lines = [f"{self.frames} frames in {self.wall_s:.2f} s"]
        for stage, s in self.stats().items():
            lines.append(
                f"  {stage:<10} median {s['median']:7.2f} ms   p95 {s['p95']:7.2f} ms   "
                f"mean {s['mean']:7.2f} ms"
            )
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
        if self.alarm_score:
            flagged = [t for t, f in enumerate(self.off_track) if f]
            first = f", first at frame {flagged[0]}" if flagged else ""
            lines.append(f"  off-track alarm: {len(flagged)} of {self.frames} frames flagged{first}")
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
    """
    opened = [open_source(s) for s in sources]
    names = list(session.cameras) if len(session.cameras) == len(opened) else None
    cameras = CameraSet(opened, names, timeout=frame_timeout, retries=frame_retries)
    try:
        return _run(
            session, cameras, realtime, max_frames, target_fps, fps, echo, every, csv_out, plot_out, warmup,
            alarm,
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
) -> MonitorSummary:
    rate = fps or next((s.fps for s in cameras.sources if s.fps), None)
    if realtime and rate is None:
        raise FoldlabError(
            "--realtime needs the source's frame rate; the file does not state one: pass --fps"
        )
    summary = MonitorSummary(fps_source=rate, target_fps=target_fps, latency_ms={k: [] for k in STAGES})
    if warmup:
        # The first inference allocates, and the online aligner's numba kernels compile on first use: pay
        # both before the stream starts, as a monitor that has been running would have.
        first = cameras.peek()
        if first is not None:
            session.stream().update(session.embedder.embed_images(np.stack(_same_size(first))))
    stream = session.stream()
    alarm_stream = alarm.stream() if alarm is not None else None
    start = time.perf_counter()
    t = 0
    with _FrameLog(csv_out, alarm is not None) as log:
        while max_frames is None or t < max_frames:
            if realtime:
                time.sleep(max(0.0, start + t / rate - time.perf_counter()))
            frame = _one_frame(session, cameras, stream)
            if frame is None:  # a stream ended, or a camera stalled (cameras.stopped)
                break
            p, ms, done, emb = frame
            lower, upper = _band(stream)
            flag = None
            if alarm_stream is not None:
                score = alarm_stream.update(emb, stream.last)
                flag = alarm_stream.off_track(score)
                summary.alarm_score.append(score)
                summary.off_track.append(flag)
            summary.progress.append(p)
            summary.lower.append(lower)
            summary.upper.append(upper)
            for k, v in ms.items():
                summary.latency_ms.setdefault(k, []).append(v)
            if realtime and rate and done > start + (t + 1) / rate:
                summary.late_frames += 1
            log.write(t, p, lower, upper, ms, summary.alarm_score[-1] if flag is not None else None, flag)
            if echo is not None and (t % max(1, every) == 0 or flag):
                echo(_line(t, rate, p, lower, upper, ms) + ("  OFF TRACK" if flag else ""))
            t += 1
    summary.wall_s = time.perf_counter() - start
    _finish(summary, cameras, plot_out, rate)
    return summary


def _one_frame(
    session: Session, cameras: CameraSet, stream: ProgressStream
) -> tuple[float, dict[str, float], float, np.ndarray] | None:
    """Read, embed and score one frame of every camera: (progress, ms per stage, when it was done, the
    frame's embeddings)."""
    from foldlab.evaluate.cost import split_stream_time

    t0 = time.perf_counter()
    views = cameras.read()
    if views is None:
        return None
    t1 = time.perf_counter()
    emb = session.embedder.embed_images(np.stack(_same_size(views)))
    t2 = time.perf_counter()
    p = float(stream.update(emb))
    t3 = time.perf_counter()
    ms = {"read": 1000 * (t1 - t0), "embed": 1000 * (t2 - t1), "total": 1000 * (t3 - t0)}
    split = split_stream_time(stream, t3 - t2)  # timed after the frame: not part of its latency
    if split is not None:
        ms["align"], ms["fuse"] = 1000 * split[0], 1000 * split[1]
    else:
        ms["align+fuse"] = 1000 * (t3 - t2)
    return p, ms, t3, emb


def _line(t: int, rate: float | None, p: float, lower: float, upper: float, ms: dict[str, float]) -> str:
    parts = "  ".join(f"{k} {v:6.2f} ms" for k, v in ms.items() if k != "total")
    stamp = f"{t / rate:7.2f} s" if rate else f"{t:6d}"
    return (
        f"frame {t:5d} {stamp}  progress {p:6.3f} [{lower:5.3f}, {upper:5.3f}]  |  {parts}  |  "
        f"total {ms['total']:6.2f} ms"
    )


class _FrameLog:
    """The per-frame CSV (frame, progress, band, latencies), when asked for; closed however the run ends."""

    def __init__(self, path: str | Path | None, alarm: bool = False) -> None:
        self.path = Path(path) if path is not None else None
        self.alarm = alarm
        self._file: Any = None
        self._writer: Any = None

    def __enter__(self) -> _FrameLog:
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "w", newline="")  # noqa: SIM115 - closed in __exit__
            self._writer = csv.writer(self._file)
            self._writer.writerow(
                ["frame", "progress", "band_lower", "band_upper"] + [f"{k}_ms" for k in STAGES]
                + (["alarm_score", "off_track"] if self.alarm else [])
            )
        return self

    def write(self, t: int, p: float, lower: float, upper: float, ms: dict[str, float],
              score: float | None = None, flag: bool | None = None) -> None:
        if self._writer is not None:
            self._writer.writerow(
                [t, f"{p:.6f}", f"{lower:.6f}", f"{upper:.6f}"]
                + [f"{ms.get(k, math.nan):.3f}" for k in STAGES]
                + ([f"{score:.4f}", int(bool(flag))] if self.alarm else [])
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

        band = (np.asarray(summary.lower), np.asarray(summary.upper))
        plot_progress(
            plot_out,
            np.asarray(summary.progress),
            fps=rate,
            band=band,
            title="foldlab monitor: streaming progress",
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

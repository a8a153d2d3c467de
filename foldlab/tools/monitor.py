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
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from foldlab.errors import FoldlabError
from foldlab.session import Session

__all__ = ["FrameSource", "MonitorSummary", "monitor", "open_source"]

class FrameSource:
    """Frames of a video file, a frame folder or a camera (by index), as (H, W, 3) uint8 RGB."""

    def __init__(self, spec: str | int | Path) -> None:
        import cv2

        self.spec = str(spec)
        self.live = isinstance(spec, int) or (isinstance(spec, str) and spec.isdigit())
        self.fps: float | None = None
        self._cap = None
        self._iter: Iterator[np.ndarray] | None = None
        self._peeked: np.ndarray | None = None
        if self.live:
            cap = cv2.VideoCapture(int(spec))
            if not cap.isOpened():
                cap.release()
                raise FoldlabError(f"camera {spec}: cannot be opened (no such device, or it is busy)")
            self._cap = cap
            fps = cap.get(cv2.CAP_PROP_FPS)
            self.fps = float(fps) if math.isfinite(fps) and 0 < fps <= 1000 else None
            self.name = f"camera{spec}"
            return
        path = Path(spec).expanduser()
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such video file or frame folder (or give a camera index: 0, 1, ...)")
        from foldlab.data import iter_frames

        self.name = path.stem
        if path.is_file():
            cap = cv2.VideoCapture(str(path))
            ok = cap.isOpened() and cap.grab()
            fps = cap.get(cv2.CAP_PROP_FPS) if ok else math.nan
            cap.release()
            if not ok:
                raise FoldlabError(f"{path}: cannot read a frame (unreadable, empty or not a video OpenCV decodes)")
            self.fps = float(fps) if math.isfinite(fps) and 0 < fps <= 1000 else None
        self._iter = iter_frames(path)

    def peek(self) -> np.ndarray | None:
        """The next frame, without consuming it (the following ``read`` returns it again)."""
        if self._peeked is None:
            self._peeked = self._read()
        return self._peeked

    def read(self) -> np.ndarray | None:
        """The next frame, or None at the end of the stream."""
        if self._peeked is not None:
            frame, self._peeked = self._peeked, None
            return frame
        return self._read()

    def _read(self) -> np.ndarray | None:
        import cv2

        if self._cap is not None:
            ok, frame = self._cap.read()
            return cv2.cvtColor(frame, cv2.COLOR_BGR2RGB) if ok else None
        assert self._iter is not None
        return next(self._iter, None)

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
        if self._iter is not None and hasattr(self._iter, "close"):
            self._iter.close()


def open_source(spec: str | int | Path) -> FrameSource:
    """A :class:`FrameSource` for a video file, frame folder or camera index."""
    return FrameSource(spec)


@dataclass
class MonitorSummary:
    """Per-frame progress and latencies of a monitoring run, and their summary."""

    progress: list[float] = field(default_factory=list)
    latency_ms: dict[str, list[float]] = field(default_factory=dict)
    fps_source: float | None = None
    late_frames: int = 0
    wall_s: float = 0.0
    target_fps: float = 10.0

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
        }

    def report(self) -> str:
        """The end-of-run summary, as printed by ``foldlab monitor``."""
        lines = [f"{self.frames} frames in {self.wall_s:.2f} s"]
        for stage, s in self.stats().items():
            lines.append(f"  {stage:<10} median {s['median']:7.2f} ms   p95 {s['p95']:7.2f} ms   mean {s['mean']:7.2f} ms")
        verdict = "keeps up" if self.keeps_up() else "does NOT keep up"
        lines.append(
            f"  {self.processing_fps():.1f} frames/s sustained; {verdict} with a {self.target_fps:g} fps stream "
            f"(p95 total <= {1000.0 / self.target_fps:.0f} ms)"
        )
        if self.late_frames:
            lines.append(f"  {self.late_frames} frames finished after the next one was due")
        return "\n".join(lines)


def monitor(
    session: Session,
    sources: Sequence[str | int | Path],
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
) -> MonitorSummary:
    """Stream ``sources`` (one per camera, in the session's camera order) through ``session``
    (:func:`foldlab.session.open_session`), printing one line per ``every`` frames through ``echo``.

    ``warmup`` embeds and aligns the first frame once before the stream starts (not counted), so that
    one-off costs (first inference, numba compilation) do not show as the first frame's latency.
    """
    opened = [open_source(s) for s in sources]
    try:
        return _run(session, opened, realtime, max_frames, target_fps, fps, echo, every, csv_out, plot_out, warmup)
    finally:
        for s in opened:
            s.close()


def _run(session, opened, realtime, max_frames, target_fps, fps, echo, every, csv_out, plot_out,
         warmup) -> MonitorSummary:
    from foldlab.evaluate.cost import split_stream_time

    rate = fps or next((s.fps for s in opened if s.fps), None)
    if realtime and rate is None:
        raise FoldlabError("--realtime needs the source's frame rate; the file does not state one: pass --fps")
    summary = MonitorSummary(fps_source=rate, target_fps=target_fps,
                             latency_ms={k: [] for k in ("read", "embed", "align", "fuse", "total")})
    embedder = session.embedder
    if warmup:
        # The first inference allocates, and the online aligner's numba kernels compile on first use: pay
        # both before the stream starts, as a monitor that has been running would have.
        first = [s.peek() for s in opened]
        if all(f is not None for f in first):
            session.stream().update(embedder.embed_images(np.stack(_same_size(first))))
    stream = session.stream()
    writer = None
    csv_file = None
    if csv_out is not None:
        Path(csv_out).parent.mkdir(parents=True, exist_ok=True)
        csv_file = open(csv_out, "w", newline="")  # noqa: SIM115 - closed below
        writer = csv.writer(csv_file)
        writer.writerow(["frame", "progress", "read_ms", "embed_ms", "align_ms", "fuse_ms", "total_ms"])
    start = time.perf_counter()
    t = 0
    try:
        while max_frames is None or t < max_frames:
            if realtime:
                due = start + t / rate
                delay = due - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
            t0 = time.perf_counter()
            views = [s.read() for s in opened]
            if any(v is None for v in views):
                break
            t1 = time.perf_counter()
            emb = embedder.embed_images(np.stack(_same_size(views)))
            t2 = time.perf_counter()
            p = float(stream.update(emb))
            t3 = time.perf_counter()
            ms = {"read": 1000 * (t1 - t0), "embed": 1000 * (t2 - t1), "total": 1000 * (t3 - t0)}
            split = split_stream_time(stream, t3 - t2)  # timed after the frame: not part of its latency
            if split is not None:
                ms["align"], ms["fuse"] = 1000 * split[0], 1000 * split[1]
            else:
                ms["align+fuse"] = 1000 * (t3 - t2)
            for k, v in ms.items():
                summary.latency_ms.setdefault(k, []).append(v)
            summary.progress.append(p)
            if realtime and rate and t3 > start + (t + 1) / rate:
                summary.late_frames += 1
            if writer is not None:
                writer.writerow([t, f"{p:.6f}"] + [f"{ms.get(k, math.nan):.3f}"
                                                   for k in ("read", "embed", "align", "fuse", "total")])
            if echo is not None and t % max(1, every) == 0:
                parts = "  ".join(f"{k} {v:6.2f} ms" for k, v in ms.items() if k != "total")
                stamp = f"{t / rate:7.2f} s" if rate else f"{t:6d}"
                echo(f"frame {t:5d} {stamp}  progress {p:6.3f}  |  {parts}  |  total {ms['total']:6.2f} ms")
            t += 1
    finally:
        if csv_file is not None:
            csv_file.close()
    summary.wall_s = time.perf_counter() - start
    if summary.frames == 0:
        names = ", ".join(s.spec for s in opened)
        raise FoldlabError(f"{names}: no frame could be read (empty or unreadable stream)")
    if plot_out is not None:
        from foldlab.evaluate.plots import plot_progress

        plot_progress(plot_out, np.asarray(summary.progress), fps=rate, title="foldlab monitor: streaming progress")
    return summary


def _same_size(views: list[np.ndarray]) -> list[np.ndarray]:
    # Cameras of other resolutions are all resized to the model's size by the embedder anyway.
    shapes = {v.shape for v in views}
    if len(shapes) == 1:
        return views
    import cv2

    h, w = views[0].shape[:2]
    return [v if v.shape[:2] == (h, w) else cv2.resize(v, (w, h), interpolation=cv2.INTER_AREA) for v in views]


def _print(line: str) -> None:
    print(line, file=sys.stdout, flush=True)

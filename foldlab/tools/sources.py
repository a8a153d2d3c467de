"""Where ``foldlab monitor`` gets its frames: video files, frame folders, cameras, streams, and a guard
that never lets a camera hang the monitor silently.

* :class:`FrameSource`: one camera's frames as (H, W, 3) uint8 RGB, from a video file, a frame folder, a
  camera index (``0``) or a stream URL (``rtsp://...``). A frame that cannot be decoded raises
  :class:`CorruptFrame` and the source goes on with the next one.
* :class:`IterSource` (any iterable of frames, e.g. a generator) and :class:`LoopSource` (a recording read
  over and over: a long stream for soak tests) behave the same.
* :class:`CameraSet` reads one frame of every camera at a time. With a ``timeout`` each camera is read by its
  own thread, so a camera whose next frame does not arrive is *reported* ("camera cam1: no frame for 5.0 s,
  waiting (1 of 3)"), waited for a bounded number of times, and then given up on: ``read`` returns None and
  ``stopped`` says which camera stalled. A corrupt frame (decode failure, not (H, W, 3) uint8, all NaN) is
  reported with its camera and index and replaced by that camera's previous frame, which keeps the cameras in
  step and gives one progress value per frame of the stream, as a monitoring user reads it; a corrupt first
  frame has nothing to repeat, so that frame of every camera is skipped. Both are counted.
"""

from __future__ import annotations

import math
import queue
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from foldlab.errors import FoldlabError

__all__ = [
    "STALLED_STATUS",
    "CameraSet",
    "CorruptFrame",
    "FrameSource",
    "IterSource",
    "LoopSource",
    "Source",
    "SourceStalled",
    "frame_problem",
    "open_source",
]

#: exit status of ``foldlab monitor`` when a camera stalled or kept sending corrupt frames (2: a user error)
STALLED_STATUS = 3

# How often a live camera whose read fails is asked again (it may come back: a cable, a restarting stream).
_LIVE_RETRY_S = 0.05


class CorruptFrame(FoldlabError):
    """A frame that cannot be used, raised by a source's ``read``; the source goes on with the next frame."""

    def __init__(self, reason: str, index: int | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.index = index


class SourceStalled(FoldlabError):
    """A camera delivered no frame within the monitor's timeout and retries (or only corrupt ones)."""


@runtime_checkable
class Source(Protocol):
    """What the monitor reads: ``read()`` -> the next (H, W, 3) uint8 RGB frame, None at the end."""

    name: str
    spec: str
    fps: float | None

    def read(self) -> np.ndarray | None: ...

    def close(self) -> None: ...


def _fps_or_none(fps: float) -> float | None:
    return float(fps) if math.isfinite(fps) and 0 < fps <= 1000 else None


class FrameSource:
    """Frames of a video file, a frame folder, a camera (by index) or a stream URL, as (H, W, 3) uint8 RGB.

    ``index`` is the number of frames read so far (the next frame's index). A video frame that fails to
    decode before the container's frame count, or an image of a frame folder that cannot be read, raises
    :class:`CorruptFrame`; the next ``read`` returns the frame after it. A live source (camera, URL) whose
    read fails is asked again until it delivers (the caller's timeout decides how long that may take).
    """

    def __init__(self, spec: str | int | Path) -> None:
        import cv2

        self.spec = str(spec)
        self.live = isinstance(spec, int) or (isinstance(spec, str) and (spec.isdigit() or "://" in spec))
        self.fps: float | None = None
        self.index = 0
        self._cap: Any = None
        self._count = 0  # frames the container says it has (0: unknown)
        self._files: list[Path] | None = None
        self._peeked: np.ndarray | None = None
        self._closed = False
        if self.live:
            url = isinstance(spec, str) and "://" in spec
            cap = cv2.VideoCapture(spec if url else int(spec))
            if not cap.isOpened():
                cap.release()
                what = "stream" if url else "camera"
                raise FoldlabError(f"{what} {spec}: cannot be opened (no such device, or it is busy)")
            self._cap = cap
            self.fps = _fps_or_none(cap.get(cv2.CAP_PROP_FPS))
            self.name = self.spec if url else f"camera{spec}"
            return
        path = Path(spec).expanduser()
        if not path.exists():
            raise FileNotFoundError(
                f"{path}: no such video file or frame folder (or give a camera index: 0, 1, ...)")
        self.name = path.stem
        self.path = path
        if path.is_dir():
            from foldlab.data import frame_files

            self._files = frame_files(path)
            return
        cap = cv2.VideoCapture(str(path))
        ok = cap.isOpened() and cap.grab()
        fps = cap.get(cv2.CAP_PROP_FPS) if ok else math.nan
        cap.release()
        if not ok:
            raise FoldlabError(
                f"{path}: cannot read a frame (unreadable, empty or not a video OpenCV decodes)")
        self.fps = _fps_or_none(fps)
        self._cap = cv2.VideoCapture(str(path))
        count = self._cap.get(cv2.CAP_PROP_FRAME_COUNT)
        self._count = int(count) if math.isfinite(count) and count > 0 else 0

    def peek(self) -> np.ndarray | None:
        """The next frame, without consuming it (the following ``read`` returns it again)."""
        if self._peeked is None:
            self._peeked = self._read()
        return self._peeked

    def read(self) -> np.ndarray | None:
        """The next frame, or None at the end; raises :class:`CorruptFrame` for one that cannot be used."""
        if self._peeked is not None:
            frame, self._peeked = self._peeked, None
            return frame
        return self._read()

    def _read(self) -> np.ndarray | None:
        import cv2

        i = self.index
        if self._files is not None:
            if i >= len(self._files):
                return None
            self.index += 1
            image = cv2.imread(str(self._files[i]), cv2.IMREAD_COLOR)
            if image is None:
                raise CorruptFrame(f"{self._files[i].name} cannot be read as an image", i)
            return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
        while not self._closed:
            ok, frame = self._cap.read()
            if ok:
                self.index += 1
                return cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
            if not self.live:
                if i >= self._count:
                    return None
                # OpenCV skips a frame it cannot decode: the container still has frames after it.
                self.index += 1
                raise CorruptFrame("cannot be decoded", i)
            time.sleep(_LIVE_RETRY_S)
        return None

    def close(self) -> None:
        self._closed = True
        if self._cap is not None:
            self._cap.release()


class IterSource:
    """A source over any iterable of frames (a generator, a list): for tests, simulators and replays.

    An item that is an exception is raised by ``read`` (a :class:`CorruptFrame` stands for a bad frame).
    """

    def __init__(self, frames: Iterable[Any], name: str = "frames", fps: float | None = None) -> None:
        self._it: Iterator[Any] = iter(frames)
        self.name = self.spec = name
        self.fps = fps
        self.index = 0

    def read(self) -> np.ndarray | None:
        item = next(self._it, None)
        if item is None:
            return None
        self.index += 1
        if isinstance(item, BaseException):
            raise item
        return item

    def close(self) -> None:
        close = getattr(self._it, "close", None)
        if callable(close):
            close()


class LoopSource:
    """``spec`` (a video file or frame folder) read from the start again each time it ends, ``frames`` frames
    in all: a long stream out of a short recording (each pass re-opens and decodes the file)."""

    def __init__(self, spec: str | Path, frames: int) -> None:
        self._spec = spec
        self._source = FrameSource(spec)
        self.name = self._source.name
        self.spec = f"{spec} (looped, {frames} frames)"
        self.fps = self._source.fps
        self.frames = int(frames)
        self.index = 0
        self.passes = 1

    def read(self) -> np.ndarray | None:
        if self.index >= self.frames:
            return None
        frame = self._source.read()
        if frame is None:
            self._source.close()
            self._source = FrameSource(self._spec)
            self.passes += 1
            frame = self._source.read()
            if frame is None:
                return None
        self.index += 1
        return frame

    def close(self) -> None:
        self._source.close()


def open_source(spec: str | int | Path | Source) -> Source:
    """A :class:`FrameSource` for a video file, frame folder, camera index or stream URL; a source object
    (anything with ``read`` and ``close``, e.g. :class:`IterSource`) is returned as it is."""
    if callable(getattr(spec, "read", None)) and callable(getattr(spec, "close", None)):
        return spec  # type: ignore[return-value]
    return FrameSource(spec)  # type: ignore[arg-type]


def frame_problem(frame: Any) -> str | None:
    """Why ``frame`` cannot be embedded (not an (H, W, 3) uint8 image, all NaN), or None when it can."""
    if not isinstance(frame, np.ndarray):
        return f"not an image array ({type(frame).__name__})"
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.shape[0] == 0 or frame.shape[1] == 0:
        return f"shape {frame.shape}, expected (H, W, 3) RGB"
    if frame.dtype != np.uint8:
        if frame.dtype.kind == "f" and np.isnan(frame).all():
            return "all NaN"
        return f"dtype {frame.dtype}, expected uint8 RGB"
    return None


class _Reader:
    """One camera's reads on a thread of their own, so that the monitor can stop waiting for them.

    The thread is a daemon: a read that never returns cannot keep the process alive at exit. A source is
    closed by the thread that reads it, never under a read in progress.
    """

    def __init__(self, source: Source) -> None:
        self.source = source
        self._requests: queue.SimpleQueue[bool] = queue.SimpleQueue()
        self._results: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
        self.pending = False
        self._thread = threading.Thread(target=self._serve, daemon=True, name=f"foldlab-read-{source.name}")
        self._thread.start()

    def _serve(self) -> None:
        while self._requests.get():
            self._results.put(_read_one(self.source))
        self.source.close()

    def request(self) -> None:
        if not self.pending:
            self._requests.put(True)
            self.pending = True

    def result(self, timeout: float) -> tuple[str, Any]:
        """The pending read's outcome; :class:`queue.Empty` when it has not come within ``timeout`` s."""
        out = self._results.get(timeout=max(0.0, timeout))
        self.pending = False
        return out

    def close(self) -> None:
        self._requests.put(False)  # served after a read in progress, if any, returns


def _read_one(source: Source) -> tuple[str, Any]:
    try:
        frame = source.read()
    except CorruptFrame as exc:
        return "corrupt", exc.reason
    except Exception as exc:  # a decoder's own error is one bad frame, not the end of the monitor
        return "corrupt", f"{type(exc).__name__}: {exc}"
    if frame is None:
        return "end", None
    problem = frame_problem(frame)
    return ("corrupt", problem) if problem else ("frame", frame)


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class CameraSet:
    """One frame of every camera at a time, read safely (see the module docstring).

    Args:
        sources: one source per camera, in the model's camera order.
        names: the cameras' names in messages (default: the sources' names).
        timeout: seconds to wait for a camera's next frame before saying so; None reads without threads
            and waits for ever (as a plain loop would).
        retries: waits of ``timeout`` after the first before a silent camera is given up on.
        corrupt_limit: corrupt frames of one camera in a row after which it is given up on.
        warn: where the reports go (default: stderr).
        report_every: after the first 5 corrupt frames of a camera, report only every N-th.
    """

    def __init__(
        self,
        sources: Sequence[Source],
        names: Sequence[str] | None = None,
        *,
        timeout: float | None = 5.0,
        retries: int = 3,
        corrupt_limit: int = 100,
        warn: Callable[[str], None] | None = None,
        report_every: int = 100,
    ) -> None:
        if timeout is not None and not timeout > 0:
            raise FoldlabError(f"frame timeout: {timeout} s; expected a positive number of seconds (or None)")
        if retries < 0:
            raise FoldlabError(f"frame retries: {retries}; expected 0 or more")
        self.sources = list(sources)
        self.names = list(names) if names is not None and len(names) == len(sources) else [
            s.name for s in self.sources]
        self.timeout = timeout
        self.retries = int(retries)
        self.corrupt_limit = int(corrupt_limit)
        self.warn = warn or _stderr
        self.report_every = max(1, int(report_every))
        self._readers = [_Reader(s) for s in self.sources] if timeout is not None else None
        self._last: list[np.ndarray | None] = [None] * len(self.sources)
        self._index = [0] * len(self.sources)  # the next frame's index, per camera
        self._in_a_row = [0] * len(self.sources)
        self._peeked: list[np.ndarray] | None = None
        #: corrupt frames per camera name; frames replaced by the camera's previous one; frame sets skipped
        self.corrupt: dict[str, int] = {}
        self.replaced = 0
        self.skipped = 0
        #: why the stream was given up on (a camera stalled, or sent only corrupt frames); None otherwise
        self.stopped: str | None = None
        #: seconds spent waiting beyond ``timeout`` for late frames
        self.waited_s = 0.0

    # -- reading ------------------------------------------------------------------------------------
    def peek(self) -> list[np.ndarray] | None:
        """The next frame of every camera, without consuming it (the next ``read`` returns it)."""
        if self._peeked is None:
            self._peeked = self.read()
        return self._peeked

    def read(self) -> list[np.ndarray] | None:
        """The next frame of every camera, or None when a stream ended or was given up on (``stopped``)."""
        if self._peeked is not None:
            views, self._peeked = self._peeked, None
            return views
        while self.stopped is None:
            outcomes = self._read_all()
            if outcomes is None:
                return None
            if any(kind == "end" for kind, _ in outcomes):
                return None
            views = self._repair(outcomes)
            if views is not None:
                return views
        return None

    def _read_all(self) -> list[tuple[str, Any]] | None:
        if self._readers is None:
            return [_read_one(s) for s in self.sources]
        for r in self._readers:
            r.request()  # the cameras are read side by side
        start = time.perf_counter()
        outcomes = []
        for c, r in enumerate(self._readers):
            out = self._wait(c, r, start)
            if out is None:
                return None
            outcomes.append(out)
        return outcomes

    def _wait(self, c: int, reader: _Reader, start: float) -> tuple[str, Any] | None:
        assert self.timeout is not None
        name, index = self.names[c], self._index[c]
        for attempt in range(self.retries + 1):
            try:
                out = reader.result(start + (attempt + 1) * self.timeout - time.perf_counter())
            except queue.Empty:
                waited = (attempt + 1) * self.timeout  # nominal: the message is the same on a busy machine
                if attempt < self.retries:
                    self.warn(f"camera {name}: no frame for {waited:.1f} s (frame {index}), waiting "
                              f"({attempt + 1} of {self.retries})")
                continue
            if attempt:
                late = time.perf_counter() - start
                self.waited_s += late - self.timeout
                self.warn(f"camera {name}: frame {index} came after {late:.1f} s; going on")
            return out
        waited = (self.retries + 1) * self.timeout
        self.stopped = (f"camera {name} ({self.sources[c].spec}): no frame for {waited:.1f} s at frame "
                        f"{index} ({self.retries + 1} waits of {self.timeout:g} s); gave up")
        self.warn(self.stopped)
        return None

    def _repair(self, outcomes: list[tuple[str, Any]]) -> list[np.ndarray] | None:
        """The frames, a corrupt one replaced by its camera's previous frame; None to skip this frame set."""
        views: list[np.ndarray] = []
        # A corrupt frame of a camera with no earlier frame to repeat: this frame of every camera is skipped.
        skip = any(kind != "frame" and self._last[c] is None for c, (kind, _) in enumerate(outcomes))
        for c, (kind, value) in enumerate(outcomes):
            index = self._index[c]
            self._index[c] += 1
            if kind == "frame":
                self._last[c] = value
                self._in_a_row[c] = 0
                views.append(value)
                continue
            name = self.names[c]
            n = self.corrupt[name] = self.corrupt.get(name, 0) + 1
            self._in_a_row[c] += 1
            previous = self._last[c]
            if self._in_a_row[c] >= self.corrupt_limit:
                self.stopped = (f"camera {name} ({self.sources[c].spec}): {self._in_a_row[c]} corrupt frames "
                                f"in a row, the last frame {index}: {value}; gave up")
                self.warn(self.stopped)
                return None
            what = "skipped with the other cameras' frame" if skip else f"replaced by its frame {index - 1}"
            if n <= 5 or n % self.report_every == 0:
                more = f" ({n} corrupt so far; reporting every {self.report_every}th)" if n >= 5 else ""
                self.warn(f"camera {name}: frame {index} corrupt ({value}), {what}{more}")
            if previous is not None:
                views.append(previous)
        if skip:
            self.skipped += 1
            return None
        self.replaced += sum(kind != "frame" for kind, _ in outcomes)
        return views

    def close(self) -> None:
        """Close every source (a stalled camera's when its read returns, by its own thread)."""
        if self._readers is None:
            for s in self.sources:
                s.close()
            return
        for r in self._readers:
            r.close()

"""One camera's frames: a video file, a frame folder, a camera index or a stream URL, any iterable of frames,
or a recording read over and over; each as (H, W, 3) uint8 RGB.

A frame that cannot be decoded raises :class:`CorruptFrame` and the source goes on with the next one;
:func:`frame_problem` says why a frame a source returned cannot be used. Reading every camera at once,
safely, is :mod:`foldlab.tools.camera_set`'s job.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from foldlab.errors import FoldlabError

__all__ = [
    "CorruptFrame",
    "FrameSource",
    "IterSource",
    "LoopSource",
    "Source",
    "frame_problem",
    "open_source",
]

# How often a live camera whose read fails is asked again (it may come back: a cable, a restarting stream).
_LIVE_RETRY_S = 0.05


class CorruptFrame(FoldlabError):
    """A frame that cannot be used, raised by a source's ``read``; the source goes on with the next frame."""

    def __init__(self, reason: str, index: int | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.index = index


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


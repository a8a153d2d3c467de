"""Every camera's next frame at a time, read so that no camera can hang the monitor silently.

With a ``timeout`` each camera is read by its own thread, so a camera whose next frame does not arrive is
*reported*, waited for a bounded number of times, and then given up on; a corrupt frame is reported and
replaced by that camera's previous frame (see :class:`CameraSet`). The single-camera readers are in
:mod:`foldlab.tools.frame_readers`.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from foldlab.errors import FoldlabError
from foldlab.tools.frame_readers import CorruptFrame, Source, frame_problem

__all__ = ["STALLED_STATUS", "CameraSet", "SourceStalled"]

#: exit status of ``foldlab monitor`` when a camera stalled or kept sending corrupt frames (2: a user error)
STALLED_STATUS = 3


class SourceStalled(FoldlabError):
    """A camera delivered no frame within the monitor's timeout and retries (or only corrupt ones)."""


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

    def close(self, wait: float = 5.0) -> None:
        self._requests.put(False)  # served after a read in progress, if any, returns
        # Wait for the thread to release its source: a daemon thread still inside OpenCV when the interpreter
        # exits aborts the process ("terminate called without an active exception"). A stalled read is not
        # waited for beyond ``wait`` seconds.
        self._thread.join(timeout=wait)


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
            r.close(wait=0.5 if r.pending else 5.0)  # a read still in flight may never return: barely wait

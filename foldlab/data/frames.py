"""Frame I/O: the frames of a video file or frame folder as uint8 **RGB** arrays, counted, read or streamed.

Every reader of frames in foldlab (the datasets' layouts, the frame cache, the embedder, the tools) goes
through here, so colour order, resizing and the errors for unreadable input are the same everywhere.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from foldlab.data.demo import DatasetError, Demo
from foldlab.data.format import is_frame_file

__all__ = [
    "count_frames",
    "frame_files",
    "hash_demo_sources",
    "iter_frames",
    "probe_video",
    "read_demo_frames",
    "read_frames",
]

# Decoding forward is cheaper than a seek for gaps up to this many frames.
_SEEK_AFTER = 8


def frame_files(folder: Path) -> list[Path]:
    """The frame images of a frame folder (``000000.png``, ``0001.jpg`` ...), in numeric order."""
    frames = [(int(p.stem), p) for p in Path(folder).iterdir() if is_frame_file(p)]
    frames.sort()
    return [p for _, p in frames]


def _open_video(path: Path) -> cv2.VideoCapture:
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        cap.release()
        raise DatasetError(f"{path}: cannot open video (unreadable or not a video OpenCV can decode)")
    return cap


def count_frames(source: Path) -> int:
    """Number of frames of a video file or frame folder.

    ``CAP_PROP_FRAME_COUNT`` comes from the container header and can be wrong (truncated files, streams
    without an index): it is verified by seeking to the last frame it claims and checking that no frame
    follows; if that fails the frames are counted by decoding.
    """
    source = Path(source)
    if source.is_dir():
        return len(frame_files(source))
    return probe_video(source)[0]


def probe_video(path: Path) -> tuple[int, float | None]:
    """(verified frame count, container frame rate or None) with one open of the file."""
    cap = _open_video(path)
    try:
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        # Containers without a rate report 0, some report nonsense like 90000 (the time base).
        rate = fps if math.isfinite(fps) and 0.0 < fps <= 1000.0 else None
        claimed = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        if claimed > 0 and cap.set(cv2.CAP_PROP_POS_FRAMES, claimed - 1):
            if cap.grab() and not cap.grab():
                return claimed, rate
        cap.release()
        cap = _open_video(path)
        n = 0
        while cap.grab():
            n += 1
        return n, rate
    finally:
        cap.release()


def _to_rgb(frame: np.ndarray, size: int | None) -> np.ndarray:
    if frame.ndim == 2:
        frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2RGB)
    elif frame.shape[2] == 4:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGRA2RGB)
    else:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    if size is not None and frame.shape[:2] != (size, size):
        frame = cv2.resize(frame, (size, size), interpolation=cv2.INTER_AREA)
    return frame


def _read_image(path: Path, size: int | None) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise DatasetError(f"{path}: cannot read image (corrupt or not a PNG/JPEG file)")
    return _to_rgb(img, size)


def _stack(frames: list[np.ndarray], source: Path, size: int | None) -> np.ndarray:
    if not frames:
        s = size or 0
        return np.zeros((0, s, s, 3), np.uint8)
    shapes = {f.shape for f in frames}
    if len(shapes) > 1:
        raise DatasetError(
            f"{source}: frames have different sizes {sorted(shapes)}; pass size= to resize them"
        )
    return np.stack(frames)


def read_frames(
    source: Path,
    size: int | None = None,
    *,
    num_frames: int | None = None,
    indices: Sequence[int] | None = None,
) -> np.ndarray:
    """Frames of a video file or frame folder as a (T, H, W, 3) uint8 **RGB** array.

    ``size`` resizes every frame to ``size x size`` (``cv2.INTER_AREA``). ``num_frames`` reads only the first
    frames (a demo whose cameras were trimmed); ``indices`` reads just those frames, in the order given
    (a video seeks, so a few frames out of a long video are cheap). A source that has fewer frames than asked
    for raises :class:`DatasetError`.
    """
    source = Path(source)
    if indices is not None:
        return _read_indices(source, size, [int(i) for i in indices])
    return _stack(list(iter_frames(source, size, num_frames=num_frames)), source, size)


def iter_frames(
    source: Path, size: int | None = None, *, num_frames: int | None = None
) -> Iterator[np.ndarray]:
    """Yield the frames of a video file or frame folder one at a time, as (H, W, 3) uint8 RGB.

    Like :func:`read_frames` without holding the whole sequence in memory.
    """
    source = Path(source)
    if source.is_dir():
        files = frame_files(source)
        if num_frames is not None:
            if len(files) < num_frames:
                raise DatasetError(f"{source}: has {len(files)} frames, {num_frames} expected")
            files = files[:num_frames]
        for f in files:
            yield _read_image(f, size)
        return
    cap = _open_video(source)
    n = 0
    try:
        while num_frames is None or n < num_frames:
            ok, frame = cap.read()
            if not ok:
                break
            n += 1
            yield _to_rgb(frame, size)
    finally:
        cap.release()
    if num_frames is not None and n < num_frames:
        raise DatasetError(f"{source}: decoded {n} frames, {num_frames} expected")


def _read_indices(source: Path, size: int | None, indices: list[int]) -> np.ndarray:
    if source.is_dir():
        files = frame_files(source)
        bad = [i for i in indices if not 0 <= i < len(files)]
        if bad:
            raise DatasetError(f"{source}: frame {bad[0]} requested, the folder has {len(files)} frames")
        return _stack([_read_image(files[i], size) for i in indices], source, size)
    cap = _open_video(source)
    out: dict[int, np.ndarray] = {}
    try:
        pos = -1  # index of the frame the next read() returns, minus one
        for i in sorted(set(indices)):
            if i < 0:
                raise DatasetError(f"{source}: negative frame index {i}")
            if i != pos + 1:
                if pos < i <= pos + _SEEK_AFTER:
                    while pos + 1 < i and cap.grab():
                        pos += 1
                else:
                    cap.set(cv2.CAP_PROP_POS_FRAMES, i)
                    pos = i - 1
            ok, frame = cap.read()
            if not ok:
                raise DatasetError(f"{source}: cannot decode frame {i}")
            pos = i
            out[i] = _to_rgb(frame, size)
    finally:
        cap.release()
    return _stack([out[i] for i in indices], source, size)


def read_demo_frames(
    demo: Demo, size: int | None = None, cameras: Sequence[str] | None = None
) -> np.ndarray:
    """All frames of a demo as (V, T, H, W, 3) uint8 RGB, cameras in ``demo.cameras`` order (or
    ``cameras``)."""
    names = list(cameras) if cameras is not None else list(demo.cameras)
    return np.stack([read_frames(demo.cameras[c], size, num_frames=demo.num_frames) for c in names])


class Hasher(Protocol):
    """What :func:`hash_demo_sources` needs of a hash: a :mod:`hashlib` object."""

    def update(self, data: bytes, /) -> None: ...


def hash_demo_sources(h: Hasher, demo: Demo, cameras: Sequence[str] | None = None) -> None:
    """Feed ``h`` (a :mod:`hashlib` object) the identity of the demo's source files: per camera (in
    ``cameras`` or ``demo.cameras`` order) its name, then every file's resolved path, size and mtime_ns.

    Caches key their files on it, so a changed video or frame gives a new key.
    """
    for cam in cameras if cameras is not None else demo.cameras:
        src = Path(demo.cameras[cam])
        files = frame_files(src) if src.is_dir() else [src]
        h.update(f"|{cam}".encode())
        for f in files:
            try:
                st = f.stat()
            except OSError as e:
                raise DatasetError(f"{f}: cannot stat ({e})") from e
            h.update(f"|{f.resolve()}|{st.st_size}|{st.st_mtime_ns}".encode())

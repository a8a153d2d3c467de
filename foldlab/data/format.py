"""The DATA.md on-disk format, defined once: file names, the text files' syntax, how to read and write them.

The readers (:mod:`foldlab.data.demo_folder`, :mod:`foldlab.data.splits`) and the writers (the synthetic
generator, :func:`~foldlab.data.write_experts`) both use this module, so the two cannot drift apart.

::

    <root>/<demo_id>/<camera>.mp4 | <camera>/000000.png ...   one video or frame folder per camera
    <root>/<demo_id>/progress.csv                              optional: frame,progress[,phase]
    <root>/<demo_id>/meta.json                                 optional: {"fps": 10, ...}
    <root>/experts.txt                                         optional: expert demo ids
    <root>/splits.json                                         optional: {"train": [...], "val": [...], ...}
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from foldlab.data.demo import DatasetError

__all__ = [
    "EXPERTS_FILE",
    "FRAME_EXTENSIONS",
    "META_FILE",
    "PROGRESS_COLUMNS",
    "PROGRESS_FILE",
    "SPLITS",
    "SPLITS_FILE",
    "VIDEO_EXTENSIONS",
    "format_id_list",
    "format_meta",
    "format_progress_csv",
    "format_splits",
    "frame_file_name",
    "is_frame_file",
    "read_id_list",
    "read_json_object",
    "read_progress",
    "video_file_name",
]

VIDEO_EXTENSIONS = (".mp4", ".avi", ".mov", ".mkv")
FRAME_EXTENSIONS = (".png", ".jpg", ".jpeg")
PROGRESS_FILE = "progress.csv"
META_FILE = "meta.json"
EXPERTS_FILE = "experts.txt"
SPLITS_FILE = "splits.json"
SPLITS = ("train", "val", "test")
# progress.csv's header: the first two columns, and the optional third one.
PROGRESS_COLUMNS = ("frame", "progress")
PHASE_COLUMN = "phase"
# Frame files are named by their number; foldlab writes six digits, it reads any number of them.
FRAME_DIGITS = 6

_FRAME_NAME = re.compile(r"^(\d+)$")


# --------------------------------------------------------------------------------------------- names


def frame_file_name(t: int, ext: str = ".png") -> str:
    """The file name of frame ``t`` in a camera's frame folder (``000042.png``)."""
    return f"{t:0{FRAME_DIGITS}d}{ext}"


def is_frame_file(path: Path) -> bool:
    """Whether ``path`` is named like a frame of a frame folder (digits + a PNG/JPEG extension)."""
    return (
        path.suffix.lower() in FRAME_EXTENSIONS
        and _FRAME_NAME.match(path.stem) is not None
        and not path.name.startswith(".")
    )


def video_file_name(camera: str, ext: str = ".mp4") -> str:
    """The file name of camera ``camera``'s video in a demo folder (``cam0.mp4``)."""
    if ext not in VIDEO_EXTENSIONS:
        raise ValueError(f"video extension {ext!r}; accepted: {', '.join(VIDEO_EXTENSIONS)}")
    return f"{camera}{ext}"


# --------------------------------------------------------------------------------------------- reading


def read_json_object(path: Path, expected: str) -> dict[str, Any]:
    """The JSON object in ``path``; a file that is not valid JSON, or holds anything but an object, is a
    ``DatasetError`` naming the file and ``expected`` (what the object should look like)."""
    try:
        value = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DatasetError(f"{path}: not valid JSON ({e})") from e
    if not isinstance(value, dict):
        raise DatasetError(f"{path}: must hold a JSON object {expected}, got {type(value).__name__}")
    return value


def read_id_list(path: Path) -> list[str]:
    """The ids in a one-per-line file (``experts.txt``); ``#`` starts a comment."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise DatasetError(f"{path}: cannot read ({e})") from e
    ids = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            ids.append(line)
    return ids


def _progress_header(path: Path, rows: list[list[str]]) -> list[str]:
    if not rows:
        raise DatasetError(f"{path}: empty; expected a header `frame,progress[,phase]` and one row per frame")
    header = [c.strip() for c in rows[0]]
    ok = tuple(header[:2]) == PROGRESS_COLUMNS and (len(header) == 2 or header[2:] == [PHASE_COLUMN])
    if not ok:
        raise DatasetError(
            f"{path}: header is {','.join(header)!r}, expected 'frame,progress' or 'frame,progress,phase'"
        )
    return header


def read_progress(
    path: Path, num_frames: int, max_frames: int | None = None
) -> tuple[np.ndarray, list[str] | None]:
    """Read a ``progress.csv`` (``frame,progress[,phase]``, one row per frame, progress in [0, 1]).

    The file may be up to ``max_frames`` rows long when the cameras were trimmed; it is cut to ``num_frames``.
    """
    max_frames = max_frames or num_frames
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as e:
        raise DatasetError(f"{path}: cannot read ({e})") from e
    rows = [r for r in rows if any(c.strip() for c in r)]
    header = _progress_header(path, rows)
    body = rows[1:]
    if not num_frames <= len(body) <= max_frames:
        want = f"{num_frames}" if max_frames == num_frames else f"{num_frames}-{max_frames}"
        raise DatasetError(f"{path}: has {len(body)} rows, the demo has {want} frames (one row per frame)")
    progress = np.empty(num_frames, np.float64)
    phase: list[str] = []
    for i, row in enumerate(body[:num_frames]):
        line = i + 2
        if len(row) != len(header):
            raise DatasetError(f"{path}, line {line}: {len(row)} columns, header has {len(header)}")
        try:
            frame = int(row[0])
            value = float(row[1])
        except ValueError as e:
            raise DatasetError(
                f"{path}, line {line}: frame must be an integer and progress a number ({e})"
            ) from e
        if frame != i:
            raise DatasetError(
                f"{path}, line {line}: frame {frame}, expected {i} (rows in frame order from 0)"
            )
        if not (math.isfinite(value) and 0.0 <= value <= 1.0):
            raise DatasetError(f"{path}, line {line}: progress {row[1]!r} is outside [0, 1]")
        progress[i] = value
        if len(header) == 3:
            phase.append(row[2].strip())
    return progress, (phase if len(header) == 3 else None)


# --------------------------------------------------------------------------------------------- writing


def format_progress_csv(progress: Sequence[float], phase: Sequence[str] | None = None) -> str:
    """The text of a ``progress.csv``: the header, then one ``frame,progress[,phase]`` row per frame
    (progress with six decimals)."""
    if phase is not None and len(phase) != len(progress):
        raise ValueError(f"{len(progress)} progress values but {len(phase)} phase labels")
    columns = [*PROGRESS_COLUMNS, PHASE_COLUMN] if phase is not None else list(PROGRESS_COLUMNS)
    rows = [",".join(columns)]
    for t, value in enumerate(progress):
        rows.append(f"{t},{float(value):.6f}" + (f",{phase[t]}" if phase is not None else ""))
    return "\n".join(rows) + "\n"


def format_meta(meta: Mapping[str, Any]) -> str:
    """The text of a ``meta.json`` (keys sorted, so equal metadata gives equal bytes)."""
    return json.dumps(meta, indent=1, sort_keys=True) + "\n"


def format_id_list(ids: Sequence[str], comment: str | None = None) -> str:
    """The text of an ``experts.txt``: an optional ``# comment`` line, then one id per line."""
    head = f"# {comment}\n" if comment else ""
    return head + "".join(f"{i}\n" for i in ids)


def format_splits(splits: Mapping[str, Sequence[str]]) -> str:
    """The text of a ``splits.json`` (``{"train": [...], "val": [...], "test": [...]}``)."""
    unknown = sorted(set(splits) - set(SPLITS))
    if unknown:
        raise ValueError(f"splits {unknown}; accepted: {', '.join(SPLITS)}")
    return json.dumps({k: list(v) for k, v in splits.items()}, indent=1) + "\n"

"""Reader of the dataset layout described in DATA.md.

::

    <root>/<demo_id>/<camera>.mp4 | <camera>/000000.png ...   one video or frame folder per camera
    <root>/<demo_id>/progress.csv                              optional: frame,progress[,phase]
    <root>/<demo_id>/meta.json                                 optional: {"fps": 10, ...}
    <root>/experts.txt                                         optional: expert demo ids
    <root>/splits.json                                         optional: {"train": [...], "val": [...], "test": [...]}

:func:`load_dataset` returns a :class:`DemoIndex`; every bad input raises :class:`DatasetError` with the file
that is wrong in its message. Nothing under ``root`` is ever written: caches live elsewhere
(:mod:`foldlab.data.cache`), and a drawn choice of experts is written next to a run's outputs with
:func:`write_experts`.
"""

from __future__ import annotations

import csv
import json
import math
import re
import warnings
from collections import Counter
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from foldlab.errors import FoldlabError

__all__ = [
    "FRAME_EXTENSIONS",
    "VIDEO_EXTENSIONS",
    "DatasetError",
    "DatasetWarning",
    "Demo",
    "DemoIndex",
    "count_frames",
    "frame_files",
    "iter_frames",
    "load_dataset",
    "read_demo_folder",
    "read_demo_frames",
    "read_frames",
    "write_experts",
    "write_splits",
]

VIDEO_EXTENSIONS = (".mp4", ".avi", ".mov", ".mkv")
FRAME_EXTENSIONS = (".png", ".jpg", ".jpeg")
SPLITS = ("train", "val", "test")
# Cameras of one demo may differ by this many frames (real recordings); more is an error.
MAX_TRIM = 2

_FRAME_NAME = re.compile(r"^(\d+)$")


class DatasetError(FoldlabError):
    """A dataset that does not follow DATA.md; the message names the file and what is accepted."""


class DatasetWarning(UserWarning):
    """Something in a dataset that foldlab fixed up (e.g. trimmed frames) and the user may want to fix."""


@dataclass(frozen=True, eq=False)
class Demo:
    """One demo: V synchronised cameras of ``num_frames`` frames each.

    ``cameras`` maps camera name -> video file or frame folder, in the index's camera order.
    ``progress`` (float64, (T,)) and ``phase`` come from ``progress.csv`` and are for evaluation only.
    """

    id: str
    path: Path
    cameras: dict[str, Path]
    num_frames: int
    fps: float
    meta: dict = field(default_factory=dict)
    progress: np.ndarray | None = None
    phase: list[str] | None = None

    @property
    def duration(self) -> float:
        """Length of the demo in seconds."""
        return self.num_frames / self.fps


@dataclass
class DemoIndex:
    """All demos of a dataset, its cameras (sorted), its splits and its experts.

    ``experts_drawn`` / ``splits_drawn`` say whether the experts / splits were drawn by foldlab (no
    ``experts.txt`` / ``splits.json``); then :func:`write_experts` / :func:`write_splits` record the choice.
    """

    root: Path
    demos: dict[str, Demo]
    cameras: list[str]
    splits: dict[str, list[str]]
    experts: list[str]
    layout: str = "foldlab"
    experts_drawn: bool = False
    splits_drawn: bool = False
    seed: int = 0

    def split(self, name: str) -> list[Demo]:
        """The demos of split ``name`` (``train``, ``val`` or ``test``)."""
        if name not in self.splits:
            raise KeyError(f"unknown split {name!r}; accepted: {', '.join(self.splits)}")
        return [self.demos[i] for i in self.splits[name]]

    def expert_demos(self) -> list[Demo]:
        """The expert demos, in the order of ``experts``."""
        return [self.demos[i] for i in self.experts]

    def demo_number(self, demo_id: str) -> int:
        """The integer that stands for ``demo_id`` in training batches (its position in ``demos``)."""
        return self._numbers()[demo_id]

    def _numbers(self) -> dict[str, int]:
        numbers = self.__dict__.get("_numbers_cache")
        if numbers is None or len(numbers) != len(self.demos):
            numbers = {d: i for i, d in enumerate(self.demos)}
            self.__dict__["_numbers_cache"] = numbers
        return numbers

    def __len__(self) -> int:
        return len(self.demos)


# --------------------------------------------------------------------------------------------- frames


def frame_files(folder: Path) -> list[Path]:
    """The frame images of a frame folder (``000000.png``, ``0001.jpg`` ...), in numeric order."""
    frames = []
    for p in Path(folder).iterdir():
        if p.suffix.lower() in FRAME_EXTENSIONS and _FRAME_NAME.match(p.stem) and not p.name.startswith("."):
            frames.append((int(p.stem), p))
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
    return _probe_video(source)[0]


def _probe_video(path: Path) -> tuple[int, float | None]:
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
        raise DatasetError(f"{source}: frames have different sizes {sorted(shapes)}; pass size= to resize them")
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


def iter_frames(source: Path, size: int | None = None, *, num_frames: int | None = None) -> Iterator[np.ndarray]:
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
                # Decoding forward is cheaper than a seek for short gaps.
                if pos < i <= pos + 8:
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


def read_demo_frames(demo: Demo, size: int | None = None, cameras: Sequence[str] | None = None) -> np.ndarray:
    """All frames of a demo as (V, T, H, W, 3) uint8 RGB, cameras in ``demo.cameras`` order (or ``cameras``)."""
    names = list(cameras) if cameras is not None else list(demo.cameras)
    return np.stack([read_frames(demo.cameras[c], size, num_frames=demo.num_frames) for c in names])


# --------------------------------------------------------------------------------------------- per demo


def _find_cameras(demo_dir: Path) -> dict[str, Path]:
    cams: dict[str, Path] = {}
    for p in sorted(demo_dir.iterdir()):
        if p.name.startswith((".", "_")):
            continue
        if p.is_dir() or p.suffix.lower() in VIDEO_EXTENSIONS:
            name = p.stem if p.is_file() else p.name
            if name in cams:
                raise DatasetError(
                    f"{demo_dir}: camera {name!r} appears twice ({cams[name].name} and {p.name}); "
                    "keep one video or one frame folder per camera"
                )
            cams[name] = p
    return cams


def _probe_camera(path: Path) -> tuple[int, float | None]:
    n, rate = (len(frame_files(path)), None) if path.is_dir() else _probe_video(path)
    if n == 0:
        what = "frame folder has no 000000.png/.jpg frames" if path.is_dir() else "video has no frames"
        raise DatasetError(f"{path}: empty camera ({what})")
    return n, rate


def _common_length(demo_dir: Path, counts: dict[str, int]) -> int:
    lo, hi = min(counts.values()), max(counts.values())
    listing = ", ".join(f"{c}={n}" for c, n in counts.items())
    if hi - lo > MAX_TRIM:
        raise DatasetError(
            f"{demo_dir}: cameras have different frame counts ({listing}); at most {MAX_TRIM} frames of "
            "difference are trimmed, re-export the videos in sync"
        )
    if hi != lo:
        warnings.warn(
            f"{demo_dir}: cameras differ by {hi - lo} frame(s) ({listing}); trimmed to {lo}",
            DatasetWarning,
            stacklevel=3,
        )
    return lo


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


def _read_meta(demo_dir: Path) -> dict[str, Any]:
    path = demo_dir / "meta.json"
    if not path.exists():
        return {}
    meta = read_json_object(path, 'such as {"fps": 10}')
    if "fps" in meta:
        fps = meta["fps"]
        if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
            raise DatasetError(f"{path}: 'fps' must be a positive number, got {fps!r}")
    return meta


def _resolve_fps(demo_dir: Path, meta: dict, rates: dict[str, float | None], fps: float | None) -> float:
    if "fps" in meta:
        return float(meta["fps"])
    known = {c: r for c, r in rates.items() if r is not None}
    if known:
        values = sorted(set(known.values()))
        if values[-1] - values[0] > 1e-3 * values[-1]:
            warnings.warn(
                f"{demo_dir}: cameras have different frame rates {known}; using {values[0]}",
                DatasetWarning,
                stacklevel=3,
            )
        return float(values[0])
    if fps is not None:
        if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
            raise DatasetError(f"fps={fps!r} from the config must be a positive number")
        return float(fps)
    raise DatasetError(
        f"{demo_dir}: frame rate unknown (no 'fps' in meta.json, no rate in a video container); "
        "set fps in the config (e.g. --data.fps 10) or add {\"fps\": ...} to meta.json"
    )


def read_progress(path: Path, num_frames: int, max_frames: int | None = None) -> tuple[np.ndarray, list[str] | None]:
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
    if not rows:
        raise DatasetError(f"{path}: empty; expected a header `frame,progress[,phase]` and one row per frame")
    header = [c.strip() for c in rows[0]]
    if header[:2] != ["frame", "progress"] or len(header) > 3 or (len(header) == 3 and header[2] != "phase"):
        raise DatasetError(f"{path}: header is {','.join(header)!r}, expected 'frame,progress' or 'frame,progress,phase'")
    body = rows[1:]
    if not num_frames <= len(body) <= max_frames:
        want = f"{num_frames}" if max_frames == num_frames else f"{num_frames}-{max_frames}"
        raise DatasetError(f"{path}: has {len(body)} rows, the demo has {want} frames (one row per frame)")
    body = body[:num_frames]
    progress = np.empty(num_frames, np.float64)
    phase: list[str] = []
    for i, row in enumerate(body):
        line = i + 2
        if len(row) != len(header):
            raise DatasetError(f"{path}, line {line}: {len(row)} columns, header has {len(header)}")
        try:
            frame = int(row[0])
            value = float(row[1])
        except ValueError as e:
            raise DatasetError(f"{path}, line {line}: frame must be an integer and progress a number ({e})") from e
        if frame != i:
            raise DatasetError(f"{path}, line {line}: frame {frame}, expected {i} (rows in frame order from 0)")
        if not (math.isfinite(value) and 0.0 <= value <= 1.0):
            raise DatasetError(f"{path}, line {line}: progress {row[1]!r} is outside [0, 1]")
        progress[i] = value
        if len(header) == 3:
            phase.append(row[2].strip())
    return progress, (phase if len(header) == 3 else None)


def _read_demo(demo_dir: Path, cams: dict[str, Path], cameras: list[str], fps: float | None) -> Demo:
    ordered = {c: cams[c] for c in cameras}
    probes = {c: _probe_camera(p) for c, p in ordered.items()}
    counts = {c: n for c, (n, _) in probes.items()}
    num_frames = _common_length(demo_dir, counts)
    meta = _read_meta(demo_dir)
    demo_fps = _resolve_fps(demo_dir, meta, {c: r for c, (_, r) in probes.items()}, fps)
    progress = phase = None
    if (demo_dir / "progress.csv").exists():
        progress, phase = read_progress(demo_dir / "progress.csv", num_frames, max(counts.values()))
    return Demo(
        id=demo_dir.name,
        path=demo_dir,
        cameras=ordered,
        num_frames=num_frames,
        fps=demo_fps,
        meta=meta,
        progress=progress,
        phase=phase,
    )


def read_demo_folder(path: str | Path, *, fps: float | None = None) -> Demo:
    """Read one demo folder in the DATA.md layout (``<camera>.mp4`` or ``<camera>/`` frames, optional
    ``progress.csv`` and ``meta.json``) into a :class:`Demo`, cameras sorted by name.

    Cameras that differ by up to ``MAX_TRIM`` frames are trimmed to the shortest with a
    :class:`DatasetWarning`; a larger difference is a :class:`DatasetError` naming the demo and the counts.
    fps comes from ``meta.json``, else the video container, else ``fps``, else a :class:`DatasetError`.
    """
    demo_dir = Path(path).expanduser()
    if not demo_dir.is_dir():
        raise DatasetError(f"{demo_dir}: demo folder does not exist")
    cams = _find_cameras(demo_dir)
    if not cams:
        raise DatasetError(
            f"{demo_dir}: a demo folder without cameras; expected <camera>.mp4 (or .avi/.mov/.mkv) or "
            "<camera>/000000.png frames, see DATA.md"
        )
    return _read_demo(demo_dir, cams, sorted(cams), fps)


# --------------------------------------------------------------------------------------------- dataset


def load_dataset(
    root: str | Path,
    *,
    fps: float | None = None,
    split_fractions: Sequence[float] = (0.8, 0.1, 0.1),
    seed: int = 0,
    expert_fraction: float = 0.05,
    layout: str = "auto",
) -> DemoIndex:
    """Read a dataset folder into a :class:`DemoIndex`.

    ``layout``: ``"foldlab"`` (DATA.md), ``"folding"`` (the paper's public dataset, see
    :mod:`foldlab.data.folding`) or ``"auto"`` (folding when demo folders hold ``annotations.json``).
    ``fps`` is used where neither ``meta.json`` nor the video container gives a rate. Without ``splits.json``
    the demos are split by a seeded random draw with ``split_fractions`` (train, val, test); without
    ``experts.txt`` ``expert_fraction`` of the training demos (at least one) are drawn as experts.
    """
    root = Path(root).expanduser()
    if not root.is_dir():
        raise DatasetError(f"{root}: dataset folder does not exist")
    if layout not in ("auto", "foldlab", "folding"):
        raise DatasetError(f"layout={layout!r}; accepted: 'auto', 'foldlab', 'folding'")
    fractions = _check_fractions(split_fractions, expert_fraction)
    if layout == "auto":
        from foldlab.data.folding import is_folding_layout

        layout = "folding" if is_folding_layout(root) else "foldlab"
    if layout == "folding":
        from foldlab.data.folding import read_folding_demos

        demos = read_folding_demos(root, fps=fps)
    else:
        demos = _read_foldlab_demos(root, fps)
    return build_index(root, demos, fractions, seed, expert_fraction, layout)


def _check_fractions(split_fractions: Sequence[float], expert_fraction: float) -> tuple[float, float, float]:
    try:
        fr = tuple(float(f) for f in split_fractions)
    except (TypeError, ValueError) as e:
        raise DatasetError(f"split_fractions={split_fractions!r}: expected three numbers (train, val, test)") from e
    if len(fr) != 3 or any(not math.isfinite(f) or f < 0 for f in fr) or abs(sum(fr) - 1.0) > 1e-6:
        raise DatasetError(
            f"split_fractions={split_fractions!r}: expected three non-negative numbers (train, val, test) summing to 1"
        )
    if fr[0] == 0:
        raise DatasetError(f"split_fractions={split_fractions!r}: the train fraction must be positive")
    if not 0.0 < expert_fraction <= 1.0:
        raise DatasetError(f"expert_fraction={expert_fraction!r}: expected a number in (0, 1]")
    return fr  # type: ignore[return-value]


def _read_foldlab_demos(root: Path, fps: float | None) -> dict[str, Demo]:
    found: dict[str, dict[str, Path]] = {}
    for d in sorted(root.iterdir()):
        if d.is_dir() and not d.name.startswith((".", "_")):
            cams = _find_cameras(d)
            if cams:
                found[d.name] = cams
            elif (d / "progress.csv").exists() or (d / "meta.json").exists():
                raise DatasetError(f"{d}: a demo folder without cameras (no <camera>.mp4 or <camera>/ frames)")
    if not found:
        raise DatasetError(
            f"{root}: no demos found; expected <root>/<demo_id>/<camera>.mp4 (or .avi/.mov/.mkv) or "
            "<root>/<demo_id>/<camera>/000000.png, see DATA.md"
        )
    cameras = _common_cameras(root, found)
    return {i: _read_demo(root / i, cams, cameras, fps) for i, cams in found.items()}


def _common_cameras(root: Path, found: dict[str, dict[str, Path]]) -> list[str]:
    """The camera set most demos have; a demo with another set is an error naming what it lacks."""
    sets = Counter(frozenset(c) for c in found.values())
    expected = max(sets.items(), key=lambda kv: (kv[1], len(kv[0])))[0]
    for demo_id, cams in found.items():
        missing, extra = sorted(expected - set(cams)), sorted(set(cams) - expected)
        if missing or extra:
            parts = []
            if missing:
                parts.append("missing camera(s) " + ", ".join(f"{m!r} (no {m}.mp4 or {m}/)" for m in missing))
            if extra:
                parts.append("camera(s) other demos lack: " + ", ".join(repr(e) for e in extra))
            raise DatasetError(
                f"{root / demo_id}: {'; '.join(parts)}; every demo must have the cameras "
                f"{', '.join(sorted(expected))}"
            )
    return sorted(expected)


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


def _read_splits(path: Path, demos: dict[str, Demo]) -> dict[str, list[str]]:
    data = read_json_object(path, f"with keys among {list(SPLITS)}")
    if set(data) - set(SPLITS):
        raise DatasetError(f"{path}: expected an object with keys among {list(SPLITS)}, got {sorted(data)}")
    splits: dict[str, list[str]] = {}
    owner: dict[str, str] = {}
    for name in SPLITS:
        ids = data.get(name, [])
        if not isinstance(ids, list) or not all(isinstance(i, str) for i in ids):
            raise DatasetError(f"{path}: {name!r} must be a list of demo ids (strings)")
        for i in ids:
            if i not in demos:
                raise DatasetError(f"{path}: {name!r} names unknown demo {i!r}{_suggest(i, demos)}")
            if i in owner:
                where = f"{owner[i]!r} and {name!r}" if owner[i] != name else f"{name!r} twice"
                raise DatasetError(f"{path}: demo {i!r} is in {where}; a demo belongs to one split")
            owner[i] = name
        splits[name] = list(ids)
    left = [i for i in demos if i not in owner]
    if left:
        warnings.warn(
            f"{path}: {len(left)} demo(s) are in no split and are not used (e.g. {left[0]!r})",
            DatasetWarning,
            stacklevel=4,
        )
    if not splits["train"]:
        raise DatasetError(f"{path}: 'train' is empty; training needs at least one demo")
    return splits


def _suggest(name: str, demos: Iterable[str]) -> str:
    import difflib

    close = difflib.get_close_matches(name, list(demos), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _draw_splits(ids: list[str], fractions: tuple[float, float, float], seed: int, keep_in_train: set[str]) -> dict:
    """Seeded per-demo split: a permutation of the sorted ids cut at the fractions (experts stay in train)."""
    n = len(ids)
    counts = [int(round(f * n)) for f in fractions]
    # Give every split with a positive fraction at least one demo when there are enough of them.
    for k in (1, 2):
        if fractions[k] > 0 and counts[k] == 0 and n >= 3:
            counts[k] = 1
    counts[0] = n - counts[1] - counts[2]
    while counts[0] < max(1, len(keep_in_train)):
        k = 1 if counts[1] >= counts[2] else 2
        counts[k] -= 1
        counts[0] += 1
    rng = np.random.default_rng([seed, 0x5EED])
    order = [ids[i] for i in rng.permutation(n)]
    pinned = [i for i in order if i in keep_in_train]
    rest = [i for i in order if i not in keep_in_train]
    n_free_train = counts[0] - len(pinned)
    train = sorted(pinned + rest[:n_free_train])
    val = sorted(rest[n_free_train : n_free_train + counts[1]])
    test = sorted(rest[n_free_train + counts[1] :])
    return {"train": train, "val": val, "test": test}


def build_index(
    root: Path,
    demos: dict[str, Demo],
    fractions: tuple[float, float, float],
    seed: int,
    expert_fraction: float,
    layout: str,
) -> DemoIndex:
    """Splits and experts for demos read by any layout reader (``splits.json``/``experts.txt`` or drawn)."""
    cameras = list(next(iter(demos.values())).cameras)
    experts_path, splits_path = root / "experts.txt", root / "splits.json"
    experts: list[str] | None = None
    if experts_path.exists():
        experts = read_id_list(experts_path)
        for e in experts:
            if e not in demos:
                raise DatasetError(f"{experts_path}: expert {e!r} is not a demo of {root}{_suggest(e, demos)}")
        if not experts:
            raise DatasetError(f"{experts_path}: lists no expert ids; remove the file to have experts drawn")
        experts = list(dict.fromkeys(experts))
    if splits_path.exists():
        splits = _read_splits(splits_path, demos)
        splits_drawn = False
    else:
        splits = _draw_splits(sorted(demos), fractions, seed, set(experts or ()))
        splits_drawn = True
    experts_drawn = experts is None
    if experts is None:
        train = sorted(splits["train"])
        k = min(len(train), max(1, int(round(expert_fraction * len(train)))))
        rng = np.random.default_rng([seed, 0xE4])
        experts = sorted(train[i] for i in rng.choice(len(train), size=k, replace=False))
    else:
        outside = [e for e in experts if e not in splits["train"]]
        if outside:
            warnings.warn(
                f"{experts_path}: expert(s) {outside} are not in the training split; experts are references "
                "and normally belong to train",
                DatasetWarning,
                stacklevel=3,
            )
    return DemoIndex(
        root=root,
        demos=dict(sorted(demos.items())),
        cameras=cameras,
        splits=splits,
        experts=experts,
        layout=layout,
        experts_drawn=experts_drawn,
        splits_drawn=splits_drawn,
        seed=seed,
    )


def _check_outside(index: DemoIndex, path: Path) -> None:
    root = index.root.resolve()
    p = path.resolve()
    if p == root or root in p.parents:
        raise DatasetError(f"{path}: refusing to write inside the dataset folder {index.root}; foldlab never modifies it")


def write_experts(index: DemoIndex, path: str | Path) -> Path:
    """Write ``index.experts`` as an ``experts.txt`` (readable by :func:`load_dataset`) at ``path``.

    Meant for a run's output folder, so that a drawn choice can be repeated (copy it into the dataset, or
    compare runs). Refuses to write inside the dataset folder.
    """
    path = Path(path)
    _check_outside(index, path)
    path.parent.mkdir(parents=True, exist_ok=True)
    how = f"drawn from the training split with seed {index.seed}" if index.experts_drawn else "from experts.txt"
    lines = [f"# experts of {index.root} ({how})", *index.experts]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_splits(index: DemoIndex, path: str | Path) -> Path:
    """Write ``index.splits`` as a ``splits.json`` at ``path`` (outside the dataset folder)."""
    path = Path(path)
    _check_outside(index, path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(index.splits, indent=1) + "\n")
    return path
